# Controller benchmark (benchmarks/bench_controllers.py, docs/control.md): the demo's slew and 10 s
# of rest, the shaper and the feedback tuned for a rope length off by tuning_rope_length_factor
# (0.5 here; benchmarks/bench_controllers.py sweeps it from 0.5 to 2, setting it in both
# sections). A complete params file: crane-sim simulate config/benchmarks/rope_mistuned.yaml
# --output DIR [--shaper zvd] [--commander feedback]; the factor from the command line:
# -s tuning_rope_length_factor:=2.0 (the shaper's, control_profiles) and
# -c feedback.tuning_rope_length_factor:=2.0 (the feedback's, antisway_controller);
# crane-sim score DIR scores the run. Units in the names.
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
      heel_pivot_m: [0.3, 0.0, 1.5]
      cylinder_base_distance_m: 0.9
      cylinder_base_angle_deg: 60.0
      cylinder_boom_distance_m: 1.2
      initial_slew_rad: 0.0
      initial_boom_angle_deg: 20.0
      initial_telescope_m: 2.0
      initial_rope_length_m: 1.5
      luff_cylinder_limits_m: [1.2, 2.0]
      telescope_limits_m: [1.8, 3.2]
      winch_limits_m: [0.3, 3.0]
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
    initial_load:
      eta_m: 0.0
      xi_m: 0.0
      hook_depth: static
      zeta_m: 1.5
      hook_velocity_m_per_s: [0.0, 0.0, 0.0]
      bryant_angles_rad: [0.0, 0.0, 0.0]
      angular_velocity_rad_per_s: [0.0, 0.0, 0.0]
    integrator:
      method: adaptive
      rtol: 1.0e-09
      atol: 1.0e-10
    wind:
      drag: false
      mean_speed_m_per_s: 0.0
      direction_deg: 90.0
      gust_speed_m_per_s: 0.0
      gust_start_s: 0.0
      gust_duration_s: 4.0
      air_density_kg_per_m3: 1.225
      drag_coefficient: 1.05
      live_timeout_s: 2.0

/**/control_profiles:
  ros__parameters:
    rate_hz: 50.0
    ramp_time_s: 0.5
    cycle_duration_s: 20.0
    repeat: false
    shaper: none
    shaper_ei_tolerance: 0.05
    slew:
      start_s: [0.0]
      stop_s: [10.0]
      peak_velocity: [0.2]
    luff_cylinder:
      start_s: []
      stop_s: []
      peak_velocity: []
    telescope:
      start_s: []
      stop_s: []
      peak_velocity: []
    winch:
      start_s: []
      stop_s: []
      peak_velocity: []
    tuning_rope_length_factor: 0.5

/**/antisway_controller:
  ros__parameters:
    controller: feedback
    feedback:
      tuning_rope_length_factor: 0.5
      reference_shaper: zv
      sway_damping_ratio: 0.8
      sway_frequency_factor: 1.0
      tracking_frequency_factor: 0.5
      tracking_damping_ratio: 1.0
      rate_margin: 0.95
    noise:
      seed: 0
      position_std: 0.0
      rate_std: 0.0
      sway_std_rad: 0.0
      sway_rate_std_rad_per_s: 0.0
      hook_std_m: 0.0
    delay_periods: 0
