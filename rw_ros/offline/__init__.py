"""Offline runs over the physics core, without ROS: `rw-ros simulate` and `rw-ros loop`."""
