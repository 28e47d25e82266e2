# The commander FMU of OspSystemStructure.xml (crane-sim cosim): one slew of 0.2 rad/s from 1 s
# to 11 s, ZVD-shaped on the sway of the crane it drives (the crane's params files come first),
# then rest to 30 s. control_profiles only; the other actuators stand still.
/**/control_profiles:
  ros__parameters:
    rate_hz: 50.0
    ramp_time_s: 0.5
    cycle_duration_s: 30.0
    repeat: false
    return_to_start: false
    shaper: zvd
    slew:
      start_s: [1.0]
      stop_s: [11.0]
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
