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
    constraints:
      stopped_velocity_tolerance: 0.01
      goal_time: 0.0
    shaper: none
