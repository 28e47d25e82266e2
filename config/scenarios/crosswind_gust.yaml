# The paper's 50 s cycle, body 1, full coupling, one hook-up point, with air drag in a 10 m/s
# crosswind towards +y (psi_w = 90 deg) and a 1-cosine gust of 8 m/s from t = 42 s for 4 s
# (docs/model.md, "Wind and air drag").
/**/crane_dynamics:
  ros__parameters:
    rate_hz: 50.0
    substeps: 20
    diagnostics_rate_hz: 1.0
    real_time_factor: 1.0
    lockstep: false
    publish_tf: true
    frame_prefix: ''
    gravity_m_per_s2: 9.81
    crane:
      heel_pivot_m: [0.30, 0.0, 1.50]
      cylinder_base_distance_m: 0.90
      cylinder_base_angle_deg: 60.0
      cylinder_boom_distance_m: 1.20
      initial_slew_rad: 0.0
      initial_boom_angle_deg: 20.0
      initial_telescope_m: 2.00
      initial_rope_length_m: 1.50
      luff_cylinder_limits_m: [1.20, 2.00]
      telescope_limits_m: [1.80, 3.20]
      winch_limits_m: [0.30, 3.00]
    rope:
      model: elastic
      stiffness_n_per_m: 1.0e5
      damping_n_s_per_m: 500.0
      constraint_stabilisation_rad_per_s: 50.0
    load:
      model: rigid_body
      coupling: full
      orientation: quaternion
      mass_kg: 50.0
      size_m: [0.5, 0.5, 0.5]
      min_cos_theta: 0.01
      suspension: single
    initial_load:
      eta_m: 0.5
      xi_m: 0.0
      hook_depth: unstretched
      zeta_m: 1.5
      hook_velocity_m_per_s: [0.0, 0.0, 0.0]
      bryant_angles_rad: [0.0, 0.0, 0.0]
      angular_velocity_rad_per_s: [0.0, 0.0, 0.0]
    wind:
      drag: true
      mean_speed_m_per_s: 10.0
      direction_deg: 90.0
      gust_speed_m_per_s: 8.0
      gust_start_s: 42.0
      gust_duration_s: 4.0
      air_density_kg_per_m3: 1.225
      drag_coefficient: 1.05
      live_timeout_s: 2.0
    integrator:
      method: adaptive
      rtol: 1.0e-9
      atol: 1.0e-10

/**/control_profiles:
  ros__parameters:
    rate_hz: 50.0
    ramp_time_s: 0.5
    cycle_duration_s: 50.0
    repeat: false
    slew:
      start_s: [0.0]
      stop_s: [10.0]
      peak_velocity: [0.2]
    luff_cylinder:
      start_s: [10.0]
      stop_s: [20.0]
      peak_velocity: [0.04]
    telescope:
      start_s: [20.0]
      stop_s: [30.0]
      peak_velocity: [0.1]
    winch:
      start_s: [30.0]
      stop_s: [40.0]
      peak_velocity: [0.1]
