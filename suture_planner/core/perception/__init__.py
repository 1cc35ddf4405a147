"""Perception, free of ROS: wound point clouds (synthetic phantoms) and the wound read from them."""
