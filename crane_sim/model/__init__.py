"""The numerical core of crane_sim: parameters, kinematics, profiles, load models, integrators.

Nothing here imports rclpy or a ROS message package.
"""
