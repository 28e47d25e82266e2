# Anti-sway demonstration: the paper's four motions (the pulses of paper_cycle.yaml, in the same
# order), each followed by 10 s of rest, so that the residual sway each motion leaves is seen on
# its own. The load starts at rest below the tip on the rope stretched by its weight, so every
# swing comes from the crane's motions. Rigid body 1 (0.5 m cube, 50 kg) with full coupling; the
# particle with -p load.model:=particle, bodies 2 and 3 with config/loads/paper_body_{2,3}.yaml
# after this file. The input shaper is the control_profiles parameter shaper (none, zv, zvd, ei,
# zvd2); crane-sim simulate ... --shaper zvd and crane-sim run ... --shaper zvd override it.
# docs/antisway.md reports what each shaper leaves. Units are in the names.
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
      rtol: 1.0e-9
      atol: 1.0e-10

/**/control_profiles:
  ros__parameters:
    rate_hz: 50.0
    ramp_time_s: 0.5
    cycle_duration_s: 80.0
    repeat: false
    shaper: none
    shaper_ei_tolerance: 0.05
    slew:
      start_s: [0.0]
      stop_s: [10.0]
      peak_velocity: [0.2]
    luff_cylinder:
      start_s: [20.0]
      stop_s: [30.0]
      peak_velocity: [0.04]
    telescope:
      start_s: [40.0]
      stop_s: [50.0]
      peak_velocity: [0.1]
    winch:
      start_s: [60.0]
      stop_s: [70.0]
      peak_velocity: [0.1]
