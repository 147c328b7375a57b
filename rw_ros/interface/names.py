"""The names of rw_ros's ROS interface, and the rules that build them: one place for each.

Node names (the console scripts' and the recorder's), the command topics and their modes, the
status topics, the status `name` and `hardware_id` of every node, fully qualified node names and
the logger names rclpy gives them, the key of the controller's next tick, and the one rule that
writes a status value as text. Standard library only, so that the core's readers, the nodes and
the command line share it; doc/interface.md is its contract (test/interface/test_names.py
checks that no other module of rw_ros spells these names).
"""

from __future__ import annotations

WHEEL_NODE = 'wheel_node'
"""One reaction wheel, one per namespace (`/rw1/wheel_node`)."""
SPACECRAFT_NODE = 'spacecraft_node'
"""The rigid body of the closed loop (root namespace)."""
CONTROLLER_NODE = 'attitude_controller_node'
"""The closed loop's attitude controller (root namespace)."""
RECORDER_NODE = 'rw_ros_record'
"""`rw-ros record`'s node."""
VIEW_NODE = 'rw_ros_view'
"""`rw-ros view`'s node (issue 22)."""
LAUNCHER_NODE = 'rw_ros_launcher'
"""`rw-ros launch`'s helper node that follows `/clock` (`rw_ros.live.staged_start`)."""

READERS_SUFFIX = '_telemetry'
"""A node's hidden companion that holds readers no executor serves: `_NAME_telemetry`."""


def readers_node(name: str) -> str:
    """The hidden readers' node of node `name` (a leading `_` hides it from `ros2 node list`)."""
    return f'_{name}{READERS_SUFFIX}'


def readers_owner(name: str) -> str | None:
    """The node whose hidden readers' node `name` is, or None if it is none."""
    if name.startswith('_') and name.endswith(READERS_SUFFIX):
        return name[1:-len(READERS_SUFFIX)]
    return None


NODE_MODULES = {
    WHEEL_NODE: 'rw_ros.nodes.wheel_node',
    SPACECRAFT_NODE: 'rw_ros.nodes.spacecraft_node',
    CONTROLLER_NODE: 'rw_ros.nodes.attitude_controller_node',
}
"""Console-script name (as `ros2 run rw_ros NAME`, also the default node name) -> the module
whose `main` it runs."""
NODE_PROGRAMS = tuple(NODE_MODULES)
"""The node programs, in the loop's order: wheel, spacecraft, controller."""

COMMAND_MODES = ('torque', 'current', 'speed')
"""The wheel's command modes, each with its own topic (`command_topic`)."""


def command_topic(mode: str) -> str:
    """A wheel's command topic of `mode`, relative to its namespace: `cmd/<mode>`."""
    return f'cmd/{mode}'


COMMAND_TOPICS = {command_topic(mode): mode for mode in COMMAND_MODES}
"""A wheel's command topics (relative to its namespace) -> their modes."""

NSP_FRAMES_TOPIC = 'nsp/frames'
"""The wheel's NSP bytes in and out (std_msgs/UInt8MultiArray; its one dimension's label is
'rx' or 'tx'), published while nsp.frames is true."""
COMMAND_LINK_KEY = 'command_link'
"""The wheel's diagnostics key saying which link commanded last: none, topics or nsp."""

STATUS_TOPIC = 'status'
"""A wheel's per-cycle status, relative to its namespace (`/rw1/status`)."""
OWN_STATUS_TOPIC = '~/status'
"""The status of the spacecraft, the controller and the recorder, private to the node
(`/spacecraft_node/status`), so that two nodes' statuses never share a topic."""
DIAGNOSTICS_TOPIC = '/diagnostics'
"""The 1 Hz summary of every node, for aggregators."""
ROS_OWN_TOPICS = ('/rosout', '/parameter_events')
"""Topics every rclpy node has (not rw_ros's interface)."""
SHARED_STATUS_TOPIC = '/status'
"""Where the spacecraft and the controller both published their status before issue 20; bags
written then still hold it (a reader tells the two apart by the status `name`)."""

WHEEL_COMPONENT = 'wheel'
SPACECRAFT_COMPONENT = 'spacecraft'
CONTROLLER_COMPONENT = 'attitude controller'
RECORDER_COMPONENT = 'recorder'
"""The component of each node's status name, "<node>: <component>"."""

NEXT_TICK_KEY = 'next_tick_ns'
"""The controller's status key: the stamp (ns) of its next tick, which a pacing spacecraft
waits for."""


def namespace_name(namespace: str) -> str:
    """A namespace in its one written form: `/` or `/a/b` (no trailing, one leading slash)."""
    return '/' + namespace.strip('/')


def fqn(namespace: str, name: str) -> str:
    """The fully qualified name of node `name` in `namespace` (`/rw1`, `wheel_node` ->
    `/rw1/wheel_node`; `/`, `spacecraft_node` -> `/spacecraft_node`)."""
    return f'{namespace_name(namespace).rstrip("/")}/{name}'


DEFAULT_WHEEL_FQN = fqn('/', WHEEL_NODE)
"""A wheel node's name where none is given (`rw-ros simulate`, a params file's wheel)."""


def logger_name(node_fqn: str) -> str:
    """The name of the logger rclpy gives the node `node_fqn` (`/rw1/wheel_node` ->
    `rw1.wheel_node`), so that a line logged before the node exists reads as its own."""
    return node_fqn.strip('/').replace('/', '.')


def status_topic(node_fqn: str) -> str:
    """The topic `~/status` of node `node_fqn` resolves to (`/spacecraft_node/status`)."""
    return f'{node_fqn}/{STATUS_TOPIC}'


def status_name(node_fqn: str, component: str = WHEEL_COMPONENT) -> str:
    """The `name` of a node's DiagnosticStatus, "<node>: <component>" as aggregators group it
    (`/rw1/wheel_node: wheel`, `/spacecraft_node: spacecraft`)."""
    return f'{node_fqn}: {component}'


def status_node(name: str) -> str:
    """The node's fully qualified name in a status `name` "<node>: <component>"."""
    return name.split(': ', 1)[0]


def hardware_id(namespace: str) -> str:
    """The `hardware_id` of every rw_ros node's DiagnosticStatus: the node's namespace (`/rw1`,
    `/`), as the contract fixes for the wheel."""
    return namespace_name(namespace)


def status_text(value: object) -> str:
    """A status value as text: booleans `true`/`false` (as ROS writes them), floats the
    shortest text that reads back to the same double, anything else `str`."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(float(value))
    return str(value)


CONTROLLER_STATUS_TOPICS = (status_topic(fqn('/', CONTROLLER_NODE)), SHARED_STATUS_TOPIC)
"""Where a recording holds the root-namespace controller's status: `~/status`, or in a bag
written before issue 20 the shared `/status` (its statuses told apart by their `name`)."""
