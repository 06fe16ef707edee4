"""The robot model: facts, the MJCF file, kinematics and dynamics of the 4-DoF WAM."""
