"""The interface's names live in one package (`rw_ros.interface`), built by one rule each.

No other module of rw_ros spells a node name, a command, status, telemetry or closed-loop topic,
a loop column or the controller's next-tick key; the rules (fully qualified names, logger names,
`~/status`, `hardware_id`, a status value as text) give what the contract (doc/interface.md) says.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from rw_ros.interface import closed_loop, names, telemetry

PACKAGE = Path(__file__).resolve().parents[2] / 'rw_ros'
HOME = PACKAGE / 'interface'

NODE_NAMES = ('wheel_node', 'spacecraft_node', 'attitude_controller_node', 'rw_ros_record',
              'rw_ros_view', 'rw_ros_launcher')
TOPICS = {*telemetry.WHEEL_TELEMETRY, *telemetry.WHEEL_COMMANDS,
          *closed_loop.SPACECRAFT_TELEMETRY, *closed_loop.SPACECRAFT_INPUTS,
          *closed_loop.CONTROLLER_TELEMETRY, *closed_loop.CONTROLLER_INPUTS,
          *closed_loop.CONTROLLER_WHEEL_TOPICS, *closed_loop.WHEEL_ANSWER_TOPICS,
          closed_loop.CLOCK_TOPIC, closed_loop.TF_TOPIC}
"""Every telemetry and closed-loop topic of the interface's tables (relative or absolute)."""
ALSO_NOT_TOPICS = {'momentum', 'reaction_torque', 'imbalance', 'wrench', 'status', 'temperature',
                   'bus_voltage', 'accel', 'pose', 'target_attitude'}
"""Topics whose bare word is also a CSV column, a status key or a parameter: scanned as a piece
of a path (`f'{ns}/momentum'`) and as the topic of a publisher or subscription, not alone."""
LOOP_COLUMNS = ({c for c in closed_loop.BODY_COLUMNS if c != closed_loop.TIME_COLUMN}
                | {f'_{c}' for c in closed_loop.WHEEL_COLUMNS})
"""The loop's columns (the wheels' as the piece after their prefix, `f'{name}_speed'`); `time`
is every table's first column, not the loop's alone."""
SPELLED = {
    *NODE_NAMES, *(f'/{n}' for n in NODE_NAMES), '/**/wheel_node',
    'cmd/torque', 'cmd/current', 'cmd/speed', '/cmd/', 'cmd/',
    '~/status', '/status', '/diagnostics', 'next_tick_ns',
    '/spacecraft_node/status', '/attitude_controller_node/status', 'attitude controller',
    *(t for t in TOPICS if t not in ALSO_NOT_TOPICS), *(f'/{t.lstrip("/")}' for t in TOPICS),
    *LOOP_COLUMNS,
}
"""String constants (and f-string pieces) that only rw_ros/interface/ may hold."""
TOPIC_ARGUMENT = {'create_publisher': 1, 'create_subscription': 1, 'count_publishers': 0,
                  'count_subscribers': 0, 'get_publishers_info_by_topic': 0,
                  'get_subscriptions_info_by_topic': 0}
"""rclpy's Node methods that take a topic name, and its position: a literal there is a topic
spelled outside the table, whatever its word."""


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the string constants that stand as statements (docstrings, attribute docs)."""
    return {id(node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)}


def _topic_literals(tree: ast.AST) -> set[int]:
    """ids of the string constants given as the topic of a publisher, subscription or count."""
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            at = TOPIC_ARGUMENT.get(node.func.attr)
            args = node.args[at:at + 1] if at is not None else []
            args += [k.value for k in node.keywords if at is not None and k.arg == 'topic']
            found |= {id(a) for a in args
                      if isinstance(a, ast.Constant) and isinstance(a.value, str)}
    return found


def spelled_names(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every string constant of `path` that spells an interface name."""
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    skip, topics = _docstrings(tree), _topic_literals(tree)
    return sorted((node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and id(node) not in skip and (node.value in SPELLED or id(node) in topics))


def test_the_check_finds_a_name_spelled_in_code(tmp_path: Path) -> None:
    """The check below can fail: a literal, an f-string piece, a publisher's topic, a loop
    column; not a docstring, nor a word that is also a column where it is not a topic."""
    path = tmp_path / 'm.py'
    path.write_text('"""wheel_node"""\nA = "wheel_node"\nB = f"{ns}/cmd/{mode}"\n'
                    'C = "/status"\nD = node.create_subscription(Imu, "imu2", cb, qos)\n'
                    'E = f"{ns}/momentum"\nF = rows["error_deg"]\nG = col[f"{w}_speed"]\n'
                    'H = node.create_publisher(Clock, "/clock", qos)\n'
                    'I = cfg["momentum"] + cfg["speed"]\nJ = "joint_states"\n',
                    encoding='utf-8')
    assert spelled_names(path) == [(2, 'wheel_node'), (3, '/cmd/'), (4, '/status'),
                                   (5, 'imu2'), (6, '/momentum'), (7, 'error_deg'),
                                   (8, '_speed'), (9, '/clock'), (11, 'joint_states')]


def test_the_scan_holds_every_table_topic_and_column() -> None:
    """A topic or column added to a table is scanned for as soon as it is there."""
    assert {'imu', '/imu', 'control_torque', 'attitude_error', 'external_torque',
            '/target_attitude', '/clock', 'joint_states', 'truth/joint_states',
            '/bus_voltage', 'error_deg', 'rate_x', 'total_momentum_inertial_z',
            '_motor_torque'} <= SPELLED


def test_no_module_outside_the_interface_spells_an_interface_name() -> None:
    found = {str(p.relative_to(PACKAGE)): spelled_names(p)
             for p in sorted(PACKAGE.rglob('*.py')) if HOME not in p.parents}
    assert {p: f for p, f in found.items() if f} == {}


@pytest.mark.parametrize('namespace, name, fqn', [
    ('/', 'spacecraft_node', '/spacecraft_node'),
    ('/rw1', 'wheel_node', '/rw1/wheel_node'),
    ('/rw1/', 'wheel_node', '/rw1/wheel_node'),
    ('rw1', 'wheel_node', '/rw1/wheel_node'),
    ('/sc/rw1', 'wheel_node', '/sc/rw1/wheel_node'),
])
def test_a_fully_qualified_name_is_built_one_way(namespace: str, name: str, fqn: str) -> None:
    assert names.fqn(namespace, name) == fqn


def test_the_launch_the_offline_loop_and_the_node_arguments_name_a_node_alike() -> None:
    from rw_ros.live.launch_runner import NodeLaunch
    from rw_ros.nodes.params import node_name_from_args
    from rw_ros.offline.loop import wheel_node_name

    for ns in ('/rw1', '/sc/rw2'):
        assert NodeLaunch('wheel_node', ns, 'f.yaml', False).fqn == wheel_node_name(ns) \
            == node_name_from_args(['x', '--ros-args', '-r', f'__ns:={ns}'], 'wheel_node') \
            == f'{ns}/wheel_node'


@pytest.mark.parametrize('fqn, logger', [('/rw1/wheel_node', 'rw1.wheel_node'),
                                         ('/spacecraft_node', 'spacecraft_node'),
                                         ('/sc/rw1/wheel_node', 'sc.rw1.wheel_node')])
def test_the_logger_name_is_rclpys_own(fqn: str, logger: str) -> None:
    assert names.logger_name(fqn) == logger


def test_status_topics_and_names() -> None:
    """Every node but the wheel has its status on `~/status`; one hardware_id rule, the
    namespace; a status names its node and its component."""
    assert names.status_topic('/spacecraft_node') == '/spacecraft_node/status'
    assert names.CONTROLLER_STATUS_TOPICS == ('/attitude_controller_node/status', '/status')
    assert [names.hardware_id(ns) for ns in ('/', '/rw1', '/rw1/')] == ['/', '/rw1', '/rw1']
    assert names.status_name('/rw1/wheel_node') == '/rw1/wheel_node: wheel'
    assert names.status_name('/attitude_controller_node', names.CONTROLLER_COMPONENT) == \
        '/attitude_controller_node: attitude controller'
    assert names.status_node('/attitude_controller_node: attitude controller') == \
        '/attitude_controller_node'


def test_a_status_value_is_written_by_one_rule() -> None:
    import numpy as np

    assert [names.status_text(v) for v in (True, False, 0.1, np.float64(0.1), 3, 'x')] == \
        ['true', 'false', '0.1', '0.1', '3', 'x']


def test_command_topics_and_modes() -> None:
    assert names.COMMAND_TOPICS == {'cmd/torque': 'torque', 'cmd/current': 'current',
                                    'cmd/speed': 'speed'}


def test_a_bag_from_before_the_status_topics_gives_the_same_loop_columns(
        tmp_path: Path) -> None:
    """A closed loop recorded when the controller published on the shared `/status`: its
    error_deg is read from there as it is read from `~/status` now."""
    import numpy as np

    from rw_ros.cli import main
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.closed_loop import loop_columns
    from rw_ros.live.demo import demo_params
    from rw_ros.resources import config_path

    params = demo_params(config_path('closed_loop.yaml'), tmp_path / 'demo.yaml')
    assert main(['loop', '--params-file', str(params), '--duration', '2',
                 '--out', str(tmp_path / 'bag')]) == 0
    bag = open_bag(tmp_path / 'bag')
    assert '/status' not in bag.types and bag.wheels() == ['/rw1', '/rw2', '/rw3', '/rw4']
    new = dict(bag.messages)
    old = dict(new)
    old['/status'] = old.pop('/attitude_controller_node/status')
    with_status, without = loop_columns(new), loop_columns(
        {k: v for k, v in new.items() if k != '/attitude_controller_node/status'})
    assert not np.array_equal(with_status['error_deg'], without['error_deg'])
    for name, column in loop_columns(old).items():
        np.testing.assert_array_equal(column, with_status[name], err_msg=name)
