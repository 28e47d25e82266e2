# The trajectory controller's parameters (crane_sim.nodes.trajectory_controller; every one in
# docs/interface.md), given after the crane's params file, whose crane_dynamics section gives
# the limits and the initial state:
#   python -m crane_sim.nodes.trajectory_controller --ros-args \
#       --params-file config/paper_cycle.yaml --params-file config/trajectory_controller.yaml
/**/crane_trajectory_controller:
  ros__parameters:
    rate_hz: 50.0
    joints: [slew, luff_cylinder, telescope, winch]
    allow_partial_joints_goal: false
    allow_nonzero_velocity_at_trajectory_end: false
    # Tolerances a user keeps (docs/ros.md): a goal that ends farther than these from its
    # target, or still moving, after goal_time s is GOAL_TOLERANCE_VIOLATED, not SUCCESSFUL
    # (the schema's defaults, 0, leave them unchecked as joint_trajectory_controller does).
    constraints:
      stopped_velocity_tolerance: 0.01
      goal_time: 2.0
      slew: {goal: 0.005}             # rad
      luff_cylinder: {goal: 0.002}    # m
      telescope: {goal: 0.005}        # m
      winch: {goal: 0.005}            # m
    # Position feedback, k_p in 1/s, on top of the feed-forward velocities: what brings a
    # crane that is not lockstep (its commands applied a step or more late, more so on a loaded
    # machine) onto the goal. Small enough for the loop to stay stable with the crane's state
    # a second of crane time late (k_p * delay well under pi / 2).
    gains:
      slew: {p: 0.5}
      luff_cylinder: {p: 0.5}
      telescope: {p: 0.5}
      winch: {p: 0.5}
    shaper: none
