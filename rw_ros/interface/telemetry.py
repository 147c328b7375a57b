"""The wheel's topics as one table: types, message fields and the CSV columns they carry.

`WHEEL_FIELDS` says which field of which wheel topic holds which column of ``rw-ros
simulate``'s CSV; `wheel_columns` walks it over recorded messages, so that a bag and a CSV of the
same run feed the same figures. Works on any messages with the ROS field names (rosbags' or
rclpy's classes); imports neither.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

Messages = Mapping[str, list[tuple[int, Any]]]
"""Topic -> [(receive time ns, message)], as a bag holds them."""


class TelemetryError(ValueError):
    """Recorded messages that do not give a wheel's columns (a topic missing, no common cycle)."""


# Contract topic names (relative to a wheel namespace) and their types.
WHEEL_TELEMETRY = {
    'joint_states': 'sensor_msgs/msg/JointState',
    'momentum': 'geometry_msgs/msg/Vector3Stamped',
    'reaction_torque': 'geometry_msgs/msg/Vector3Stamped',
    'imbalance': 'geometry_msgs/msg/WrenchStamped',
    'wrench': 'geometry_msgs/msg/WrenchStamped',
    'status': 'diagnostic_msgs/msg/DiagnosticArray',
    'truth/joint_states': 'sensor_msgs/msg/JointState',
    'temperature': 'sensor_msgs/msg/Temperature',
}
"""The per-cycle telemetry topics of a wheel_node: the contract's six in its order, then the
exact state (`truth/joint_states`; `joint_states` carries the tachometer's reading) and the
bearing temperature (°C; thermal.*)."""

OPTIONAL_TELEMETRY = frozenset({'truth/joint_states', 'temperature'})
"""Topics whose absence or late start does not remove rows (their columns are NaN there)."""

WHEEL_COMMANDS = {'cmd/torque': 'torque', 'cmd/current': 'current', 'cmd/speed': 'speed',
                  'bus_voltage': 'bus_voltage'}
"""Command topics of a wheel (std_msgs/msg/Float64) -> the kind of input they carry."""

FLOAT64 = 'std_msgs/msg/Float64'


@dataclass(frozen=True)
class Field:
    """One CSV column of ``rw-ros simulate`` and the wheel message field that carries it.

    ``path`` is an attribute path into the message (``vector.x``, ``velocity[0]``); a ``status``
    path is the key of one of its values (strings, converted by ``kind``).
    """

    column: str
    topic: str
    path: str
    unit: str
    kind: str = 'float'  # 'float', 'str' (comma lists become ';' as in the CSV), 'bool'


def _vector(prefix: str, topic: str, path: str, unit: str) -> tuple[Field, ...]:
    return tuple(Field(f'{prefix}_{a}', topic, f'{path}.{a}', unit) for a in 'xyz')


WHEEL_FIELDS: tuple[Field, ...] = (
    Field('speed', 'joint_states', 'velocity[0]', 'rad/s'),
    Field('angle', 'joint_states', 'position[0]', 'rad'),
    Field('motor_torque', 'joint_states', 'effort[0]', 'N·m'),
    Field('friction_torque', 'status', 'friction_torque_nm', 'N·m'),
    Field('current', 'status', 'current_a', 'A'),
    Field('bus_power', 'status', 'bus_power_w', 'W'),
    *_vector('momentum', 'momentum', 'vector', 'N·m·s'),
    *_vector('reaction_torque', 'reaction_torque', 'vector', 'N·m'),
    *_vector('imbalance_force', 'imbalance', 'wrench.force', 'N'),
    *_vector('imbalance_torque', 'imbalance', 'wrench.torque', 'N·m'),
    Field('mode', 'status', 'mode', '', 'str'),
    Field('command', 'status', 'command', 'N·m, A or rad/s'),
    Field('command_clipped', 'status', 'command_clipped', '', 'bool'),
    Field('limits', 'status', 'limits', '', 'str'),
    Field('faults', 'status', 'faults', '', 'str'),
    Field('bus_voltage', 'status', 'bus_voltage_v', 'V'),
    *_vector('wrench_force', 'wrench', 'wrench.force', 'N'),
    *_vector('wrench_torque', 'wrench', 'wrench.torque', 'N·m'),
    Field('true_speed', 'truth/joint_states', 'velocity[0]', 'rad/s'),
    Field('true_angle', 'truth/joint_states', 'position[0]', 'rad'),
    Field('temperature', 'temperature', 'temperature', '°C'),
)
"""Every CSV column a wheel's topics carry (all but ``time``, which is the header stamp)."""


def stamp_ns(msg: Any) -> int:
    """The header stamp of a message, ns."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _get(msg: Any, path: str) -> Any:
    for part in path.split('.'):
        name, _, index = part.partition('[')
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index[:-1])]
    return msg


def _status_value(msg: Any, key: str) -> str | None:
    for status in msg.status:
        for kv in status.values:
            if kv.key == key:
                return kv.value
    return None


def _convert(field: Field, value: Any) -> Any:
    if field.kind == 'str':
        return '' if value is None else str(value).replace(',', ';')
    if field.kind == 'bool':
        return value == 'true'
    try:
        return float(value) if value is not None else math.nan
    except ValueError:
        return math.nan


def wheel_columns(messages: Messages, namespace: str,
                  only: Iterable[str] | None = None) -> dict[str, np.ndarray]:
    """The CSV columns of one wheel (all, or those named in ``only``): a row per common cycle.

    ``namespace`` is '' for the root or like '/rw1'. The rows are the stamps common to the
    wheel's telemetry topics present (a recorder that subscribed to one topic later starts that
    topic later); ``time`` is s since the first row. A topic absent gives NaN columns ('' for
    text). Raises TelemetryError.
    """
    fields = [f for f in WHEEL_FIELDS if only is None or f.column in set(only)]
    needed = {'joint_states'} | {f.topic for f in fields}
    present = [t for t in WHEEL_TELEMETRY
               if t in needed and f'{namespace}/{t}' in messages
               and messages[f'{namespace}/{t}']]
    if 'joint_states' not in present:
        raise TelemetryError(f'no messages on {namespace}/joint_states')
    by_topic = {topic: {stamp_ns(m): m for _, m in messages.get(f'{namespace}/{topic}', [])}
                for topic in present}
    # The truth topic is an addition: it gives its columns where present, never fewer rows.
    stamps = sorted(set.intersection(*(set(by_topic[t]) for t in present
                                       if t not in OPTIONAL_TELEMETRY)))
    if not stamps:
        raise TelemetryError(f'the topics of {namespace or "/"} share no stamp')
    t0 = stamps[0]
    columns: dict[str, np.ndarray] = {'time': np.array([(s - t0) * 1e-9 for s in stamps])}
    for field in fields:
        msgs = by_topic.get(field.topic, {})
        values = []
        for s in stamps:
            msg = msgs.get(s)
            if msg is None:
                value = None
            elif field.topic == 'status':
                value = _status_value(msg, field.path)
            else:
                value = _get(msg, field.path)
            values.append(_convert(field, value))
        columns[field.column] = np.array(values, dtype=object if field.kind != 'float'
                                         else np.float64)
    columns['stamp_ns'] = np.array(stamps, dtype=np.int64)
    return columns


def commands(messages: Messages, namespace: str) -> list[tuple[int, str, float]]:
    """(receive time ns, kind, value) of a wheel's recorded commands and bus voltages, in order."""
    out = []
    for topic, kind in WHEEL_COMMANDS.items():
        for t_ns, msg in messages.get(f'{namespace}/{topic}', []):
            out.append((t_ns, kind, float(msg.data)))
    out.sort(key=lambda x: x[0])
    return out




# ---------------------------------------------------------------------------------- closed loop
def wheel_namespace(topic: str) -> str | None:
    """The wheel namespace of a `<ns>/joint_states` topic ('' for the root), else None.

    A wheel's `<ns>/truth/joint_states` (the exact state beside the measured one) is the same
    wheel, not a wheel of its own.
    """
    if not topic.endswith('/joint_states') and topic != 'joint_states':
        return None
    ns = topic[:-len('joint_states')].rstrip('/')
    return None if ns.rsplit('/', 1)[-1] == 'truth' else ns


def loop_wheels(messages: Messages) -> list[str]:
    """Namespaces of the wheels recorded with a closed loop: `<ns>/joint_states` topics, sorted."""
    return sorted(ns for ns in map(wheel_namespace, messages) if ns)


def _by_stamp(messages: Messages, topic: str) -> dict[int, Any]:
    """Stamp ns -> the first message with it (a node that republishes while held sends twins)."""
    out: dict[int, Any] = {}
    for _, msg in messages.get(topic, []):
        out.setdefault(stamp_ns(msg), msg)
    return out


def _held(series: dict[int, Any], stamps: list[int]) -> list[Any]:
    """Per stamp, the message with the latest stamp at or before it (None before the first)."""
    keys = sorted(series)
    out, j, last = [], 0, None
    for s in stamps:
        while j < len(keys) and keys[j] <= s:
            last = series[keys[j]]
            j += 1
        out.append(last)
    return out


def status_node(name: str) -> str:
    """The node a DiagnosticStatus `name` reports on: "<node>: <component>" -> "<node>"
    (a name without a component, as bags recorded before that convention have it, whole)."""
    return name.split(': ', 1)[0]


def _controller_status(messages: Messages, key: str) -> dict[int, float]:
    """Stamp -> a float value of attitude_controller_node's status (its `~/status`; `/status`
    in a bag written before issue 20)."""
    from rw_ros.interface.names import CONTROLLER_STATUS_TOPICS

    out: dict[int, float] = {}
    for _, msg in (m for t in CONTROLLER_STATUS_TOPICS for m in messages.get(t, [])):
        for status in msg.status:
            if status_node(status.name).endswith('attitude_controller_node'):
                value = {kv.key: kv.value for kv in status.values}.get(key)
                if value is not None:
                    out.setdefault(stamp_ns(msg), _convert(Field(key, 'status', key, ''), value))
    return out


def loop_columns(messages: Messages, target_xyzw: Sequence[float] | None = None,
                 wheels: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """The `rw-ros loop` CSV columns of a recorded closed loop: one row per `/imu` stamp.

    As `rw-ros loop` writes them: `sigma_*` and `control_torque_*` are the controller's latest
    tick at or before the row, `<w>_command` the command the wheel applied over the next cycle
    (its `status` one cycle later; at the last cycle, the latest `cmd/*` received by then).
    `error_deg` is the angle from `target_xyzw` (x y z w) when given, else the controller's
    `status` value `error_deg` of its latest tick (so between ticks it is held), else
    4·atan|σ_BR| (relative to the reference). ``time`` is s since the first imu; absent topics
    give NaN. Raises TelemetryError without imu.
    """
    from rw_ros.offline.loop import BODY_COLUMNS, WHEEL_COLUMNS, column_name, error_angle_deg

    imu = _by_stamp(messages, '/imu')
    if not imu:
        raise TelemetryError('no messages on /imu: not a closed loop')
    stamps = sorted(imu)
    nan3 = (math.nan,) * 3

    def vec(msg: Any) -> tuple[float, float, float]:
        return nan3 if msg is None else (msg.vector.x, msg.vector.y, msg.vector.z)

    sigma = [vec(m) for m in _held(_by_stamp(messages, '/attitude_error'), stamps)]
    torque = [vec(m) for m in _held(_by_stamp(messages, '/control_torque'), stamps)]
    momentum = _by_stamp(messages, '/angular_momentum')
    rows = []
    for k, s in enumerate(stamps):
        m = imu[s]
        q = (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w)
        w = (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z)
        rows.append([(s - stamps[0]) * 1e-9, *q, *w, math.nan, *sigma[k], *torque[k],
                     *vec(momentum.get(s))])
    table = np.array(rows, dtype=np.float64).reshape(-1, len(BODY_COLUMNS))
    columns = {name: table[:, i] for i, name in enumerate(BODY_COLUMNS)}
    columns['error_deg'] = _error_deg(messages, stamps, columns, sigma, target_xyzw,
                                      error_angle_deg)
    for ns in loop_wheels(messages) if wheels is None else wheels:
        values = _wheel_loop_values(messages, ns, stamps)
        for c in WHEEL_COLUMNS:
            columns[f'{column_name(ns)}_{c}'] = values[c]
    return columns


def _error_deg(messages: Messages, stamps: list[int], columns: dict[str, np.ndarray],
               sigma: list[tuple[float, ...]], target_xyzw: Sequence[float] | None,
               angle: Any) -> np.ndarray:
    """error_deg per row: from the target, else the controller's status, else from σ."""
    if target_xyzw is not None:
        target = [float(v) for v in target_xyzw]
        q = np.column_stack([columns[c] for c in ('qx', 'qy', 'qz', 'qw')])
        return np.array([angle(target, row) for row in q.tolist()])
    status = _controller_status(messages, 'error_deg')
    if status:
        held = _held(status, stamps)
        return np.array([math.nan if v is None else v for v in held], dtype=np.float64)
    return np.degrees(4.0 * np.arctan(np.linalg.norm(np.array(sigma), axis=1)))


def _wheel_loop_values(messages: Messages, ns: str, stamps: list[int]) -> dict[str, np.ndarray]:
    """speed, command and motor_torque of one wheel at the given stamps (NaN where absent)."""
    joints = _by_stamp(messages, f'{ns}/joint_states')
    status = _by_stamp(messages, f'{ns}/status')
    cycle = sorted(joints)
    period = int(np.median(np.diff(cycle))) if len(cycle) > 1 else 0
    sent = sorted((t, float(m.data)) for topic in ('torque', 'current', 'speed')
                  for t, m in messages.get(f'{ns}/cmd/{topic}', []))
    speed, command, motor = [], [], []
    for s in stamps:
        js = joints.get(s)
        speed.append(js.velocity[0] if js is not None else math.nan)
        motor.append(js.effort[0] if js is not None else math.nan)
        applied = status.get(s + period)
        if applied is None and sent and sent[0][0] <= s:  # the last cycle: the latest command
            command.append(max((c for c in sent if c[0] <= s), key=lambda c: c[0])[1])
            continue
        applied = applied if applied is not None else status.get(s)
        value = _status_value(applied, 'command') if applied is not None else None
        command.append(_convert(Field('command', 'status', 'command', ''), value))
    return {'speed': np.array(speed, dtype=np.float64),
            'command': np.array(command, dtype=np.float64),
            'motor_torque': np.array(motor, dtype=np.float64)}
