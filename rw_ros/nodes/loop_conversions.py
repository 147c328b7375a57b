"""Messages of the closed loop to and from plain values: imu, vectors, quaternions, status.

The attitude is the orientation of `body` in `inertial` as x, y, z, w (ROS and scipy order);
vectors are three floats in the frame named by the header. Statuses follow wheel_node's
diagnostics conventions (doc/interface.md): `name` "<node>: <component>", `hardware_id` naming
the unit, ERROR on a fault, WARN on a limit. Nothing here knows the physics.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, Pose, PoseStamped, Quaternion, Vector3, Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu
from std_msgs.msg import Header

from rw_ros.interface.closed_loop import (
    ACCEL_TOPIC,
    ANGULAR_MOMENTUM_TOPIC,
    ATTITUDE_ERROR_TOPIC,
    BODY_FRAME,
    CONTROL_TORQUE_TOPIC,
    ERROR_COLUMN,
    IMU_TOPIC,
    INERTIAL_FRAME,
    POSE_TOPIC,
)
from rw_ros.interface.names import (
    CONTROLLER_COMPONENT,
    CONTROLLER_NODE,
    fqn,
    hardware_id,
    status_name,
    status_text,
)

# the header stamp of a stamped message, integer ns: the interface's one rule, under the name
# the nodes use
from rw_ros.interface.telemetry import stamp_ns as stamp_of
from rw_ros.nodes.conversions import diagnostic_array, fmt_float, time_from_ns, vector3

BODY = BODY_FRAME
INERTIAL = INERTIAL_FRAME

__all__ = ['BODY', 'INERTIAL', 'accel_msg',
           'body_messages', 'clock_msg', 'control_messages', 'control_status', 'fmt_float',
           'imu_msg', 'is_finite', 'pose_msg', 'quaternion_of',
           'stamp_of', 'status_array', 'vector3_stamped', 'vector_of']


def header(stamp_ns: int, frame_id: str) -> Header:
    """A header stamped `stamp_ns` (ns) in `frame_id`."""
    return Header(stamp=time_from_ns(stamp_ns), frame_id=frame_id)


def vector_of(v: Vector3) -> tuple[float, float, float]:
    """The three components of a Vector3."""
    return (float(v.x), float(v.y), float(v.z))


def quaternion_of(q: Quaternion) -> tuple[float, float, float, float]:
    """The components of a Quaternion, x, y, z, w."""
    return (float(q.x), float(q.y), float(q.z), float(q.w))


def is_finite(values: Iterable[float]) -> bool:
    """Whether every value is a finite float."""
    return all(math.isfinite(x) for x in values)


def vector3_stamped(stamp_ns: int, frame_id: str, v: Sequence[float]) -> Vector3Stamped:
    """A Vector3Stamped of three floats in `frame_id`."""
    return Vector3Stamped(header=header(stamp_ns, frame_id), vector=vector3(v))


def imu_msg(stamp_ns: int, q_xyzw: Sequence[float], rate_body_rad_s: Sequence[float],
            frame_id: str = BODY) -> Imu:
    """An Imu: attitude (body in inertial, x y z w), body rates (rad/s), no acceleration."""
    msg = Imu(header=header(stamp_ns, frame_id))
    msg.orientation = quaternion(q_xyzw)
    msg.angular_velocity = vector3(rate_body_rad_s)
    msg.linear_acceleration_covariance[0] = -1.0  # linear acceleration not given
    return msg


def quaternion(q_xyzw: Sequence[float]) -> Quaternion:
    """A Quaternion of four floats, x y z w."""
    return Quaternion(x=float(q_xyzw[0]), y=float(q_xyzw[1]), z=float(q_xyzw[2]),
                      w=float(q_xyzw[3]))


def pose_msg(stamp_ns: int, q_xyzw: Sequence[float], frame_id: str = INERTIAL) -> PoseStamped:
    """A PoseStamped of the body in `frame_id` (inertial): the attitude (x y z w), at the
    origin (the body's centre of mass; the model has no translation)."""
    return PoseStamped(header=header(stamp_ns, frame_id),
                       pose=Pose(orientation=quaternion(q_xyzw)))


def accel_msg(stamp_ns: int, accel_body_rad_s2: Sequence[float],
              frame_id: str = BODY) -> AccelStamped:
    """An AccelStamped carrying the body's angular acceleration (rad/s², body frame)."""
    msg = AccelStamped(header=header(stamp_ns, frame_id))
    msg.accel.angular = vector3(accel_body_rad_s2)
    return msg


def body_messages(stamp_ns: int, state: object) -> dict[str, object]:
    """spacecraft_node's imu, angular_momentum, accel and pose of one `BodyState`, by topic name
    (the topics of `rw_ros.interface.closed_loop.SPACECRAFT_TELEMETRY`)."""
    return {IMU_TOPIC: imu_msg(stamp_ns, state.attitude_xyzw, state.rate_body_rad_s, BODY),
            ANGULAR_MOMENTUM_TOPIC: vector3_stamped(stamp_ns, INERTIAL,
                                                    state.momentum_inertial),
            ACCEL_TOPIC: accel_msg(stamp_ns, state.accel_body_rad_s2, BODY),
            POSE_TOPIC: pose_msg(stamp_ns, state.attitude_xyzw, INERTIAL)}


def control_messages(stamp_ns: int, out: object) -> dict[str, object]:
    """attitude_controller_node's control_torque and attitude_error of one `ControlOutput`."""
    return {CONTROL_TORQUE_TOPIC: vector3_stamped(stamp_ns, BODY, out.control_torque_body),
            ATTITUDE_ERROR_TOPIC: vector3_stamped(stamp_ns, BODY, out.sigma_br)}


def control_status(stamp_ns: int, out: object, node_fqn: str = fqn('/', CONTROLLER_NODE),
                   namespace: str = '/', missing: Sequence[str] = (),
                   extra: Sequence[tuple[str, object]] = ()) -> DiagnosticArray:
    """attitude_controller_node's `status` of one `ControlOutput` (what the tick reports),
    with the node's own values in `extra`: ERROR while a wheel's telemetry is missing (its
    command goes out unseen), WARN while the torque is scaled (saturated) or the integral
    clamped (limits), else OK."""
    flags = [f for f, on in (('saturated', out.saturated),
                             ('integral clamped', out.integral_clamped)) if on]
    message = ', '.join(([f'wheels missing: {",".join(missing)}'] if missing else [])
                        + flags) or 'ok'
    pairs: list[tuple[str, object]] = [
        (ERROR_COLUMN, float(out.error_deg)),
        ('saturated', out.saturated),
        ('integral_clamped', out.integral_clamped),
        ('wheels_missing', ','.join(missing)),
        *extra,
        ('lyapunov', float(out.lyapunov)),
    ]
    level = (DiagnosticStatus.ERROR if missing else DiagnosticStatus.WARN if flags
             else DiagnosticStatus.OK)
    return status_array(stamp_ns, status_name(node_fqn, CONTROLLER_COMPONENT),
                        hardware_id(namespace), level, message, pairs)


def clock_msg(t_ns: int) -> Clock:
    """A /clock message at t_ns."""
    return Clock(clock=time_from_ns(t_ns))


def status_array(stamp_ns: int, name: str, hardware_id: str, level: bytes, message: str,
                 pairs: Sequence[tuple[str, object]], frame_id: str = BODY) -> DiagnosticArray:
    """A DiagnosticArray with one status; floats written so that they read back exactly."""
    values = [KeyValue(key=k, value=status_text(v)) for k, v in pairs]
    status = DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                              values=values)
    return diagnostic_array(stamp_ns, frame_id, [status])
