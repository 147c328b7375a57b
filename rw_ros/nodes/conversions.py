"""Translation between ROS messages and the physics core's values (stamps, vectors, telemetry)."""

from __future__ import annotations

from collections.abc import Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Header

from rw_ros.model.wheel import Output

STATUS_KEYS = ('mode', 'current_a', 'bus_voltage_v', 'bus_power_w', 'command', 'command_clipped',
               'limits', 'faults', 'rejected_commands')
"""The keys of the `status` values the contract fixes, in order (more keys follow them)."""


def cycle_offset_ns(k: int, publish_rate_hz: float) -> int:
    """Offset of telemetry cycle k from t_start, ns: round(k · 1e9 / publish_rate)."""
    return round(k * 1e9 / publish_rate_hz)


def time_from_ns(t_ns: int) -> Time:
    """A builtin_interfaces/Time from integer nanoseconds (OverflowError past int32 seconds)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:  # the message would carry it wrapped, silently
        raise OverflowError(f'time {t_ns} ns does not fit a builtin_interfaces/Time')
    return Time(sec=sec, nanosec=nsec)


def vector3(v: Sequence[float]) -> Vector3:
    """A geometry_msgs/Vector3 from a sequence of three floats (body frame)."""
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def fmt_float(x: float) -> str:
    """A float as the shortest text that reads back to the same double."""
    return repr(float(x))


def status_values(out: Output) -> list[tuple[str, str]]:
    """The status key/value pairs of one output: the contract's keys first, then extras."""
    return [
        ('mode', out.mode),
        ('current_a', fmt_float(out.current_a)),
        ('bus_voltage_v', fmt_float(out.bus_voltage_v)),
        ('bus_power_w', fmt_float(out.bus_power_w)),
        ('command', fmt_float(out.command)),
        ('command_clipped', 'true' if out.command_clipped else 'false'),
        ('limits', ','.join(out.limits)),
        ('faults', ','.join(out.faults)),
        ('rejected_commands', str(out.rejected_commands)),
        ('clipped_commands', str(out.clipped_commands)),
        ('speed_rad_s', fmt_float(out.speed_rad_s)),
        ('motor_torque_nm', fmt_float(out.motor_torque_nm)),
        ('friction_torque_nm', fmt_float(out.friction_torque_nm)),
        ('model_time_s', fmt_float(out.time_s)),
        ('measured_speed_rad_s', fmt_float(out.measured_speed_rad_s)),
        ('temperature_c', fmt_float(out.temperature_c)),
    ]


def status_name(node_fqn: str) -> str:
    """The `name` of a wheel's DiagnosticStatus, "<node>: <component>" as aggregators group it."""
    return f'{node_fqn}: wheel'


def hardware_id(namespace: str) -> str:
    """The `hardware_id` of a wheel's DiagnosticStatus: the simulated unit, by its namespace."""
    return f'rw_ros simulated wheel {namespace}'


def status_level(out: Output) -> tuple[bytes, str]:
    """Diagnostic level and message of an output: ERROR on a fault, WARN on a limit or a
    clipped command, else OK (the diagnostics conventions: a fault is an error)."""
    if out.faults:
        return DiagnosticStatus.ERROR, 'fault: ' + ','.join(out.faults)
    if out.command_clipped:
        return DiagnosticStatus.WARN, 'command clipped'
    if out.limits:
        return DiagnosticStatus.WARN, 'limited: ' + ','.join(out.limits)
    return DiagnosticStatus.OK, f'{out.mode}'


def diagnostic_status(out: Output, name: str, hardware_id: str,
                      extra: Sequence[tuple[str, str]] = ()) -> DiagnosticStatus:
    """One DiagnosticStatus with the status values of `out` (and extra pairs after them)."""
    level, message = status_level(out)
    pairs = status_values(out) + list(extra)
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in pairs])


class TelemetryMessages:
    """The six per-cycle telemetry messages of one wheel, filled from an `Output`."""

    def __init__(self, frame_id: str, joint_name: str, status_name: str,
                 hardware_id: str) -> None:
        self.frame_id = frame_id
        self.joint_name = joint_name
        self.status_name = status_name
        self.hardware_id = hardware_id

    def build(self, out: Output, stamp_ns: int) -> dict[str, object]:
        """Messages keyed by topic name, all stamped `stamp_ns` with header frame `frame_id`."""
        stamp = time_from_ns(stamp_ns)
        joint = JointState(
            header=Header(stamp=stamp, frame_id=self.frame_id),
            name=[self.joint_name],
            position=[float(out.measured_angle_rad)],
            velocity=[float(out.measured_speed_rad_s)],
            effort=[float(out.motor_torque_nm)],
        )
        truth = JointState(
            header=Header(stamp=stamp, frame_id=self.frame_id),
            name=[self.joint_name],
            position=[float(out.angle_rad)],
            velocity=[float(out.speed_rad_s)],
            effort=[float(out.motor_torque_nm)],
        )
        momentum = Vector3Stamped(header=Header(stamp=stamp, frame_id=self.frame_id),
                                  vector=vector3(out.momentum_body))
        reaction = Vector3Stamped(header=Header(stamp=stamp, frame_id=self.frame_id),
                                  vector=vector3(out.reaction_torque_body))
        imbalance = WrenchStamped(header=Header(stamp=stamp, frame_id=self.frame_id))
        imbalance.wrench.force = vector3(out.imbalance_force_body)
        imbalance.wrench.torque = vector3(out.imbalance_torque_body)
        wrench = WrenchStamped(header=Header(stamp=stamp, frame_id=self.frame_id))
        wrench.wrench.force = vector3(out.wrench_force_body)
        wrench.wrench.torque = vector3(out.wrench_torque_body)
        status = DiagnosticArray(
            header=Header(stamp=stamp, frame_id=self.frame_id),
            status=[diagnostic_status(out, self.status_name, self.hardware_id)],
        )
        temperature = Temperature(header=Header(stamp=stamp, frame_id=self.frame_id),
                                  temperature=float(out.temperature_c), variance=0.0)
        return {'joint_states': joint, 'momentum': momentum, 'reaction_torque': reaction,
                'imbalance': imbalance, 'wrench': wrench, 'status': status,
                'truth/joint_states': truth, 'temperature': temperature}
