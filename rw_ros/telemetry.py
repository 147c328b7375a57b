"""The wheel's topics as one table: types, message fields and the CSV columns they carry.

`WHEEL_FIELDS` says which field of which wheel topic holds which column of ``rw-ros
simulate``'s CSV; `wheel_columns` walks it over recorded messages, so that a bag and a CSV of the
same run feed the same figures. Works on any messages with the ROS field names (rosbags' or
rclpy's classes); imports neither.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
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
}
"""The per-cycle telemetry topics of a wheel_node: the contract's six in its order, then the
exact state (`truth/joint_states`; `joint_states` carries the tachometer's reading)."""

OPTIONAL_TELEMETRY = frozenset({'truth/joint_states'})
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


