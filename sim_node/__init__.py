"""The robot world on pybullet, its Gymnasium env and the simulator node."""
