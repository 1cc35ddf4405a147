"""Raven II science, free of ROS: URDF model, FK, Pinocchio IK, timing and the arm simulation."""
