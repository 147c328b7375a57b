"""The closed-loop nodes' statuses follow wheel_node's diagnostics conventions (no processes).

`name` "<node>: <component>", `hardware_id` the node's namespace, ERROR on a fault, WARN on a
limit; the pacing spacecraft and the bag readers find the controller's status by its node.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from rw_ros.interface.names import CONTROLLER_NODE, status_node
from rw_ros.nodes.loop_conversions import control_status


def tick(saturated: bool = False, clamped: bool = False) -> SimpleNamespace:
    """What control_status reads of a ControlOutput."""
    return SimpleNamespace(error_deg=1.5, saturated=saturated, integral_clamped=clamped,
                           lyapunov=0.25)


@pytest.mark.parametrize('out, missing, level, message', [
    (tick(), (), DiagnosticStatus.OK, 'ok'),
    (tick(saturated=True), (), DiagnosticStatus.WARN, 'saturated'),
    (tick(clamped=True), (), DiagnosticStatus.WARN, 'integral clamped'),
    (tick(saturated=True), ('/rw2',), DiagnosticStatus.ERROR, 'wheels missing: /rw2, saturated'),
])
def test_controller_status_levels(out: SimpleNamespace, missing: tuple[str, ...], level: bytes,
                                  message: str) -> None:
    """A wheel whose telemetry is missing is a fault (ERROR); scaling and the integral's clamp
    are limits (WARN)."""
    (status,) = control_status(5_000_000_000, out, '/sat/attitude_controller_node', '/sat',
                               missing).status
    assert status.level == level and status.message == message
    assert status.name == '/sat/attitude_controller_node: attitude controller'
    assert status.hardware_id == '/sat'
    values = {kv.key: kv.value for kv in status.values}
    assert values['error_deg'] == '1.5' and values['wheels_missing'] == ','.join(missing)


def test_the_offline_bag_names_the_controller_as_the_node_does() -> None:
    """rw-ros loop --out writes the controller's status with control_status' defaults: the
    root node's name, as attitude_controller_node started by rw-ros launch has it."""
    (status,) = control_status(0, tick()).status
    assert status.name == '/attitude_controller_node: attitude controller'
    assert status.hardware_id == '/'


@pytest.mark.parametrize('name, node', [
    ('/attitude_controller_node: attitude controller', '/attitude_controller_node'),
    ('/sat/attitude_controller_node: attitude controller', '/sat/attitude_controller_node'),
    ('/attitude_controller_node', '/attitude_controller_node'),  # bags from before the names
    ('/spacecraft_node: spacecraft', '/spacecraft_node'),
])
def test_status_node_finds_the_node_of_a_status(name: str, node: str) -> None:
    assert status_node(name) == node
    assert status_node(name).endswith(CONTROLLER_NODE) is node.endswith(CONTROLLER_NODE)
