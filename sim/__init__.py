"""pybullet simulation of the robot, its world and its sensors."""
