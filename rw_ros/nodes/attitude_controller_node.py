"""The attitude controller on ROS 2: a thin node over `rw_ros.model.attitude.AttitudeController`.

Ticks at `control_rate` on the node clock (sim time capable): tick n is due at `t_0 + n /
control_rate`, `t_0` the stamp of the first `imu` heard, and answers the first `imu` stamped at
or after that time, so that a run on a paced `/clock` is the same run however the processes are
scheduled. Should that imu not come within a further period of the node clock, the tick runs on
the latest one (counted as late). Each tick publishes one command per wheel (`<wheel
ns>/cmd/torque`, or `cmd/current`), `control_torque` and `attitude_error` stamped with the imu
time it answers, and `~/status` (whose `next_tick_ns` tells a pacing spacecraft_node which imu the
next tick answers). An `imu`, wheel `momentum`, `joint_states` or `target_attitude` beyond its
bounds or stamped out of time (`rw_ros.nodes.edge`, doc/interface.md) is dropped and counted,
and no command that is not finite goes out; nothing a publisher sends stops the node. Its status
is named "<node>: attitude controller" with `hardware_id` its namespace (ERROR while a wheel's
telemetry is missing or a callback or output failed in the last second, WARN while saturated or
clamped or while it refused input); `/diagnostics` repeats it once a second with the tick rate
achieved.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from rw_ros.interface.closed_loop import (
    ATTITUDE_ERROR_TOPIC,
    CLOCK_TOPIC,
    CONTROL_TORQUE_TOPIC,
    CONTROLLER_INPUTS,
    CONTROLLER_TELEMETRY,
    CONTROLLER_WHEEL_TOPICS,
    IMU_TOPIC,
    TARGET_ATTITUDE_TOPIC,
)
from rw_ros.interface.names import (
    CONTROLLER_COMPONENT,
    CONTROLLER_NODE,
    DIAGNOSTICS_TOPIC,
    NEXT_TICK_KEY,
    OWN_STATUS_TOPIC,
    command_topic,
    hardware_id,
    readers_node,
    status_name,
)
from rw_ros.interface.telemetry import (
    CLOCK_QOS,
    JOINT_STATES_TOPIC,
    MOMENTUM_TOPIC,
    TELEMETRY_QOS,
)
from rw_ros.model.attitude import CONTROLLER, AttitudeController, ControllerConfig, ControlOutput
from rw_ros.model.spacecraft import (
    MAX_BODY_RATE_RAD_S,
    MAX_WHEEL_MOMENTUM_NMS,
    MAX_WHEEL_SPEED_RAD_S,
    unit_quaternion,
)
from rw_ros.nodes.cdr import read_imu, read_joint_velocity, read_vector3_stamped, readers_agree
from rw_ros.nodes.conversions import message_class, qos_profile
from rw_ros.nodes.edge import (
    STAMP_AHEAD_TOLERANCE_NS,
    apply_refusal_status,
    finite,
    guard_time_source,
    stamp_refusal,
    take_over_time_source,
)
from rw_ros.nodes.loop_conversions import (
    control_messages,
    control_status,
    is_finite,
    quaternion_of,
    stamp_of,
    status_array,
    vector_of,
)
from rw_ros.nodes.runtime import (
    QUIET_PUBLISHER,
    QUIET_SUBSCRIPTION,
    ParameterChanges,
    RefusalCounter,
    declare_config,
    run_node,
    start_line,
    take_pending,
)

NODE_NAME = CONTROLLER_NODE
HELP_TOPICS = (
    f'publishes:  WHEEL/{command_topic("torque")} (or WHEEL/{command_topic("current")}, by '
    f'command_mode) for each WHEEL of the wheels parameter, {", ".join(CONTROLLER_TELEMETRY)}, '
    f'{OWN_STATUS_TOPIC}, {DIAGNOSTICS_TOPIC}',
    f'subscribes: {", ".join(CONTROLLER_INPUTS)}, '
    f'{" and ".join(f"WHEEL/{t}" for t in CONTROLLER_WHEEL_TOPICS)} for each WHEEL',
)
"""The topics `attitude_controller_node --help` lists, from the interface's tables."""
COMMAND_MATCH_WAIT_S = 10.0
"""Longest wall time the first tick waits for every wheel's command subscriber."""
TELEMETRY_WAIT_S = 0.5
"""Longest wall time a tick waits for the wheels' telemetry of its imu time."""
MISSING_AFTER_S = 0.5
"""A wheel whose telemetry is older than this (imu time) counts as missing."""

RELIABLE = qos_profile(TELEMETRY_QOS)
"""Every topic of the loop as the wheels' telemetry (deep enough that a recorder stalled for a
while under load gets every sample: at depth 100 a paced loop outran it by 15 periods)."""
RETRY_S = 0.002
"""How often a due tick whose wheel telemetry is not in yet looks again (wall s)."""


TYPE_DESCRIPTION_SERVICE = 'start_type_description_service'
"""rclpy's read-only parameter that starts a node's `~/get_type_description` service."""


_WHEEL_TOPICS = tuple((topic, message_class(kind))
                      for topic, kind in CONTROLLER_WHEEL_TOPICS.items())
"""Each wheel's topics the controller reads (momentum, then joint_states), with their classes."""


def _taken_only(msg: Any) -> None:
    """The callback of a reader no executor serves (never called: its messages are taken)."""


FAST_READ = readers_agree()
"""Whether this middleware's bytes are read directly (rw_ros.nodes.cdr), else deserialized."""


def momentum_values(data: bytes) -> tuple[int, tuple[float, float, float]]:
    """A wheel's momentum message (CDR): its stamp (ns) and vector (N·m·s, body)."""
    got = _read(read_vector3_stamped, data)
    if got is None:
        msg = deserialize_message(data, Vector3Stamped)
        return stamp_of(msg), vector_of(msg.vector)
    return got


def joint_velocity(data: bytes) -> tuple[int, tuple[float, ...]]:
    """A wheel's joint_states message (CDR): its stamp (ns) and velocity (rad/s)."""
    got = _read(read_joint_velocity, data)
    if got is None:
        msg = deserialize_message(data, JointState)
        return stamp_of(msg), tuple(float(v) for v in msg.velocity)
    return got


def imu_values(data: bytes) -> tuple[int, tuple[float, ...], tuple[float, ...]]:
    """An imu message (CDR): stamp (ns), orientation (x, y, z, w) and rate (rad/s, body)."""
    got = _read(read_imu, data)
    if got is None:
        msg = deserialize_message(data, Imu)
        return stamp_of(msg), quaternion_of(msg.orientation), vector_of(msg.angular_velocity)
    return got


def _read(reader: Any, data: bytes) -> Any:
    """`reader`'s values of `data`, or None to deserialize it instead."""
    if not FAST_READ:
        return None
    try:
        return reader(data)
    except (struct.error, ValueError):
        return None


class TelemetryReaders:
    """The controller's readers that no executor serves, on a hidden node: each wheel's
    `momentum` and `joint_states` and (on sim time) `/clock`. A tick takes what the wheels'
    hold (about ten messages each at 100 Hz and a 10 Hz tick), where a subscription woke the
    executor for each of the 800 a second of four wheels; the clock's are taken at every imu
    and timer, where rclpy's time source woke it for each of 100 a second. Same QoS (the
    interface's; /clock's CLOCK_QOS, as the wheels'), so a publisher sees the same readers; the
    names resolve through the controller's node (its remappings), and the hidden node takes no
    process-wide arguments (a `__node:=` there would give it the controller's name). It offers
    no service, which no executor would answer; it shares the controller's DDS participant (one
    per process), so what matched the controller matched its readers."""

    def __init__(self, node: Node, wheels: Sequence[str], qos: Any, clock: bool) -> None:
        self._node = Node(readers_node(node.get_name()), namespace=node.get_namespace(),
                          context=node.context, use_global_arguments=False,
                          enable_rosout=False, start_parameter_services=False,
                          parameter_overrides=[Parameter(TYPE_DESCRIPTION_SERVICE, value=False)])
        self._subs = [tuple(self._reader(node, kind, f'{ns}/{topic}', qos)
                            for topic, kind in _WHEEL_TOPICS) for ns in wheels]
        self._clock = self._reader(node, Clock, CLOCK_TOPIC, qos_profile(CLOCK_QOS)) \
            if clock else None

    def _reader(self, node: Node, kind: Any, topic: str, qos: Any) -> Any:
        return self._node.create_subscription(kind, node.resolve_topic_name(topic), _taken_only,
                                              qos, event_callbacks=QUIET_SUBSCRIPTION)

    @property
    def topics(self) -> list[str]:
        """The topics read, as resolved."""
        return [sub.topic_name for sub in self._node.subscriptions]

    def take(self) -> list[tuple[list[bytes], list[bytes]]]:
        """Per wheel, its momentum and its joint_states messages held (CDR), oldest first."""
        return [(take_pending(m, True), take_pending(j, True)) for m, j in self._subs]

    def take_clock(self) -> list[Any]:
        """The /clock messages held (none off sim time), oldest first."""
        return take_pending(self._clock, False) if self._clock is not None else []

    def destroy(self) -> None:
        """Destroy the readers' node."""
        self._node.destroy_node()


class AttitudeControllerNode(Node):
    """MRP feedback allocated to the wheels: imu and wheel telemetry in, wheel commands out."""

    def __init__(self, files: Sequence[str], flat: dict[str, Any]) -> None:
        super().__init__(NODE_NAME)
        self.refusals = RefusalCounter(self.get_logger())
        guard_time_source(self, self.refusals)
        c: ControllerConfig = declare_config(self, CONTROLLER, flat, ', '.join(files) or '-p')
        self._core = AttitudeController(c)
        self._changes = ParameterChanges(self, CONTROLLER, c, self._accept)
        self._wheels = c.wheels
        self._period_ns = round(1e9 / c.control_rate)
        # a paced spacecraft may publish the imu of a tick before its /clock reaches this node
        self._ahead_ns = max(STAMP_AHEAD_TOLERANCE_NS, 2 * self._period_ns)
        n = len(c.wheels)
        self._momentum = [(0.0, 0.0, 0.0)] * n
        self._speed = [0.0] * n
        self._heard_ns = [-1] * n  # stamp of each wheel's latest joint_states
        self._momentum_ns = [-1] * n  # and of its latest momentum
        self._pending_wall = 0.0  # wall time the due tick's imu arrived
        self._imu: tuple[int, tuple[float, ...], tuple[float, ...]] | None = None
        self._t0_ns: int | None = None
        self._first_imu_wall = 0.0
        self._next_tick_ns: int | None = None
        self._ticks = 0
        self._late_ticks = 0
        self._diag_ticks = 0
        self._diag_wall = time.monotonic()
        self._last: ControlOutput | None = None
        command = command_topic(c.command_mode)
        # as deep as the other outputs: a recorder stalled for ten ticks under a fast paced
        # clock lost commands from a depth-10 history (CI, two of 900 in a bag)
        self._cmd_pubs = [self.create_publisher(Float64, f'{ns}/{command}', RELIABLE,
                                                event_callbacks=QUIET_PUBLISHER)
                          for ns in c.wheels]
        self._torque_pub = self.create_publisher(Vector3Stamped, CONTROL_TORQUE_TOPIC, RELIABLE,
                                                 event_callbacks=QUIET_PUBLISHER)
        self._error_pub = self.create_publisher(Vector3Stamped, ATTITUDE_ERROR_TOPIC, RELIABLE,
                                                event_callbacks=QUIET_PUBLISHER)
        self._status_pub = self.create_publisher(DiagnosticArray, OWN_STATUS_TOPIC, RELIABLE,
                                                 event_callbacks=QUIET_PUBLISHER)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, RELIABLE,
                                               event_callbacks=QUIET_PUBLISHER)
        # taken as bytes: the few numbers a tick uses are read from them (rw_ros.nodes.cdr)
        self.create_subscription(Imu, IMU_TOPIC, self._on_imu_data, RELIABLE, raw=True,
                                 event_callbacks=QUIET_SUBSCRIPTION)
        self.create_subscription(QuaternionStamped, TARGET_ATTITUDE_TOPIC, self._on_target,
                                 RELIABLE)
        self._set_clock = take_over_time_source(self)  # None off sim time
        self._readers = TelemetryReaders(self, c.wheels, RELIABLE, self._set_clock is not None)
        self.create_timer(1.0 / c.control_rate, self._on_timer)  # node clock: sim time capable
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)
        self.create_timer(0.1, self._on_wake, clock=steady)  # the wall bound of a waiting tick
        # while a due tick waits for a wheel's telemetry, it looks again this often
        self._retry = self.create_timer(RETRY_S, self._on_wake, clock=steady)
        self._retry.cancel()
        self.get_logger().info(start_line(
            self, f'{n} wheels, {c.command_mode} commands, ticks at {c.control_rate:g} Hz',
            extra_in=self._readers.topics))

    # ------------------------------------------------------------------ the runtime's
    def start(self) -> None:
        """Nothing runs beside the executor: the timers and callbacks do the work."""

    def stop(self) -> None:
        """Nothing to stop beside the executor."""

    def destroy_node(self) -> None:
        """Destroy the node and the wheel telemetry's readers."""
        self._readers.destroy()
        super().destroy_node()

    @property
    def failed(self) -> bool:
        """Never: a tick whose output is not finite is counted, not published."""
        return False

    # ------------------------------------------------------------------ inputs
    def _accept(self, old: ControllerConfig, new: ControllerConfig) -> None:
        self._core.update_config(new)

    def _on_wake(self) -> None:
        """A wall timer's look at the due tick, the node clock brought up to date first."""
        self._take_clock()
        self._try_tick()

    def _take_clock(self) -> None:
        """Set the node clock from the /clock messages its reader holds, each in order through
        rclpy's time source (and its guard), as that source's own subscription would have."""
        if self._set_clock is not None:
            for msg in self._readers.take_clock():
                self._set_clock(msg)

    def _on_imu_data(self, data: bytes) -> None:
        self._take_clock()  # the clock this imu is checked against, as it has arrived
        self._on_imu(*imu_values(data))

    def _take_telemetry(self) -> None:
        """Take what the wheels' readers hold, each message in order through its checks (against
        the node clock of the take: on sim time it only moves between callbacks)."""
        now = self.get_clock().now().nanoseconds
        for i, (momentum, joints) in enumerate(self._readers.take()):
            for data in momentum:
                self._on_momentum(i, now, *momentum_values(data))
            for data in joints:
                self._on_joints(i, now, *joint_velocity(data))

    def _on_momentum(self, i: int, now: int, stamp: int, h: tuple[float, float, float]) -> None:
        if not is_finite(h) or max(map(abs, h)) > MAX_WHEEL_MOMENTUM_NMS:
            self.refusals.refuse(MOMENTUM_TOPIC, f'{self._wheels[i]}: {h!r} (finite, each '
                                 f'component within ±{MAX_WHEEL_MOMENTUM_NMS:g} N·m·s)')
            return
        if self._refused_stamp(MOMENTUM_TOPIC, now, stamp, self._momentum_ns[i]):
            return
        self._momentum[i] = h
        self._momentum_ns[i] = stamp

    def _on_joints(self, i: int, now: int, stamp: int, velocity: tuple[float, ...]) -> None:
        speed = float(velocity[0]) if len(velocity) else float('nan')
        if not is_finite((speed,)) or abs(speed) > MAX_WHEEL_SPEED_RAD_S:
            self.refusals.refuse(JOINT_STATES_TOPIC, f'{self._wheels[i]}: velocity '
                                 f'{list(velocity)[:3]!r} (one finite speed within '
                                 f'±{MAX_WHEEL_SPEED_RAD_S:g} rad/s)')
            return
        if self._refused_stamp(JOINT_STATES_TOPIC, now, stamp, self._heard_ns[i]):
            return
        self._speed[i] = speed
        self._heard_ns[i] = stamp

    def _on_target(self, msg: QuaternionStamped) -> None:
        q = quaternion_of(msg.quaternion)
        if not self._core.set_target(q):
            self.refusals.refuse(TARGET_ATTITUDE_TOPIC, f'{q!r}: a finite non-zero quaternion '
                                 'x, y, z, w, each component within ±1e3')

    def _refused_stamp(self, topic: str, now: int, stamp: int, last_ns: int | None) -> bool:
        """Refuse (and count) a message stamped ahead of node clock time `now` (ns) or before
        `last_ns`."""
        refusal = stamp_refusal(stamp, now, last_ns, self._ahead_ns)
        if refusal is not None:
            self.refusals.refuse(topic, refusal)
        return refusal is not None

    def _on_imu(self, stamp: int, orientation: tuple[float, ...],
                rate: tuple[float, ...]) -> None:
        q = unit_quaternion(orientation)
        if q is None or not is_finite(rate) or max(map(abs, rate)) > MAX_BODY_RATE_RAD_S:
            self.refusals.refuse(IMU_TOPIC, f'orientation {orientation!r}, '
                                 f'angular_velocity {rate!r}: a non-zero quaternion (components '
                                 f'within ±1e3), rates within ±{MAX_BODY_RATE_RAD_S:g} rad/s')
            return
        now = self.get_clock().now().nanoseconds
        if now == 0:
            return  # on sim time before the first /clock: a pacing spacecraft sends it again
        last = self._imu[0] if self._imu is not None else None
        if self._refused_stamp(IMU_TOPIC, now, stamp, last):
            return
        if last is not None and stamp == last and self._ticks > 0:
            return  # the same sample again (a pacing spacecraft repeats the first)
        self._imu = (stamp, q, rate)
        if self._t0_ns is None:
            self._t0_ns = self._next_tick_ns = stamp
            self._first_imu_wall = time.monotonic()
        if stamp >= self._next_tick_ns:
            self._pending_wall = time.monotonic()
        self._try_tick()

    def _try_tick(self) -> None:
        """Run the due tick once the wheels' telemetry of its imu time is in (or late).

        The imu at t is published once the wheels' messages stamped t reached the spacecraft;
        their `joint_states` and `momentum` reach this node on other paths, so the tick waits
        for them (at most TELEMETRY_WAIT_S of wall time, not for missing wheels) to answer the
        same sample however the processes are scheduled.
        """
        if self._imu is None or self._next_tick_ns is None or self._imu[0] < self._next_tick_ns:
            self._retry.cancel()
            return
        self._take_telemetry()
        stamp = self._imu[0]
        missing = set(self._missing(stamp))
        waiting = [ns for ns, heard, h_ns in zip(self._wheels, self._heard_ns, self._momentum_ns,
                                                  strict=True)
                   if ns not in missing and min(heard, h_ns) < stamp]
        if waiting and time.monotonic() - self._pending_wall < TELEMETRY_WAIT_S:
            if self._retry.is_canceled():
                self._retry.reset()
            return
        self._retry.cancel()
        if self._may_command():
            self._tick()

    def _may_command(self) -> bool:
        """Whether the first tick may go out: every wheel's command subscriber matched.

        Commands are sent best effort, as wheel_node listens; one sent before the wheel has been
        discovered is lost, so the first tick waits (at most COMMAND_MATCH_WAIT_S of wall time)
        for a pacing spacecraft to repeat the first imu.
        """
        if self._ticks > 0 or all(p.get_subscription_count() > 0 for p in self._cmd_pubs):
            return True
        return time.monotonic() - self._first_imu_wall > COMMAND_MATCH_WAIT_S

    def _on_timer(self) -> None:
        """The node clock's tick: run it on the latest imu if the imu of its time is late.

        An imu older than MISSING_AFTER_S is stale: no tick then, so that the wheels' own
        command_timeout can act rather than commands computed from an old attitude.
        """
        self._take_clock()
        if self._imu is None or self._next_tick_ns is None:
            return
        now = self.get_clock().now().nanoseconds
        stale = now - self._imu[0] > round(MISSING_AFTER_S * 1e9)
        if now >= self._next_tick_ns + self._period_ns and not stale:
            self._take_telemetry()
            self._late_ticks += 1
            self._tick()

    # ------------------------------------------------------------------ a tick
    def _tick(self) -> None:
        assert self._imu is not None and self._t0_ns is not None
        stamp, q, rate = self._imu
        h = [sum(m[k] for m in self._momentum) for k in range(3)]
        out = self._core.tick((stamp - self._t0_ns) * 1e-9, q, rate, h, self._speed)
        if finite((*out.commands, *out.control_torque_body, *out.sigma_br, out.error_deg)):
            for pub, value in zip(self._cmd_pubs, out.commands, strict=True):
                pub.publish(Float64(data=float(value)))
            messages = control_messages(stamp, out)
            self._torque_pub.publish(messages[CONTROL_TORQUE_TOPIC])
            self._error_pub.publish(messages[ATTITUDE_ERROR_TOPIC])
        else:  # never a non-finite command: the wheels hold the last one, command_timeout acts
            self.refusals.refuse('output', f'tick at {stamp} ns: commands '
                                 f'{out.commands.tolist()!r} not finite')
        n = (stamp - self._t0_ns) // self._period_ns + 1
        self._next_tick_ns = max(self._t0_ns + n * self._period_ns, stamp + 1)
        self._ticks += 1
        self._last = out
        self._status_pub.publish(self._status(stamp, out))

    def _missing(self, stamp: int) -> list[str]:
        limit = stamp - round(MISSING_AFTER_S * 1e9)
        return [ns for ns, heard in zip(self._wheels, self._heard_ns, strict=True)
                if heard < limit]

    def _status(self, stamp: int, out: ControlOutput,
                extra: Sequence[tuple[str, object]] = ()) -> DiagnosticArray:
        return apply_refusal_status(control_status(
            stamp, out, self.get_fully_qualified_name(), self.get_namespace(),
            self._missing(stamp), [
                ('tick_time_s', (stamp - (self._t0_ns or 0)) * 1e-9),
                (NEXT_TICK_KEY, self._next_tick_ns),
                ('control_rate_hz', self._core.config.control_rate),
                ('ticks', self._ticks), ('late_ticks', self._late_ticks),
                ('refused_inputs', self.refusals.count()), *extra]), self.refusals)

    def _publish_diagnostics(self) -> None:
        """The 1 Hz summary on /diagnostics: the latest tick's status and the tick rate achieved
        over the wall time since the last report (the first covers the second after start);
        before the first tick, a WARN saying what the controller waits for."""
        self._take_clock()
        self._take_telemetry()  # refusals counted, wheels heard, with no tick due
        now = time.monotonic()
        span = now - self._diag_wall
        rate = (self._ticks - self._diag_ticks) / span if span > 0 else 0.0
        self._diag_wall, self._diag_ticks = now, self._ticks
        extra = (('achieved_rate_hz', rate), ('wall_time_s', time.time()))
        if self._last is not None and self._imu is not None:
            self._diag_pub.publish(self._status(self._imu[0], self._last, extra))
            return
        waiting = 'no imu heard yet' if self._imu is None else \
            "waiting for the wheels' telemetry and command subscribers"
        pairs = [('ticks', 0), ('control_rate_hz', self._core.config.control_rate),
                 ('refused_inputs', self.refusals.count()), *extra]
        self._diag_pub.publish(apply_refusal_status(status_array(
            self.get_clock().now().nanoseconds,
            status_name(self.get_fully_qualified_name(), CONTROLLER_COMPONENT),
            hardware_id(self.get_namespace()), DiagnosticStatus.WARN,
            waiting, pairs), self.refusals))


def main(args: Sequence[str] | None = None) -> int:
    """Run attitude_controller_node until SIGINT or SIGTERM; the exit status (1: refused)."""
    return run_node(NODE_NAME, CONTROLLER,
                    lambda files, flat: AttitudeControllerNode(files, flat), args,
                    topics=HELP_TOPICS)


if __name__ == '__main__':
    import sys

    sys.exit(main())
