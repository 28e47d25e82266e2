"""The crane_dynamics node's loop without ROS: pacing, the lockstep command queue, statistics.

pacing.Pacer        wall-clock deadlines of a run at a real-time factor
commands            the lockstep command queue and the actuators' rate limits
stats.StepStats     step periods, jitter, costs and the achieved rate, for the diagnostics

Nothing here imports rclpy or a message package: the node (crane_sim.nodes.dynamics) wires
these to its executor, its subscriptions and its publishers.
"""
