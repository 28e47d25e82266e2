"""A run as the contract's bag: an offline trajectory written as the topics crane_dynamics
publishes (offline), and a recorded or offline bag read back as a trajectory (trajectory).
The generic rosbag2/MCAP layer they use is crane_sim.bag."""
