"""Live runs: `rw-ros launch`, the staged start, the demo and ROS domain IDs."""
