# Which ramp time leaves no sway after a slew? The paper's crane and box 1 on the elastic rope,
# hanging at rest, slews alone (0 to 10 s, 0.2 rad/s) and then stands for 20 s. The residual
# sway after the slew is mapped over the rope length and the ramp time of the slew's trapezoid
# pulse. Run it with: crane-sim sweep config/studies/slew_ramp.yaml --output out/slew_ramp
name: slew_ramp
description: residual sway after a slew against rope length and ramp time
params: [../paper_cycle.yaml]
set:
  initial_load.eta_m: 0.0
  control_profiles.cycle_duration_s: 30.0
  luff_cylinder.start_s: []
  luff_cylinder.stop_s: []
  luff_cylinder.peak_velocity: []
  telescope.start_s: []
  telescope.stop_s: []
  telescope.peak_velocity: []
  winch.start_s: []
  winch.stop_s: []
  winch.peak_velocity: []
vary:
  crane.initial_rope_length_m: {range: [0.5, 2.5], count: 21}
  control_profiles.ramp_time_s: {range: [0.25, 5.5], count: 22}
constraints:
  # a pulse must hold its start-up and its braking ramp
  - '2 * control_profiles.ramp_time_s <= slew.stop_s[0] - slew.start_s[0]'
metrics:
  - slew_1.residual_rope_angle_deg
  - slew_1.peak_rope_angle_deg
  - sway_period_s
keep_bags: false
