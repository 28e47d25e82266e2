# A JointTrajectory that moves all four joints of the paper's crane at once (from its initial
# state in config/paper_cycle.yaml): slew by 0.8 rad, luffing cylinder out 0.2 m, telescope out
# 0.4 m, winch paying out 0.5 m, in 6 s on a smooth (cubic) profile from rest to rest, then
# 14 s holding there so that the residual sway can be measured.
#   crane-sim trajectory send config/trajectories/four_joints.yaml
#   crane-sim run config/paper_cycle.yaml --commander trajectory \
#       --trajectory config/trajectories/four_joints.yaml --output out/traj [--shaper zvd]
joint_names: [slew, luff_cylinder, telescope, winch]
points:
- positions: [0.4, 1.4692771582990166, 2.2, 1.75]
  velocities: [0.2, 0.05, 0.1, 0.125]
  time_from_start: 3.0
- positions: [0.8, 1.5692771582990166, 2.4, 2.0]
  velocities: [0.0, 0.0, 0.0, 0.0]
  time_from_start: 6.0
- positions: [0.8, 1.5692771582990166, 2.4, 2.0]
  velocities: [0.0, 0.0, 0.0, 0.0]
  time_from_start: 20.0
