"""Translation between ROS messages and the physics core's values (stamps, vectors, telemetry).

`TelemetryMessages.build` makes a wheel's telemetry as message objects (bags, `rw-ros
simulate`); `TelemetryMessages.live` gives the same telemetry as wheel_node publishes it: each
topic that has a CDR encoder (`rw_ros.nodes.cdr`) as serialized bytes, which `Publisher.publish`
sends as they are, the rest as objects. rclpy's conversion of a message object costs about
10 µs a message and building the object about 5 µs, most of wheel_node's own CPU at 1 kHz
(benchmarks/CPU_PROFILE.md); the encoders write the bytes in place in about 1 µs.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, Vector3Stamped, WrenchStamped
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Header

from rw_ros.interface.names import COMMAND_LINK_KEY, STATUS_TOPIC, status_text
from rw_ros.interface.telemetry import WHEEL_TELEMETRY, QosSpec
from rw_ros.model.wheel import Output
from rw_ros.nodes import cdr

STATUS_KEYS = ('mode', 'current_a', 'bus_voltage_v', 'bus_power_w', 'command', 'command_clipped',
               'limits', 'faults', 'rejected_commands')
"""The keys of the `status` values the contract fixes, in order (more keys follow them)."""
NSP_STATUS_KEYS = (COMMAND_LINK_KEY, 'nsp_bytes_received', 'nsp_frames_received',
                   'nsp_frames_discarded')
"""The keys that end a wheel's `status` values while nsp.device is set (issue 21): which link
commanded last (none, topics, nsp) and the NSP line's counters of bytes and frames received and
frames discarded (as block 0x06 counts them); absent without NSP."""

StatusExtra = Callable[[], Sequence[tuple[str, str]]]
"""Key/value pairs to end each `status` with, asked for once a cycle (`status_extra`)."""


def qos_profile(spec: QosSpec) -> QoSProfile:
    """rclpy's KEEP_LAST profile of an interface QoS (`rw_ros.interface.telemetry.QosSpec`);
    durability the middleware's default (volatile) unless transient local."""
    profile = QoSProfile(depth=spec.depth, history=HistoryPolicy.KEEP_LAST,
                         reliability=(ReliabilityPolicy.RELIABLE if spec.reliable
                                      else ReliabilityPolicy.BEST_EFFORT))
    if spec.transient_local:
        profile.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return profile


def message_class(type_name: str) -> type:
    """The rclpy message class of a type name ``pkg/msg/Name`` (as the interface tables say)."""
    package, _, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


def cycle_offset_ns(k: int, publish_rate_hz: float) -> int:
    """Offset of telemetry cycle k from t_start, ns: round(k · 1e9 / publish_rate)."""
    return round(k * 1e9 / publish_rate_hz)


def split_ns(t_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of a builtin_interfaces/Time from integer ns (OverflowError past int32 s)."""
    sec, nsec = divmod(int(t_ns), 1_000_000_000)
    if not -(2**31) <= sec < 2**31:  # the message would carry it wrapped, silently
        raise OverflowError(f'time {t_ns} ns does not fit a builtin_interfaces/Time')
    return sec, nsec


def time_from_ns(t_ns: int) -> Time:
    """A builtin_interfaces/Time from integer nanoseconds (OverflowError past int32 seconds)."""
    sec, nsec = split_ns(t_ns)
    return Time(sec=sec, nanosec=nsec)


def vector3(v: Sequence[float]) -> Vector3:
    """A geometry_msgs/Vector3 from a sequence of three floats (body frame)."""
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def fmt_float(x: float) -> str:
    """A float as the shortest text that reads back to the same double."""
    return repr(float(x))


STATUS_VALUE_KEYS = (*STATUS_KEYS, 'clipped_commands', 'speed_rad_s', 'motor_torque_nm',
                     'friction_torque_nm', 'model_time_s', 'measured_speed_rad_s', 'temperature_c')
"""The keys of a wheel's status values, in order (`status_texts` gives their values)."""


def status_texts(out: Output) -> tuple[str, ...]:
    """The status values of one output as text, in the order of STATUS_VALUE_KEYS."""
    f = float  # fmt_float inlined: repr(float(x)), a dozen calls a cycle (the wheel's loop)
    return (out.mode, repr(f(out.current_a)), repr(f(out.bus_voltage_v)),
            repr(f(out.bus_power_w)), repr(f(out.command)), status_text(out.command_clipped),
            ','.join(out.limits), ','.join(out.faults), str(out.rejected_commands),
            str(out.clipped_commands), repr(f(out.speed_rad_s)), repr(f(out.motor_torque_nm)),
            repr(f(out.friction_torque_nm)), repr(f(out.time_s)),
            repr(f(out.measured_speed_rad_s)), repr(f(out.temperature_c)))


def status_values(out: Output) -> list[tuple[str, str]]:
    """The status key/value pairs of one output: the contract's keys first, then extras."""
    return list(zip(STATUS_VALUE_KEYS, status_texts(out), strict=True))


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


def diagnostic_array(stamp_ns: int, frame_id: str,
                     statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    """A DiagnosticArray of `statuses` stamped `stamp_ns` (ns) in `frame_id`: every node's
    status and /diagnostics message."""
    return DiagnosticArray(header=Header(stamp=time_from_ns(stamp_ns), frame_id=frame_id),
                           status=list(statuses))


def diagnostic_status(out: Output, name: str, hardware_id: str,
                      extra: Sequence[tuple[str, str]] = ()) -> DiagnosticStatus:
    """One DiagnosticStatus with the status values of `out` (and extra pairs after them)."""
    return _status_message(out, name, hardware_id, [*status_values(out), *extra])


def _status_message(out: Output, name: str, hardware_id: str,
                    pairs: Sequence[tuple[str, str]]) -> DiagnosticStatus:
    """A DiagnosticStatus of `out`'s level and message with these key/value pairs."""
    level, message = status_level(out)
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=v) for k, v in pairs])


class TelemetryMessages:
    """The per-cycle telemetry messages of one wheel, filled from an `Output`.

    One builder per topic (`_builders`, message objects); a topic may also have a CDR encoder
    (`use_encoders`, serialized bytes) that `live` uses once checked. A new topic slots in with
    a builder; an encoder for it is optional (without one it is published as an object).
    """

    def __init__(self, frame_id: str, joint_name: str, status_name: str,
                 hardware_id: str) -> None:
        self.frame_id = frame_id
        self.joint_name = joint_name
        self.status_name = status_name
        self.hardware_id = hardware_id
        # the builder of topic `a/b` is `_a_b`, in the interface table's order
        self._builders: dict[str, Callable[[Output, Time], Any]] = {
            topic: getattr(self, f'_{_method(topic)}') for topic in WHEEL_TELEMETRY}
        self._live: list[tuple[str, Callable[[Output, int, int], Any]]] = []
        self.status_extra: StatusExtra | None = None
        """Pairs after the status values (wheel_node's NSP ones, NSP_STATUS_KEYS); None: none."""

    def build(self, out: Output, stamp_ns: int) -> dict[str, object]:
        """Messages keyed by topic name, all stamped `stamp_ns` with header frame `frame_id`."""
        stamp = time_from_ns(stamp_ns)
        return {topic: build(out, stamp) for topic, build in self._builders.items()}

    def use_encoders(self, sample: Output) -> list[str]:
        """Check each topic's CDR encoder against rclpy's own serialization and keep those that
        agree for `live`; the topics whose encoder disagrees (sent as objects, as are topics
        without an encoder)."""
        wire = cdr.TelemetryEncoder(self.frame_id, self.joint_name, self.status_name,
                                    self.hardware_id)
        # the encoder of topic `a/b` is `TelemetryEncoder.a_b`; status's takes its values
        candidates = {topic: (self._status_bytes(wire) if topic == STATUS_TOPIC
                              else getattr(wire, _method(topic)))
                      for topic in self._builders if hasattr(wire, _method(topic))}
        agreed = cdr.agreeing(candidates, [(s, t, self.build(s, t)) for s, t in _samples(sample)])
        self._live = [(topic, candidates[topic] if topic in agreed else _from_split(build))
                      for topic, build in self._builders.items()]
        return [t for t in candidates if t not in agreed]

    def live(self, out: Output, stamp_ns: int,
             skip: frozenset[str] | None = None) -> dict[str, object]:
        """The messages of `build` as wheel_node publishes them: bytes where an encoder was
        checked by `use_encoders`, message objects otherwise (all objects before it); the
        topics in `skip` (not due in this cycle: `telemetry.*_rate`) left out."""
        if not self._live:
            built = self.build(out, stamp_ns)
            return {t: m for t, m in built.items() if not skip or t not in skip}
        sec, nsec = split_ns(stamp_ns)
        if skip:
            return {topic: make(out, sec, nsec) for topic, make in self._live
                    if topic not in skip}
        return {topic: make(out, sec, nsec) for topic, make in self._live}

    # ------------------------------------------------------------------ one builder per topic
    def _header(self, stamp: Time) -> Header:
        return Header(stamp=stamp, frame_id=self.frame_id)

    def _joint_states(self, out: Output, stamp: Time) -> JointState:
        return JointState(header=self._header(stamp), name=[self.joint_name],
                          position=[float(out.measured_angle_rad)],
                          velocity=[float(out.measured_speed_rad_s)],
                          effort=[float(out.motor_torque_nm)])

    def _truth_joint_states(self, out: Output, stamp: Time) -> JointState:
        return JointState(header=self._header(stamp), name=[self.joint_name],
                          position=[float(out.angle_rad)], velocity=[float(out.speed_rad_s)],
                          effort=[float(out.motor_torque_nm)])

    def _momentum(self, out: Output, stamp: Time) -> Vector3Stamped:
        return Vector3Stamped(header=self._header(stamp), vector=vector3(out.momentum_body))

    def _reaction_torque(self, out: Output, stamp: Time) -> Vector3Stamped:
        return Vector3Stamped(header=self._header(stamp),
                              vector=vector3(out.reaction_torque_body))

    def _imbalance(self, out: Output, stamp: Time) -> WrenchStamped:
        msg = WrenchStamped(header=self._header(stamp))
        msg.wrench.force = vector3(out.imbalance_force_body)
        msg.wrench.torque = vector3(out.imbalance_torque_body)
        return msg

    def _wrench(self, out: Output, stamp: Time) -> WrenchStamped:
        msg = WrenchStamped(header=self._header(stamp))
        msg.wrench.force = vector3(out.wrench_force_body)
        msg.wrench.torque = vector3(out.wrench_torque_body)
        return msg

    def _temperature(self, out: Output, stamp: Time) -> Temperature:
        return Temperature(header=self._header(stamp), temperature=float(out.temperature_c),
                           variance=0.0)

    def _status(self, out: Output, stamp: Time) -> DiagnosticArray:
        texts, extra = self._status_values(out)
        pairs = [*zip(STATUS_VALUE_KEYS, texts, strict=True), *extra]
        return DiagnosticArray(header=self._header(stamp), status=[
            _status_message(out, self.status_name, self.hardware_id, pairs)])

    def _status_values(self, out: Output) -> tuple[tuple[str, ...], Sequence[tuple[str, str]]]:
        """The status's values of one cycle, for its object and its bytes alike: the texts of
        STATUS_VALUE_KEYS, and the pairs `status_extra` ends them with (none without it)."""
        extra = self.status_extra
        return status_texts(out), (extra() if extra is not None else ())

    def _status_bytes(self, wire: cdr.TelemetryEncoder) -> Callable[[Output, int, int], bytes]:
        """The status encoder over the same values and level as the status object."""
        encode_status = wire.status_encoder(STATUS_VALUE_KEYS)

        def encode(out: Output, sec: int, nsec: int) -> bytes:
            level, message = status_level(out)
            texts, extra = self._status_values(out)
            return encode_status(sec, nsec, level, message, texts, extra)
        return encode


def _method(topic: str) -> str:
    """The name of a topic's builder and encoder: `truth/joint_states` -> `truth_joint_states`."""
    return topic.replace('/', '_')


def _from_split(build: Callable[[Output, Time], Any]) -> Callable[[Output, int, int], Any]:
    """A builder of (out, Time) as one of (out, sec, nanosec), as `live` calls them."""
    def make(out: Output, sec: int, nsec: int) -> Any:
        return build(out, Time(sec=sec, nanosec=nsec))
    return make


def _samples(out: Output) -> list[tuple[Output, int]]:
    """Outputs and stamps to check the encoders with: every number distinct and non-trivial
    (a value written at the wrong offset shows), strings of every length modulo 4, the
    stamp's extremes, and `out` itself at stamp 0."""
    samples = [(out, 0)]
    for n in range(4):
        values: dict[str, Any] = {}
        for i, f in enumerate(dataclasses.fields(out)):
            v = getattr(out, f.name)
            x = (i + 1) * math.pi * 10.0 ** (n - 2)
            if isinstance(v, bool):
                values[f.name] = bool(n % 2)
            elif isinstance(v, float):
                values[f.name] = x
            elif isinstance(v, int):
                values[f.name] = 1000 * n + i
            elif isinstance(v, np.ndarray):
                values[f.name] = np.array([x, -2.0 * x, x / 3.0])
            elif isinstance(v, str):
                values[f.name] = v + 'x' * n
            elif isinstance(v, tuple):
                values[f.name] = tuple(['speed', 'current', 'emf'][:n])
        stamp = (-(2**31) * 1_000_000_000, (2**31) * 1_000_000_000 - 1, 1234567891, 42)[n]
        samples.append((dataclasses.replace(out, **values), stamp))
    return samples
