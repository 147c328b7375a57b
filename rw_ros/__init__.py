"""rw_ros: a simulated satellite reaction wheel for ROS 2, with a ROS-free physics core."""

__version__ = '0.1.0'
