"""The crane's robot description (URDF) and its forward kinematics, from the parameters."""
