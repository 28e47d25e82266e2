# The paper's 50 s cycle with body 1 (0.5 m cube, 50 kg) hanging from a 5 kg hook block on
# four 0.60 m slings to its top corners (docs/model.md, "Hook block and four slings"); full
# coupling. A complete params file: crane-sim simulate FILE --output DIR.
/**/crane_dynamics:
  ros__parameters:
    rate_hz: 50.0
    # The stiff hook block needs >= 3 RK4 substeps at 50 Hz (crane_sim.model.stability); 10
    # keep the node within ~5e-7 m of the adaptive run at the hook over the cycle.
    substeps: 10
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
      suspension: four_slings
    initial_load:
      eta_m: 0.5
      xi_m: 0.0
      hook_depth: unstretched
      zeta_m: 1.5
      hook_velocity_m_per_s: [0.0, 0.0, 0.0]
      bryant_angles_rad: [0.0, 0.0, 0.0]
      angular_velocity_rad_per_s: [0.0, 0.0, 0.0]
    hook_block:
      mass_kg: 5.0
      diameter_m: 0.10
      drag_coefficient: 0.47
    slings:
      stiffness_n_per_m: 1.0e5
      damping_n_s_per_m: 200.0
      length_m: 0.60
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
