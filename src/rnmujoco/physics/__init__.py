"""The plant: the arm's MJCF model and geometry, kinematics, oil properties, the hydraulic
cylinder pressure model and its coupling to MuJoCo."""
