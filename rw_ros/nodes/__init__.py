"""ROS 2 nodes of rw_ros: thin adapters between messages and parameters and the physics core."""
