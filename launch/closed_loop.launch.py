"""The closed loop on a ROS 2 install: `ros2 launch rw_ros closed_loop.launch.py [params_file:=F]`.

Starts the same processes as `rw-ros launch F` (rw_ros/live/launch_runner.py gives both the plan):
one wheel_node per namespace in the spacecraft section's `wheels` list, spacecraft_node and
attitude_controller_node, all from the one params file, with `use_sim_time` when the spacecraft
publishes `/clock`. `controller:=false` leaves the controller out, for flight software to take its
place on the same command topics.
"""

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from rw_ros.live.launch_runner import plan
from rw_ros.resources import config_path


def _nodes(context, *args, **kwargs):
    """The Node actions of the params file given as launch argument `params_file`."""
    params_file = LaunchConfiguration('params_file').perform(context)
    controller = LaunchConfiguration('controller').perform(context).lower() in ('true', '1')
    actions = []
    for node in plan(params_file, controller=controller):
        parameters = [node.params_file]
        if node.use_sim_time:
            parameters.append({'use_sim_time': True})
        actions.append(Node(package='rw_ros', executable=node.executable,
                            namespace=node.namespace, parameters=parameters, output='screen'))
    return actions


def generate_launch_description():
    """The launch description: two arguments, then the nodes of the params file."""
    return LaunchDescription([
        DeclareLaunchArgument('params_file', default_value=str(config_path('closed_loop.yaml')),
                              description='closed-loop params file (doc/interface.md)'),
        DeclareLaunchArgument('controller', default_value='true',
                              description='start attitude_controller_node (false: flight '
                              'software publishes the wheel commands)'),
        OpaqueFunction(function=_nodes),
    ])
