"""ROS 2 nodes of rw_ros: thin adapters between messages and parameters and the physics core.

A process that runs a node program takes SIGINT and SIGTERM as a stop request from the first
import on (`rw_ros.nodes.stopping`), before rclpy's import, so no signal gives a traceback.
"""

from rw_ros.nodes import stopping as _stopping

_stopping.install_if_node_program()
