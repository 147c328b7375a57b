"""The spacecraft on ROS 2: a thin node over the rigid-body core, pacing `/clock` if asked.

Each wheel's `wrench` and `momentum` go to `rw_ros.model.spacecraft.Spacecraft`, which applies
every message once over the period ending at its stamp; the node publishes the body as `imu`,
`angular_momentum`, `accel`, `pose` and `~/status` (doc/interface.md, "spacecraft_node").

Without `clock.publish` the body follows the node clock: every 1/publish_rate it is integrated
up to the latest time every wheel has been heard to (a wheel silent for `wheel_timeout` no longer
holds it back). With `clock.publish` the node owns time. It publishes `/clock` one period
(1/publish_rate) at a time and advances only when every wheel has answered the period (its
`wrench` and `momentum` stamped at the period's end) and, when the controller has a tick at that
time, the controller has answered the `imu` (its `control_torque` stamped with the imu's time and
its `~/status` naming its next tick). `clock.speed` bounds the pace to that many simulated seconds
per wall second (0.0: none). A wheel or controller that does not answer within `wheel_timeout`
of wall time is flagged and no longer waited for; a wheel then exerts nothing until it is heard
again. At the start the clock is held at its first period until everyone answered, at most
STARTUP_WAIT_S of wall time, so a slow process start does not lose the beginning of a run.
Its status is named "<node>: spacecraft" with `hardware_id` its namespace (ERROR while a wheel
or the controller is timed out, WARN while it refused input in the last second:
`rw_ros.nodes.edge`); `/diagnostics` repeats it once a second with the rate of published periods
achieved. A wheel message beyond its bounds, stamped before what was applied
or after the node's clock (pacing: after the period published) is refused and counted.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import AccelStamped, PoseStamped, Vector3Stamped, WrenchStamped
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from rw_ros.interface.closed_loop import (
    CLOCK_TOPIC,
    CONTROL_TORQUE_TOPIC,
    EXTERNAL_TORQUE_TOPIC,
    RATE_COLUMNS,
    SPACECRAFT_INPUTS,
    SPACECRAFT_TELEMETRY,
    WHEEL_ANSWER_TOPICS,
)
from rw_ros.interface.names import (
    CONTROLLER_NODE,
    DIAGNOSTICS_TOPIC,
    NEXT_TICK_KEY,
    OWN_STATUS_TOPIC,
    SPACECRAFT_COMPONENT,
    SPACECRAFT_NODE,
    hardware_id,
    status_name,
    status_node,
    status_topic,
)
from rw_ros.interface.telemetry import TELEMETRY_QOS
from rw_ros.model.spacecraft import (
    MIN_RATE_HZ,
    SPACECRAFT,
    BodyState,
    Spacecraft,
    SpacecraftConfig,
)
from rw_ros.nodes.conversions import qos_profile
from rw_ros.nodes.edge import (
    STAMP_AHEAD_TOLERANCE_NS,
    apply_refusal_status,
    finite,
    guard_time_source,
    stamp_refusal,
)
from rw_ros.nodes.loop_conversions import (
    body_messages,
    clock_msg,
    stamp_of,
    status_array,
    vector_of,
)
from rw_ros.nodes.pace import BY_DESIGN, PACE_REPORT_S, PaceWatch
from rw_ros.nodes.runtime import (
    QUIET_PUBLISHER,
    QUIET_SUBSCRIPTION,
    ParameterChanges,
    RefusalCounter,
    declare_config,
    run_node,
    start_line,
)

NODE_NAME = SPACECRAFT_NODE
CLOCK_START_NS = 1_000_000_000
"""The first `/clock` (model time 0): wheel_node waits for a non-zero clock; 1 s keeps every
controller grid of a whole number of Hz on whole model-time periods."""
STARTUP_WAIT_S = 30.0
"""Longest wall time the clock holds at its start for the wheels and the controller."""
CONTROLLER_GRACE_S = 5.0
"""At the start, how long (wall) the clock waits for a controller that has no publisher yet."""
LEFT_CHECK_S = 0.2
"""Wall time a wheel or the controller owes an answer before the graph is asked if it left."""
REJOIN_PERIODS = 10
"""A wheel given up on is waited for again once it answers within this many periods."""
CONTROLLER_STATUS = status_topic(CONTROLLER_NODE)
"""The controller's `~/status`, relative to the spacecraft's namespace (both in the root one
by default): its status (name "<node>: <component>", the node ending so) paces the clock."""
MAX_TICK_NS = round(1e9 / MIN_RATE_HZ)
"""Longest control period (ns): a controller's next tick further ahead is refused."""

RELIABLE = qos_profile(TELEMETRY_QOS)
"""Every topic of the loop as the wheels' telemetry (deep enough that a recorder stalled for a
while under load gets every sample: at depth 100 a paced loop outran it by 15 periods)."""

_CLASSES = {cls.__module__.split('.')[0] + '/msg/' + cls.__name__: cls
            for cls in (Imu, Vector3Stamped, AccelStamped, PoseStamped)}
PUBLISHED = (*((topic, _CLASSES[kind]) for topic, kind in SPACECRAFT_TELEMETRY.items()),
             (OWN_STATUS_TOPIC, DiagnosticArray))
"""The topics the spacecraft publishes every period (the interface's table, then its status),
with their types."""
HELP_TOPICS = (
    f'publishes:  {", ".join(name for name, _ in PUBLISHED)}, {DIAGNOSTICS_TOPIC}, '
    f'{CLOCK_TOPIC} (clock.publish)',
    f'subscribes: {", ".join(f"WHEEL/{t}" for t in WHEEL_ANSWER_TOPICS)} for each WHEEL of the '
    f'wheels parameter, {", ".join(SPACECRAFT_INPUTS)}; {CONTROL_TORQUE_TOPIC} and the '
    'controller\'s status (clock.publish)',
)
"""The topics `spacecraft_node --help` lists, from the interface's tables."""


def _steady() -> RosClock:
    return RosClock(clock_type=ClockType.STEADY_TIME)


class SpacecraftNode(Node):
    """The rigid body of the closed loop: wheel wrenches in, attitude and momentum out."""

    def __init__(self, files: Sequence[str], flat: dict[str, Any]) -> None:
        super().__init__(NODE_NAME)
        self.refusals = RefusalCounter(self.get_logger())
        guard_time_source(self, self.refusals)
        c: SpacecraftConfig = declare_config(self, SPACECRAFT, flat, ', '.join(files) or '-p')
        self._config = c
        self._body = Spacecraft(c)
        self._changes = ParameterChanges(self, SPACECRAFT, c, self._accept)
        self.period_ns = round(1e9 / c.publish_rate)
        """One period of the body's publications, ns."""
        self._paced = c.clock.publish
        self._t0_ns: int | None = CLOCK_START_NS if self._paced else None
        # Per wheel: the latest stamp (ns) of its wrench and of its momentum.
        self._stamps = {ns: [-1, -1] for ns in c.wheels}
        self.heard_wall: dict[str, float] = {}  # per wheel: when it last sent anything (wall)
        self.silent: set[str] = set()
        """Wheels given up on (pacing: no longer waited for), until they are heard again."""
        self._state: BodyState = self._body.state()
        self._pubs = {name: self.create_publisher(kind, name, RELIABLE,
                                                  event_callbacks=QUIET_PUBLISHER)
                      for name, kind in PUBLISHED}
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, RELIABLE,
                                               event_callbacks=QUIET_PUBLISHER)
        self._status_name = status_name(self.get_fully_qualified_name(),
                                             SPACECRAFT_COMPONENT)
        self._hardware_id = hardware_id(self.get_namespace())
        self.wheel_subscriptions: list[Any] = []
        """Each wheel's wrench and momentum subscriptions (the pacer waits for publishers)."""
        for ns in c.wheels:  # slot 0 wrench, 1 momentum (WHEEL_ANSWER_TOPICS)
            for slot, kind in enumerate((WrenchStamped, Vector3Stamped)):
                self.wheel_subscriptions.append(self.create_subscription(
                    kind, f'{ns}/{WHEEL_ANSWER_TOPICS[slot]}', self._on_wheel(ns, slot),
                    RELIABLE, event_callbacks=QUIET_SUBSCRIPTION))
        self.create_subscription(Vector3Stamped, EXTERNAL_TORQUE_TOPIC, self._on_external,
                                 RELIABLE)
        self._steps = 0
        self._diag_steps = 0
        self._diag_wall = time.monotonic()
        self.create_timer(1.0, self._publish_diagnostics, clock=_steady())
        if self._paced:
            self._pacer = _Pacer(self, c)
        else:
            self._pacer = None
            self.create_timer(1.0 / c.publish_rate, self._follow_node_clock)
        clock = '/clock published' if self._paced else 'the node clock'
        self.get_logger().info(start_line(
            self, f'{len(c.wheels)} wheels ({", ".join(c.wheels)}), body at '
            f'{c.publish_rate:g} Hz on {clock}; params files: {", ".join(files) or "none"}'))

    # ------------------------------------------------------------------ the runtime's
    @property
    def config(self) -> SpacecraftConfig:
        """The parameters in force (after every accepted change)."""
        return self._config

    def start(self) -> None:
        """Nothing runs beside the executor: the timers and callbacks do the work."""

    def stop(self) -> None:
        """Nothing to stop beside the executor."""

    @property
    def failed(self) -> bool:
        """Never: a step that is not finite is counted, the state kept."""
        return False

    # ------------------------------------------------------------------ inputs
    def _accept(self, old: SpacecraftConfig, new: SpacecraftConfig) -> None:
        self._body.update_config(new)
        self._config = new

    def _on_wheel(self, ns: str, slot: int):  # noqa: ANN202
        take = self._body.wheel_wrench if slot == 0 else self._body.wheel_momentum
        topic = f'{ns}/{WHEEL_ANSWER_TOPICS[slot]}'  # slot 0 wrench, 1 momentum

        def callback(msg: Any) -> None:
            stamp = stamp_of(msg)
            values = vector_of(msg.wrench.torque if slot == 0 else msg.vector)
            refusal = self._stamp_refusal(stamp)
            if refusal is not None:
                self.refusals.refuse(topic, refusal)
                return
            pacer = self._pacer
            if pacer is not None and not pacer.started and stamp == self._stamps[ns][slot]:
                return  # the first answer again, for a reader that matched late (wheel_node)
            if self._t0_ns is None:
                self._t0_ns = stamp  # real time: model time 0 at the first wheel message
            if not take(ns, (stamp - self._t0_ns) * 1e-9, values):
                self.refusals.refuse(topic, f'stamp {stamp} ns, {values!r}: a finite vector '
                                     'within bounds (doc/interface.md), stamped after the last '
                                     'one applied')
                return
            stamps = self._stamps[ns]
            stamps[slot] = max(stamps[slot], stamp)
            self.heard_wall[ns] = time.monotonic()
            # What the pacer waits for changes only when a wheel has answered the period (both
            # its messages) or rejoins: a poll on its first message would find the same wheels
            # due (the wall timer polls meanwhile). Half the polls of a running loop.
            if pacer is not None and (not pacer.started or min(stamps) >= pacer.clock_ns
                                      or ns in self.silent):
                pacer.poll()
        return callback

    def _stamp_refusal(self, stamp: int) -> str | None:
        """Why a wheel message stamped `stamp` (ns) is refused, by the node's clock: when pacing,
        the period published (a wheel cannot be ahead of it); else the node clock with
        STAMP_AHEAD_TOLERANCE_NS, and a first message that would set model time 0 must not be
        older than wheel_timeout."""
        if self._pacer is not None:
            return stamp_refusal(stamp, self._pacer.clock_ns, tolerance_ns=0)
        now = self.get_clock().now().nanoseconds
        if self._t0_ns is None and stamp < now - round(self._config.wheel_timeout * 1e9):
            return (f'stamped {stamp} ns, older than wheel_timeout on the node clock ({now} ns): '
                    'it cannot set model time 0')
        return stamp_refusal(stamp, now, None, STAMP_AHEAD_TOLERANCE_NS)

    def _on_external(self, msg: Vector3Stamped) -> None:
        values = vector_of(msg.vector)
        if not self._body.set_external_torque(values):
            self.refusals.refuse(EXTERNAL_TORQUE_TOPIC, f'{values!r}: a finite vector, each '
                                 'component within ±1e4 N·m')

    def answered_ns(self, ns: str) -> int:
        """The latest stamp up to which wheel `ns` has sent both its wrench and momentum."""
        return min(self._stamps[ns])

    # ------------------------------------------------------------------ integration
    def _follow_node_clock(self) -> None:
        """Real time: integrate up to what every wheel has covered, publish if it moved."""
        now_ns = self.get_clock().now().nanoseconds
        if self._t0_ns is None:
            self._t0_ns = now_ns
        ready = self._body.ready_time_s((now_ns - self._t0_ns) * 1e-9)
        if ready > self._body.time_s:
            self.step_to(self._t0_ns + round(ready * 1e9))

    def step_to(self, t_ns: int) -> BodyState:
        """Integrate the body to t_ns (node time base) and publish it stamped t_ns."""
        assert self._t0_ns is not None
        target_s = (t_ns - self._t0_ns) * 1e-9
        if target_s > self._body.time_s:
            self._state = self._body.advance(target_s)
        self._steps += 1
        self._publish(t_ns)
        return self._state

    def _publish(self, t_ns: int) -> None:
        """Publish the body's state (imu, angular_momentum, accel, status) stamped t_ns; a state
        that is not finite is not published (counted as a failed output, status ERROR)."""
        s = self._state
        if finite((*s.attitude_xyzw, *s.rate_body_rad_s, *s.accel_body_rad_s2,
                   *s.momentum_inertial)):
            for topic, msg in body_messages(t_ns, s).items():
                self._pubs[topic].publish(msg)
        else:  # a backstop: the core keeps its last finite state (physics_errors)
            self.refusals.refuse('output', f'body state at {t_ns} ns not finite')
        self._pubs[OWN_STATUS_TOPIC].publish(self._status(t_ns, s))

    def republish_state(self, t_ns: int) -> None:
        """Publish the body at t_ns again (the state already published), for a subscriber that
        came late to the start (the controller, a recorder)."""
        self._publish(t_ns)

    def _timed_out(self, s: BodyState) -> list[str]:
        return sorted(set(s.wheels_timed_out) | self.silent)

    def _status(self, t_ns: int, s: BodyState, extra: Sequence[tuple[str, object]] = ()) -> Any:
        """The status at t_ns: ERROR while a wheel (or, pacing, the controller) is timed out,
        the loop then missing its torques (or its pace), else OK."""
        timed_out = self._timed_out(s)
        faults = [f'wheels timed out: {",".join(timed_out)}'] if timed_out else []
        if self._pacer is not None and self._pacer.controller_state == 'timed out':
            faults.append('controller timed out')
        if s.physics_errors:
            faults.append(f'physics error: {s.physics_errors} steps not finite, state kept')
        level = DiagnosticStatus.ERROR if faults else DiagnosticStatus.OK
        message = ', '.join(faults) or 'ok'
        if self._pacer is not None:
            level, message = self._pacer.judged(level, message)
        pairs: list[tuple[str, object]] = [
            ('model_time_s', s.time_s),
            ('wheels_heard', ','.join(s.wheels_heard)),
            ('wheels_timed_out', ','.join(timed_out)),
            ('rejected_messages', s.rejected_messages),
            ('refused_inputs', self.refusals.count()),
            ('physics_errors', s.physics_errors),
            # the body's publications so far, this one included (a republish is the same one):
            # what a recording lost of `imu` is its shortfall over the stamps it holds
            ('periods_published', self._steps),
            *((key, float(s.rate_body_rad_s[i])) for i, key in enumerate(RATE_COLUMNS)),
        ]
        if self._pacer is not None:
            pairs += self._pacer.status_pairs()
        return apply_refusal_status(status_array(t_ns, self._status_name, self._hardware_id,
                                                 level, message, [*pairs, *extra]),
                                    self.refusals)

    def _publish_diagnostics(self) -> None:
        now = time.monotonic()
        span = now - self._diag_wall
        rate = (self._steps - self._diag_steps) / span if span > 0 else 0.0
        self._diag_wall, self._diag_steps = now, self._steps
        t_ns = (self._t0_ns or 0) + round(self._state.time_s * 1e9)
        self._diag_pub.publish(self._status(t_ns, self._state, (('achieved_rate_hz', rate),)))


class _Pacer:
    """`/clock` one period at a time, never past what every wheel and the controller answered."""

    def __init__(self, node: SpacecraftNode, c: SpacecraftConfig) -> None:
        self.node = node
        self.clock_ns = CLOCK_START_NS
        self.started = False
        self.published = False  # whether the body was published at clock_ns
        self.start_wall = time.monotonic()
        self.pace_wall: float | None = None  # wall time of model time 0, for clock.speed
        self._pace_speed = 0.0  # the clock.speed pace_wall was anchored for
        self.waiting_since = time.monotonic()
        self.next_tick_ns: int | None = None  # the controller's next tick, once heard
        self.answered_tick_ns = -1  # the latest imu stamp the controller answered
        self.status_tick_ns = -1  # the latest tick its status described
        self.controller_state = 'not heard'
        self.controller_heard_wall = self.start_wall  # when it last sent anything
        self.watch = PaceWatch(self.start_wall, CLOCK_START_NS)
        self.slow: str | None = None  # the last pace report's WARN line, while it holds
        self._ran_whole_window = False  # whether the clock ran through the report's window
        self._last_send = 0.0
        self.clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, RELIABLE,
                                              event_callbacks=QUIET_PUBLISHER)
        node.create_subscription(Vector3Stamped, CONTROL_TORQUE_TOPIC, self._on_control,
                                 RELIABLE, event_callbacks=QUIET_SUBSCRIPTION)
        node.create_subscription(DiagnosticArray, CONTROLLER_STATUS, self._on_controller_status,
                                 RELIABLE, event_callbacks=QUIET_SUBSCRIPTION)
        node.create_timer(0.02, self.poll, clock=_steady())
        node.create_timer(PACE_REPORT_S, self._report_pace, clock=_steady())

    # ------------------------------------------------------------------ the controller
    def _on_control(self, msg: Vector3Stamped) -> None:
        stamp = stamp_of(msg)
        refusal = stamp_refusal(stamp, self.clock_ns, tolerance_ns=0)
        if refusal is not None:  # an answer to an imu not yet published
            self.node.refusals.refuse(CONTROL_TORQUE_TOPIC, refusal)
            return
        self.answered_tick_ns = max(self.answered_tick_ns, stamp)
        self.controller_heard_wall = time.monotonic()
        self.poll()

    def _on_controller_status(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if not status_node(status.name).endswith(CONTROLLER_NODE):
                continue
            values = {kv.key: kv.value for kv in status.values}
            try:
                nxt = int(values[NEXT_TICK_KEY])
            except (KeyError, ValueError):
                self.node.refusals.refuse('status', f'controller status without {NEXT_TICK_KEY}')
                continue
            stamp = stamp_of(msg)
            refusal = stamp_refusal(stamp, self.clock_ns, tolerance_ns=0)
            if refusal is None and not stamp < nxt <= stamp + MAX_TICK_NS:
                refusal = f'{NEXT_TICK_KEY} {nxt}: after the stamp {stamp} ns, by at most ' \
                    f'{MAX_TICK_NS * 1e-9:g} s (the slowest control_rate)'
            if refusal is not None:
                self.node.refusals.refuse('status', refusal)
                continue
            self.status_tick_ns = max(self.status_tick_ns, stamp)
            self.controller_heard_wall = time.monotonic()
            self.next_tick_ns = nxt if self.next_tick_ns is None else max(self.next_tick_ns, nxt)
            self.controller_state = 'answering'
        self.poll()

    def _controller_due(self) -> bool:
        """Whether the controller still owes an answer to the imu at clock_ns."""
        t = self.clock_ns
        if self.next_tick_ns is None:  # not heard: wait for it at the start, if it is coming
            return not self.started and self.controller_state == 'not heard' and (
                self.node.count_publishers(CONTROL_TORQUE_TOPIC) > 0
                or time.monotonic() - self.start_wall < CONTROLLER_GRACE_S)
        if self.next_tick_ns > t:
            return False
        return self.answered_tick_ns < t or self.status_tick_ns < t

    # ------------------------------------------------------------------ the wheels
    def _wheels_due(self) -> list[str]:
        """Wheels that have not answered clock_ns and are not given up on.

        A wheel given up on is waited for again once it has answered a recent period (a node
        that came back and caught up with the clock).
        """
        node = self.node
        due = []
        for ns in node.config.wheels:
            answered = node.answered_ns(ns)
            if ns in node.silent:
                if answered < self.clock_ns - REJOIN_PERIODS * node.period_ns:
                    continue
                node.silent.discard(ns)
                node.get_logger().info(f'wheel {ns} heard again')
            if answered < self.clock_ns:
                due.append(ns)
        return due

    def _give_up(self, wheels: list[str], controller: bool) -> None:
        """After the wait allowed: flag what did not answer and go on without it."""
        node = self.node
        waited = time.monotonic() - self.waiting_since
        if wheels:
            node.silent.update(wheels)
            node.get_logger().warn(f'no answer from {", ".join(wheels)} for {waited:.1f} s of '
                                   'wall time: flagged timed out, exerting nothing; the clock '
                                   'goes on without it')
        if controller:
            node.get_logger().warn(f'no answer from the controller for {waited:.1f} s of wall '
                                   'time: flagged; the clock goes on without it until it is '
                                   'heard again')
            self.controller_state = 'timed out' if self.next_tick_ns is not None else 'absent'
            self.next_tick_ns = None

    # ------------------------------------------------------------------ the clock
    def poll(self) -> None:
        """Advance as far as the answers allow (called on every input and by a wall timer)."""
        node = self.node
        watch = self.watch
        for _ in range(1000):  # bounded: a callback never spins for ever
            if not self.started and not self._subscriptions_matched():
                self._waiting(('publishers of the wheel topics',))
                return
            if not self.published:
                wheels = self._wheels_due()
                gone = [ns for ns in wheels if self._gone(self.node.heard_wall.get(ns),
                                                          f'{ns}/{WHEEL_ANSWER_TOPICS[0]}')]
                self._give_up(gone, False)
                waiting = tuple(ns for ns in wheels if ns not in gone)
                if waiting:  # alive, maybe slow: waited for (the pace report says so)
                    self._waiting(waiting)
                    self._republish_clock()
                    return
                watch.stepped(self.clock_ns, time.monotonic())
                node.step_to(self.clock_ns)
                self.published = True
                self.waiting_since = time.monotonic()
            if self._controller_due():
                if not self._gone(self.controller_heard_wall, CONTROL_TORQUE_TOPIC):
                    self._waiting(('controller',))
                    if not self.started:  # a controller that starts late missed the first imu
                        self._republish_clock(imu=True)
                    return
                self._give_up([], True)
            if not self._paced_ok():
                watch.note((BY_DESIGN,), time.monotonic())
                if not self.started:  # held at the start: a late subscriber gets the first state
                    self._republish_clock(imu=True)
                return
            watch.note((), time.monotonic())
            self.started = True
            self.clock_ns += node.period_ns
            self.published = False
            self.waiting_since = time.monotonic()
            self.clock_pub.publish(clock_msg(self.clock_ns))

    def _subscriptions_matched(self) -> bool:
        """Whether every wheel topic has a publisher (else the first answers could be lost)."""
        return all(s.get_publisher_count() > 0 for s in self.node.wheel_subscriptions) or \
            time.monotonic() - self.start_wall > STARTUP_WAIT_S

    def _gone(self, heard_wall: float | None, topic: str) -> bool:
        """Whether a wheel or the controller that owes an answer is given up on: it sent
        nothing for wheel_timeout of wall time (STARTUP_WAIT_S before the clock started), or
        it has left the graph (no publisher of `topic` any more). One alive but slow is not."""
        now = time.monotonic()
        allowed = STARTUP_WAIT_S if not self.started else self.node.config.wheel_timeout
        silent = now - max(heard_wall or self.start_wall, self.start_wall, self.waiting_since)
        if silent > allowed:
            return True
        # a graph query is not free: only once it has been silent for a while
        return self.started and silent > LEFT_CHECK_S and self.node.count_publishers(topic) == 0

    def _report_pace(self) -> None:
        """Every PACE_REPORT_S: WARN when the pace fell below clock.speed, naming who held it.

        Not for a window the clock started in (or before): that is the start's hold, which the
        status's stall rule reports."""
        line = self.watch.report(self.node.config.clock.speed, time.monotonic())
        self.slow = line if self._ran_whole_window else None
        self._ran_whole_window = self.started
        if self.slow is not None:
            self.node.get_logger().warning(self.slow)

    def judged(self, level: bytes, message: str) -> tuple[bytes, str]:
        """The status's level and message with the pace's: WARN while the pace is below
        clock.speed or no period has been published for a while (saying what it waits for)."""
        notes = [n for n in (self.watch.stall(time.monotonic()), self.slow) if n]
        if not notes:
            return level, message
        words = ', '.join(notes if message == 'ok' else [message, *notes])
        return max(level, DiagnosticStatus.WARN), words

    def _republish_clock(self, imu: bool = False) -> None:
        """Send the clock (and the body's state) again while waiting, for a late subscriber."""
        now = time.monotonic()
        if now - self._last_send >= 0.1:
            self._last_send = now
            self.clock_pub.publish(clock_msg(self.clock_ns))
            if imu:
                self.node.republish_state(self.clock_ns)

    def _waiting(self, who: tuple[str, ...]) -> None:
        """The clock waits for `who` (noted for the pace's account); before the start, the pace
        is counted from the moment everyone has answered, not from now."""
        self.watch.note(who, time.monotonic())
        if not self.started:
            self.pace_wall = None

    def _paced_ok(self) -> bool:
        """Whether clock.speed lets the clock take its next step now.

        The pace is anchored (model time now, at this wall time) once, when everyone answered
        the first period, and again whenever clock.speed changes. (It was re-anchored at every
        look before the start: with a speed above 0 the clock then never left model time 0.)
        """
        speed = self.node.config.clock.speed
        now = time.monotonic()
        if speed <= 0.0:
            self.pace_wall = None
            return True
        model_s = (self.clock_ns - CLOCK_START_NS) * 1e-9
        if self.pace_wall is None or speed != self._pace_speed:
            self.pace_wall = now - model_s / speed
            self._pace_speed = speed
        return now >= self.pace_wall + (model_s + self.node.period_ns * 1e-9) / speed

    def status_pairs(self) -> list[tuple[str, object]]:
        """The pacing's status values."""
        return [('clock_s', self.clock_ns * 1e-9), ('controller', self.controller_state),
                ('waiting_for', ','.join(self.watch.waiting_for()))]


def main(args: Sequence[str] | None = None) -> int:
    """Run spacecraft_node until SIGINT or SIGTERM; the exit status (1: refused to start)."""
    return run_node(NODE_NAME, SPACECRAFT, lambda files, flat: SpacecraftNode(files, flat), args,
                    topics=HELP_TOPICS)


if __name__ == '__main__':
    import sys

    sys.exit(main())
