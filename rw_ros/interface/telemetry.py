"""The wheel's telemetry as one table: topics, types, QoS, and per field its CSV column.

`WHEEL_FIELDS` is the one definition of what the wheel reports: per field the core's `Output`
attribute, the CSV column of ``rw-ros simulate``, the topic and message path that carry it (or
none: a CSV-only column), the unit and the frame. From it come simulate's columns and rows
(`COLUMNS`, `rw_ros.offline.simulate.output_row`), the topics wheel_node publishes
(`WHEEL_TELEMETRY`), and `wheel_columns`, which walks it over recorded messages so that a bag
and a CSV of the same run feed the same figures; the message builders
(`rw_ros.nodes.conversions`), the CDR encoders (`rw_ros.nodes.cdr`) and the tables of
doc/interface.md are checked against it (test/interface/test_interface.py). Works on any
messages with the ROS field names (rosbags' or rclpy's classes); imports neither.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from rw_ros.interface.names import COMMAND_TOPICS, STATUS_TOPIC

Messages = Mapping[str, list[tuple[int, Any]]]
"""Topic -> [(receive time ns, message)], as a bag holds them."""


class TelemetryError(ValueError):
    """Recorded messages that do not give a wheel's columns (a topic missing, no common cycle)."""


# Contract topic names (relative to a wheel namespace), each spelled here once.
JOINT_STATES_TOPIC = 'joint_states'
MOMENTUM_TOPIC = 'momentum'
REACTION_TORQUE_TOPIC = 'reaction_torque'
IMBALANCE_TOPIC = 'imbalance'
WRENCH_TOPIC = 'wrench'
TRUTH_TOPIC = 'truth/joint_states'
TEMPERATURE_TOPIC = 'temperature'
BUS_VOLTAGE_TOPIC = 'bus_voltage'
"""The wheel's supply voltage in (std_msgs/Float64, V), beside its command topics."""

WHEEL_TELEMETRY = {
    JOINT_STATES_TOPIC: 'sensor_msgs/msg/JointState',
    MOMENTUM_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
    REACTION_TORQUE_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
    IMBALANCE_TOPIC: 'geometry_msgs/msg/WrenchStamped',
    WRENCH_TOPIC: 'geometry_msgs/msg/WrenchStamped',
    STATUS_TOPIC: 'diagnostic_msgs/msg/DiagnosticArray',
    TRUTH_TOPIC: 'sensor_msgs/msg/JointState',
    TEMPERATURE_TOPIC: 'sensor_msgs/msg/Temperature',
}
"""The per-cycle telemetry topics of a wheel_node: the contract's six in its order, then the
exact state (`truth/joint_states`; `joint_states` carries the tachometer's reading) and the
bearing temperature (°C; thermal.*)."""

# STATUS_TOPIC (names.py): the wheel's per-cycle DiagnosticArray; its fields are the keys of
# its values.

TOPIC_RATES = {STATUS_TOPIC: 'telemetry.status_rate', IMBALANCE_TOPIC: 'telemetry.imbalance_rate',
               TEMPERATURE_TOPIC: 'telemetry.temperature_rate',
               TRUTH_TOPIC: 'telemetry.truth_rate'}
"""The topics a wheel may send at a fraction of `publish_rate`, and the wheel parameter of each
(Hz, a divisor of publish_rate; default publish_rate): what a human or an analysis reads. The
others are always at publish_rate: `joint_states` and `momentum` are what a controller and
spacecraft_node read every cycle, and `reaction_torque` and `wrench` are averages over the one
period ending at their stamp, so a thinned stream of them would lose impulse."""

OPTIONAL_TELEMETRY = frozenset({TRUTH_TOPIC, TEMPERATURE_TOPIC})
"""Topics whose absence or late start does not remove rows (their columns are NaN there)."""

WHEEL_COMMANDS = {**COMMAND_TOPICS, BUS_VOLTAGE_TOPIC: 'bus_voltage'}
"""Command topics of a wheel (std_msgs/msg/Float64) -> the kind of input they carry."""

FLOAT64 = 'std_msgs/msg/Float64'


@dataclass(frozen=True)
class QosSpec:
    """A QoS profile as plain values, for rclpy's `QoSProfile` and a bag's metadata alike."""

    depth: int
    reliable: bool = True
    transient_local: bool = False


TELEMETRY_QOS = QosSpec(depth=1000, reliable=True)
"""What wheel_node offers on its telemetry topics (and `/diagnostics`), KEEP_LAST, volatile:
deep enough to hold the burst of cycles published when the loop catches up after a late
wake-up, and a second of a 1 kHz wheel's cycles for a reliable subscriber (a recorder) that
stalls: the writer keeps the last `depth` samples until they are acknowledged."""

COMMAND_QOS = QosSpec(depth=10, reliable=False)
"""What wheel_node's command subscriptions ask (`cmd/*`, `bus_voltage`, body_accel_topic),
KEEP_LAST, volatile: a best-effort subscription connects to reliable and best-effort publishers
alike."""

CLOCK_QOS = QosSpec(depth=10, reliable=False)
"""What a `/clock` subscription asks (wheel_node under use_sim_time, `rw-ros launch`'s clock
helper), KEEP_LAST, volatile, best effort: it hears the spacecraft's reliable clock too."""


@dataclass(frozen=True)
class Field:
    """One field of the wheel's telemetry: where the core has it, the CSV and the message.

    ``output`` is the attribute of `rw_ros.model.wheel.Output` (``index`` its component for a
    vector); ``column`` the CSV column of ``rw-ros simulate``; ``topic`` the wheel topic that
    carries it (None: the CSV only) and ``path`` an attribute path into that message
    (``vector.x``, ``velocity[0]``), or for ``status`` the key of one of its values (text,
    converted by ``kind``); ``frame`` ``body`` for a body-frame vector component, ``spin
    axis`` for a signed scalar about the wheel's axis, '' otherwise.
    """

    column: str
    output: str
    topic: str | None
    path: str
    unit: str
    frame: str = ''
    kind: str = 'float'  # 'float', 'str', 'list' (';'-joined in the CSV, ',' in status), 'bool'
    index: int | None = None
    required: bool = False  # one of the contract's required CSV columns

    @property
    def group(self) -> str:
        """The column's name without its axis (``momentum`` for ``momentum_x``)."""
        return self.column[:-2] if self.index is not None else self.column


def _vector(prefix: str, output: str, topic: str, path: str, unit: str,
            required: bool = False) -> tuple[Field, ...]:
    return tuple(Field(f'{prefix}_{a}', output, topic, f'{path}.{a}', unit, 'body', index=i,
                       required=required) for i, a in enumerate('xyz'))


_AXIS = 'spin axis'

WHEEL_FIELDS: tuple[Field, ...] = (
    Field('speed', 'measured_speed_rad_s', JOINT_STATES_TOPIC, 'velocity[0]', 'rad/s', _AXIS,
          required=True),
    Field('angle', 'measured_angle_rad', JOINT_STATES_TOPIC, 'position[0]', 'rad', _AXIS,
          required=True),
    Field('motor_torque', 'motor_torque_nm', JOINT_STATES_TOPIC, 'effort[0]', 'N·m', _AXIS,
          required=True),
    Field('friction_torque', 'friction_torque_nm', STATUS_TOPIC, 'friction_torque_nm', 'N·m',
          _AXIS, required=True),
    Field('current', 'current_a', STATUS_TOPIC, 'current_a', 'A', required=True),
    Field('bus_power', 'bus_power_w', STATUS_TOPIC, 'bus_power_w', 'W', required=True),
    *_vector('momentum', 'momentum_body', MOMENTUM_TOPIC, 'vector', 'N·m·s', True),
    *_vector('reaction_torque', 'reaction_torque_body', REACTION_TORQUE_TOPIC, 'vector', 'N·m',
             True),
    *_vector('imbalance_force', 'imbalance_force_body', IMBALANCE_TOPIC, 'wrench.force', 'N',
             True),
    *_vector('imbalance_torque', 'imbalance_torque_body', IMBALANCE_TOPIC, 'wrench.torque', 'N·m',
             True),
    Field('mode', 'mode', STATUS_TOPIC, 'mode', '', kind='str'),
    Field('command', 'command', STATUS_TOPIC, 'command', 'N·m, A or rad/s'),
    Field('command_clipped', 'command_clipped', STATUS_TOPIC, 'command_clipped', '', kind='bool'),
    Field('limits', 'limits', STATUS_TOPIC, 'limits', '', kind='list'),
    Field('faults', 'faults', STATUS_TOPIC, 'faults', '', kind='list'),
    Field('bus_voltage', 'bus_voltage_v', STATUS_TOPIC, 'bus_voltage_v', 'V'),
    *_vector('wrench_force', 'wrench_force_body', WRENCH_TOPIC, 'wrench.force', 'N'),
    *_vector('wrench_torque', 'wrench_torque_body', WRENCH_TOPIC, 'wrench.torque', 'N·m'),
    # The energy balance (doc/model.md §6) is for offline analysis: no topic carries it.
    Field('kinetic_energy', 'kinetic_energy_j', None, '', 'J'),
    Field('motor_work', 'motor_work_j', None, '', 'J'),
    Field('friction_work', 'friction_work_j', None, '', 'J'),
    Field('true_speed', 'speed_rad_s', TRUTH_TOPIC, 'velocity[0]', 'rad/s', _AXIS),
    Field('true_angle', 'angle_rad', TRUTH_TOPIC, 'position[0]', 'rad', _AXIS),
    Field('temperature', 'temperature_c', TEMPERATURE_TOPIC, 'temperature', '°C'),
)
"""Every CSV column of ``rw-ros simulate`` but ``time`` (the header stamp), in the CSV's order."""

REQUIRED_COLUMNS = ('time', *(f.column for f in WHEEL_FIELDS if f.required))
"""The columns the contract requires, in its order."""

EXTRA_COLUMNS = tuple(f.column for f in WHEEL_FIELDS if not f.required)
"""Columns after the required ones."""

COLUMNS = REQUIRED_COLUMNS + EXTRA_COLUMNS
"""The CSV columns of ``rw-ros simulate``, in order."""

TOPIC_FIELDS = tuple(f for f in WHEEL_FIELDS if f.topic is not None)
"""The fields a wheel topic carries (what a bag of a wheel gives back)."""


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


def status_value(msg: Any, key: str) -> str | None:
    """The text of the value `key` in a DiagnosticArray (its first status that has it), or None."""
    for status in msg.status:
        for kv in status.values:
            if kv.key == key:
                return kv.value
    return None


def column_value(kind: str, value: Any) -> Any:
    """A recorded value (text of a status, or a number) as the CSV column of its kind holds it."""
    if kind in ('str', 'list'):
        return '' if value is None else str(value).replace(',', ';')
    if kind == 'bool':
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
    text); so does a topic sent below publish_rate (``telemetry.*_rate``) between its own
    stamps. Raises TelemetryError.
    """
    fields = [f for f in TOPIC_FIELDS if only is None or f.column in set(only)]
    needed = {JOINT_STATES_TOPIC} | {f.topic for f in fields}
    present = [t for t in WHEEL_TELEMETRY
               if t in needed and f'{namespace}/{t}' in messages
               and messages[f'{namespace}/{t}']]
    if JOINT_STATES_TOPIC not in present:
        raise TelemetryError(f'no messages on {namespace}/{JOINT_STATES_TOPIC}')
    by_topic = {topic: {stamp_ns(m): m for _, m in messages.get(f'{namespace}/{topic}', [])}
                for topic in present}
    # The truth topic is an addition: it gives its columns where present, never fewer rows;
    # so does a topic the wheel sent below publish_rate (TOPIC_RATES).
    sparse = {t for t in present if t in TOPIC_RATES
              and _sparser(by_topic[t], by_topic[JOINT_STATES_TOPIC])}
    stamps = sorted(set.intersection(*(set(by_topic[t]) for t in present
                                       if t not in OPTIONAL_TELEMETRY and t not in sparse)))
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
            elif field.topic == STATUS_TOPIC:
                value = status_value(msg, field.path)
            else:
                value = _get(msg, field.path)
            values.append(column_value(field.kind, value))
        columns[field.column] = np.array(values, dtype=object if field.kind != 'float'
                                         else np.float64)
    columns['stamp_ns'] = np.array(stamps, dtype=np.int64)
    return columns


def _sparser(stamps: Iterable[int], cycle_stamps: Iterable[int]) -> bool:
    """Whether a topic's stamps step by n >= 2 cycles of the other's (medians): a rate of
    publish_rate / n, not a topic that a recorder began to hear late or lost a few of."""
    steps, cycles = (np.diff(np.sort(np.fromiter(s, dtype=np.int64)))
                     for s in (stamps, cycle_stamps))
    return bool(steps.size and cycles.size
                and np.median(steps) >= 1.5 * np.median(cycles))


def commands(messages: Messages, namespace: str) -> list[tuple[int, str, float]]:
    """(receive time ns, kind, value) of a wheel's recorded commands and bus voltages, in order."""
    out = []
    for topic, kind in WHEEL_COMMANDS.items():
        for t_ns, msg in messages.get(f'{namespace}/{topic}', []):
            out.append((t_ns, kind, float(msg.data)))
    out.sort(key=lambda x: x[0])
    return out


# ------------------------------------------------------------------------------- wheels, statuses
def wheel_namespace(topic: str) -> str | None:
    """The wheel namespace of a `<ns>/joint_states` topic ('' for the root), else None.

    A wheel's `<ns>/truth/joint_states` (the exact state beside the measured one) is the same
    wheel, not a wheel of its own.
    """
    if not topic.endswith('/joint_states') and topic != 'joint_states':
        return None
    ns = topic[:-len('joint_states')].rstrip('/')
    return None if ns.rsplit('/', 1)[-1] == 'truth' else ns


def status_node(name: str) -> str:
    """The node a DiagnosticStatus `name` reports on: "<node>: <component>" -> "<node>"
    (a name without a component, as bags recorded before that convention have it, whole)."""
    return name.split(': ', 1)[0]
