"""The closed loop's CSV columns (``rw-ros loop``) as one table, and their reader from messages.

`BODY_COLUMNS` and `WHEEL_COLUMNS` are the one definition of the loop's columns: `ClosedLoop`
(rw_ros.offline.loop) writes its rows in their order, `loop_columns` gives them back from the
messages of a recorded loop (a bag of the live nodes, or of ``rw-ros loop --out DIR``), the
demo and the plots read them by name. `RENAMED` maps the names of older releases to today's,
so that a CSV written before a rename still reads (`current_name`; CHANGELOG.rst lists them).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from rw_ros.interface.names import (
    COMMAND_TOPICS,
    CONTROLLER_NODE,
    CONTROLLER_STATUS_TOPICS,
    DIAGNOSTICS_TOPIC,
    SPACECRAFT_NODE,
    fqn,
    namespace_name,
    status_topic,
)
from rw_ros.interface.telemetry import (
    FLOAT64,
    JOINT_STATES_TOPIC,
    MOMENTUM_TOPIC,
    STATUS_TOPIC,
    WHEEL_COMMANDS,
    WHEEL_TELEMETRY,
    WRENCH_TOPIC,
    Messages,
    TelemetryError,
    column_value,
    stamp_ns,
    status_node,
    status_value,
    wheel_namespace,
)

BODY_FRAME = 'body'
"""The spacecraft body's frame (its vectors' `frame_id`, the child of the pose)."""
INERTIAL_FRAME = 'inertial'
"""The inertial frame (the total momentum's `frame_id`, the parent of the pose)."""

CLOCK_TOPIC = '/clock'
"""The paced spacecraft's model time (rosgraph_msgs/Clock, `clock.publish`)."""

POSE_TOPIC = 'pose'
"""The body's attitude as a pose (geometry_msgs/PoseStamped), `inertial` -> `body`, for viewers
that draw a pose or a transform tree (issue 22); relative to the spacecraft's namespace."""

WHEEL_ANSWER_TOPICS = (WRENCH_TOPIC, MOMENTUM_TOPIC)
"""A wheel's telemetry (relative to its namespace) that the paced spacecraft waits for in each
period before its clock advances."""

IMU_TOPIC = 'imu'
"""The body's attitude and rates (sensor_msgs/Imu), what the controller closes the loop on."""
ANGULAR_MOMENTUM_TOPIC = 'angular_momentum'
"""The total angular momentum of body and wheels, inertial frame."""
ACCEL_TOPIC = 'accel'
"""The body's angular acceleration (a wheel's body_accel_topic follows it)."""
CONTROL_TORQUE_TOPIC = 'control_torque'
"""The controller's commanded body torque (N·m, body frame)."""
ATTITUDE_ERROR_TOPIC = 'attitude_error'
"""The controller's σ_BR (MRP of the body relative to the target)."""
EXTERNAL_TORQUE_TOPIC = 'external_torque'
"""A disturbance torque on the body (N·m, body frame), held until the next one."""
TARGET_ATTITUDE_TOPIC = 'target_attitude'
"""A new target for the controller (x y z w), as its `target_attitude` parameter."""

SPACECRAFT_TELEMETRY = {
    IMU_TOPIC: 'sensor_msgs/msg/Imu',
    ANGULAR_MOMENTUM_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
    ACCEL_TOPIC: 'geometry_msgs/msg/AccelStamped',
    POSE_TOPIC: 'geometry_msgs/msg/PoseStamped',
}
"""The topics spacecraft_node publishes every period (besides its `~/status`), with their types:
what `rw_ros.nodes.loop_conversions.body_messages` builds, live and for `rw-ros loop --out`."""

CONTROLLER_TELEMETRY = {
    CONTROL_TORQUE_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
    ATTITUDE_ERROR_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
}
"""The topics attitude_controller_node publishes every tick (besides its `~/status` and the
wheels' commands), with their types (`control_messages`)."""

SPACECRAFT_INPUTS = {EXTERNAL_TORQUE_TOPIC: 'geometry_msgs/msg/Vector3Stamped'}
"""The topics spacecraft_node subscribes to besides each wheel's WHEEL_ANSWER_TOPICS (and,
pacing, CONTROL_TORQUE_TOPIC and the controller's status), with their types."""

CONTROLLER_INPUTS = {IMU_TOPIC: 'sensor_msgs/msg/Imu',
                     TARGET_ATTITUDE_TOPIC: 'geometry_msgs/msg/QuaternionStamped'}
"""The topics attitude_controller_node subscribes to besides each wheel's telemetry
(CONTROLLER_WHEEL_TOPICS), with their types."""

CONTROLLER_WHEEL_TOPICS = {MOMENTUM_TOPIC: 'geometry_msgs/msg/Vector3Stamped',
                           JOINT_STATES_TOPIC: 'sensor_msgs/msg/JointState'}
"""A wheel's telemetry (relative to its namespace) that the controller reads at each tick,
with their types."""

TF_TOPIC = '/tf'
"""`rw-ros view`'s transform tree (foxglove.FrameTransforms, not a ROS topic): `inertial` ->
`body` from `pose`, `body` -> one frame per wheel (`wheel_frame`)."""


def wheel_frame(namespace: str) -> str:
    """The frame of a wheel in `rw-ros view`'s tree: its namespace without '/' (`/rw1` ->
    `rw1`), z along its spin axis, at its position in the body."""
    return namespace.strip('/').replace('/', '_') or 'wheel'


CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'
TF_TYPE = 'foxglove.FrameTransforms'
"""TF_TOPIC's schema: Foxglove's own message (protobuf), not a ROS 2 type."""


def loop_topic_types(wheels: Iterable[str]) -> dict[str, str]:
    """Every topic of a closed loop with these wheel namespaces, absolute, with its type: each
    wheel's telemetry and commands, the spacecraft's and the controller's, their statuses,
    `/diagnostics`, `/clock` and `rw-ros view`'s TF_TOPIC (what a saved layout may name)."""
    status_type = WHEEL_TELEMETRY[STATUS_TOPIC]
    types = {f'/{t}': k for t, k in {**SPACECRAFT_TELEMETRY, **CONTROLLER_TELEMETRY}.items()}
    for ns in wheels:
        prefix = namespace_name(ns).rstrip('/')
        types |= {f'{prefix}/{t}': k for t, k in WHEEL_TELEMETRY.items()}
        types |= {f'{prefix}/{t}': FLOAT64 for t in WHEEL_COMMANDS}
    types |= {status_topic(fqn('/', n)): status_type for n in (SPACECRAFT_NODE, CONTROLLER_NODE)}
    return types | {DIAGNOSTICS_TOPIC: status_type, CLOCK_TOPIC: CLOCK_TYPE, TF_TOPIC: TF_TYPE}


def loop_topics(wheels: Iterable[str]) -> set[str]:
    """The topics of `loop_topic_types`, absolute."""
    return set(loop_topic_types(wheels))


TIME_COLUMN = 'time'
"""s since the loop's start."""
ATTITUDE_COLUMNS = ('qx', 'qy', 'qz', 'qw')
RATE_COLUMNS = ('rate_x', 'rate_y', 'rate_z')
"""The body rates (rad/s, body frame); spacecraft_node's status reports them by these keys."""
ERROR_COLUMN = 'error_deg'
"""The angle to the target (deg); the controller's status reports it by this key."""
BODY_COLUMNS = (TIME_COLUMN, *ATTITUDE_COLUMNS, *RATE_COLUMNS, ERROR_COLUMN,
                'sigma_x', 'sigma_y', 'sigma_z', 'control_torque_x', 'control_torque_y',
                'control_torque_z', 'total_momentum_inertial_x', 'total_momentum_inertial_y',
                'total_momentum_inertial_z')
"""The body's columns: time (s), attitude (body in inertial, x y z w), body rates (rad/s, body
frame), the angle to the target (deg), the controller's σ_BR and torque (N·m, body frame), the
total angular momentum of body and wheels (N·m·s, inertial frame)."""

SPEED_COLUMN, COMMAND_COLUMN, MOTOR_TORQUE_COLUMN = WHEEL_COLUMNS = (
    'speed', 'command', 'motor_torque')
"""Per wheel, after `<name>_` (`column_name`): speed (rad/s), the command applied (its mode's
unit), the motor torque (N·m)."""

RENAMED = {f'momentum_{a}': f'total_momentum_inertial_{a}' for a in 'xyz'}
"""Old loop column -> its name today (`momentum_*` read as a wheel's body-frame momentum in
``rw-ros simulate``'s CSV, and was the total inertial momentum here)."""


def column_name(namespace: str) -> str:
    """Column prefix of a wheel: its namespace without '/' (`/sc/rw1` -> `scrw1`)."""
    return namespace.replace('/', '')


def wheel_column(namespace: str, column: str) -> str:
    """The loop column `column` (one of WHEEL_COLUMNS) of the wheel in `namespace`
    (`/rw1`, `speed` -> `rw1_speed`)."""
    return f'{column_name(namespace)}_{column}'


def column_wheels(columns: Iterable[str]) -> list[str]:
    """The wheels' column prefixes (`column_name`) of a loop's columns, in their order."""
    suffix = f'_{SPEED_COLUMN}'
    return [name[:-len(suffix)] for name in columns if name.endswith(suffix)]


def loop_column_names(namespaces: Iterable[str]) -> tuple[str, ...]:
    """The CSV columns of a loop with these wheels, in order: the body's, then per wheel."""
    return BODY_COLUMNS + tuple(wheel_column(ns, c) for ns in namespaces
                                for c in WHEEL_COLUMNS)


def current_name(column: str) -> str:
    """A loop column's name today (a CSV of an older release may have an old one)."""
    return RENAMED.get(column, column)


def error_angle_deg(target_xyzw: list[float], attitude_xyzw: list[float]) -> float:
    """Principal angle between two attitudes (unit quaternions x y z w), degrees, in [0, 180].

    The same as scipy's `(target.inv() * body).magnitude()`, in plain floats: it runs on every
    row, where building two Rotation objects would cost more than the spacecraft's step.
    """
    x1, y1, z1, w1 = target_xyzw
    x2, y2, z2, w2 = attitude_xyzw
    # the relative quaternion target⁻¹ ⊗ body
    w = w1 * w2 + x1 * x2 + y1 * y2 + z1 * z2
    x = w1 * x2 - x1 * w2 - y1 * z2 + z1 * y2
    y = w1 * y2 - y1 * w2 - z1 * x2 + x1 * z2
    z = w1 * z2 - z1 * w2 - x1 * y2 + y1 * x2
    return math.degrees(2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w)))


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


def _controller_status(messages: Messages, key: str) -> dict[int, float]:
    """Stamp -> a float value of attitude_controller_node's status (its `~/status`; `/status`
    in a bag written before issue 20)."""
    out: dict[int, float] = {}
    for _, msg in (m for t in CONTROLLER_STATUS_TOPICS for m in messages.get(t, [])):
        for status in msg.status:
            if status_node(status.name).endswith(CONTROLLER_NODE):
                value = {kv.key: kv.value for kv in status.values}.get(key)
                if value is not None:
                    out.setdefault(stamp_ns(msg), column_value('float', value))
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
    imu = _by_stamp(messages, f'/{IMU_TOPIC}')
    if not imu:
        raise TelemetryError(f'no messages on /{IMU_TOPIC}: not a closed loop')
    stamps = sorted(imu)
    nan3 = (math.nan,) * 3

    def vec(msg: Any) -> tuple[float, float, float]:
        return nan3 if msg is None else (msg.vector.x, msg.vector.y, msg.vector.z)

    sigma = [vec(m) for m in _held(_by_stamp(messages, f'/{ATTITUDE_ERROR_TOPIC}'), stamps)]
    torque = [vec(m) for m in _held(_by_stamp(messages, f'/{CONTROL_TORQUE_TOPIC}'), stamps)]
    momentum = _by_stamp(messages, f'/{ANGULAR_MOMENTUM_TOPIC}')
    rows = []
    for k, s in enumerate(stamps):
        m = imu[s]
        q = (m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w)
        w = (m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z)
        rows.append([(s - stamps[0]) * 1e-9, *q, *w, math.nan, *sigma[k], *torque[k],
                     *vec(momentum.get(s))])
    table = np.array(rows, dtype=np.float64).reshape(-1, len(BODY_COLUMNS))
    columns = {name: table[:, i] for i, name in enumerate(BODY_COLUMNS)}
    columns[ERROR_COLUMN] = _error_deg(messages, stamps, columns, sigma, target_xyzw)
    for ns in loop_wheels(messages) if wheels is None else wheels:
        values = _wheel_loop_values(messages, ns, stamps)
        for c in WHEEL_COLUMNS:
            columns[wheel_column(ns, c)] = values[c]
    return columns


def _error_deg(messages: Messages, stamps: list[int], columns: dict[str, np.ndarray],
               sigma: list[tuple[float, ...]], target_xyzw: Sequence[float] | None
               ) -> np.ndarray:
    """error_deg per row: from the target, else the controller's status, else from σ."""
    if target_xyzw is not None:
        target = [float(v) for v in target_xyzw]
        q = np.column_stack([columns[c] for c in ATTITUDE_COLUMNS])
        return np.array([error_angle_deg(target, row) for row in q.tolist()])
    status = _controller_status(messages, ERROR_COLUMN)
    if status:
        held = _held(status, stamps)
        return np.array([math.nan if v is None else v for v in held], dtype=np.float64)
    return np.degrees(4.0 * np.arctan(np.linalg.norm(np.array(sigma), axis=1)))


def _wheel_loop_values(messages: Messages, ns: str, stamps: list[int]) -> dict[str, np.ndarray]:
    """speed, command and motor_torque of one wheel at the given stamps (NaN where absent)."""
    joints = _by_stamp(messages, f'{ns}/{JOINT_STATES_TOPIC}')
    status = _by_stamp(messages, f'{ns}/{STATUS_TOPIC}')
    cycle = sorted(joints)
    period = int(np.median(np.diff(cycle))) if len(cycle) > 1 else 0
    sent = sorted((t, float(m.data)) for topic in COMMAND_TOPICS
                  for t, m in messages.get(f'{ns}/{topic}', []))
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
        value = status_value(applied, 'command') if applied is not None else None
        command.append(column_value('float', value))
    return {SPEED_COLUMN: np.array(speed, dtype=np.float64),
            COMMAND_COLUMN: np.array(command, dtype=np.float64),
            MOTOR_TORQUE_COLUMN: np.array(motor, dtype=np.float64)}
