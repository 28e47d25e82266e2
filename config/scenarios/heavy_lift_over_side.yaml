# The heavy lift over the side (docs/model.md, "The crane on its outriggers"): a 0.5 m cube
# of 240 kg hanging at rest on its static stretch straight below the tip, full coupling; the
# telescope runs out from 2.0 to 3.1 m, then the crane slews 1.57 rad towards +y, over the side
# where the pads stand closest. Without the load moment limiter the crane tips about edge 1-2
# (pads 1 and 2) at about 27.6 s, at a slew of about 70.7 deg; with it
# (-p stability.limiter:=true) the slew is stopped near 60.9 deg and the crane stands.
# A complete params file: crane-sim simulate FILE --output DIR.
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
      mass_kg: 240.0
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
    stability:
      outputs: true
      pad_x_m: 1.20
      pad_y_m: 0.90
      carrier_mass_kg: 400.0
      carrier_position_m: [-0.25, 0.0, 0.40]
      superstructure_mass_kg: 160.0
      superstructure_position_m: [-0.40, 0.0, 1.10]
      boom_base_mass_kg: 30.0
      boom_fly_mass_kg: 15.0
      luff_cylinder_mass_kg: 10.0
      rated_fraction: 0.85
      # The load moment limiter is off: the crane tips at about 27.6 s. Run it with
      # -p stability.limiter:=true and the slew is stopped near 60.9 deg.
      limiter: false
      limit: 1.0
      hysteresis: 0.05
    integrator:
      method: adaptive
      rtol: 1.0e-9
      atol: 1.0e-10

/**/control_profiles:
  ros__parameters:
    rate_hz: 50.0
    ramp_time_s: 0.5
    cycle_duration_s: 45.0
    repeat: false
    slew:
      start_s: [15.0]
      stop_s: [31.2]
      peak_velocity: [0.1]
    luff_cylinder:
      start_s: []
      stop_s: []
      peak_velocity: []
    telescope:
      start_s: [0.0]
      stop_s: [11.5]
      peak_velocity: [0.1]
    winch:
      start_s: []
      stop_s: []
      peak_velocity: []
