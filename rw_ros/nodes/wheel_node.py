"""The reaction wheel on ROS 2: a thin node over the physics core (topics: doc/interface.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import math
import sys
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from rw_ros.interface import telemetry
from rw_ros.interface.closed_loop import CLOCK_TOPIC
from rw_ros.interface.names import (
    COMMAND_LINK_KEY,
    COMMAND_TOPICS,
    DIAGNOSTICS_TOPIC,
    NSP_FRAMES_TOPIC,
    WHEEL_NODE,
    command_topic,
    hardware_id,
    status_name,
)
from rw_ros.interface.telemetry import BUS_VOLTAGE_TOPIC, TOPIC_RATES, WHEEL_TELEMETRY
from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.inputs import (
    BodyAccelInput,
    BusVoltageInput,
    ClearFaultsInput,
    CommandInput,
    Input,
    ParameterInput,
    ResetInput,
    Schedule,
    ScheduleError,
    apply_input,
    load_scenario,
)
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig
from rw_ros.model.wheel.sampling import sampling_warning
from rw_ros.model.wheel.speed_loop import speed_loop_warning
from rw_ros.nodes.conversions import (
    STATUS_KEYS,
    TelemetryMessages,
    cycle_offset_ns,
    diagnostic_array,
    diagnostic_status,
    message_class,
    qos_profile,
)
from rw_ros.nodes.cycle_probe import CycleProbe
from rw_ros.nodes.edge import apply_refusal_status, guard_time_source, take_over_time_source
from rw_ros.nodes.nsp_port import NspPort
from rw_ros.nodes.runtime import (
    QUIET_PUBLISHER,
    ParameterChanges,
    RefusalCounter,
    SimClock,
    StartupError,
    declare_config,
    read_files,
    run_node,
)
from rw_ros.nodes.wheel_cycle import (
    Arrival,
    CycleStats,
    FirstAnswer,
    Inbox,
    non_finite_field,
    zero_output,
)
from rw_ros.params.errors import ParameterError, ParamsFileError

NODE_NAME = WHEEL_NODE
TELEMETRY_TOPICS = {topic: message_class(kind) for topic, kind in WHEEL_TELEMETRY.items()}
"""The telemetry topics of `rw_ros.interface.telemetry` and their rclpy message classes."""
HELP_TOPICS = (
    f'publishes:  {", ".join(TELEMETRY_TOPICS)}, {DIAGNOSTICS_TOPIC}',
    f'subscribes: {", ".join(COMMAND_TOPICS)}, {BUS_VOLTAGE_TOPIC}, {CLOCK_TOPIC} '
    '(use_sim_time), the '
    'body_accel_topic parameter\'s (if set)',
    'services:   ~/reset, ~/clear_faults',
    f'NSP:        the NRWA-T6 protocol on the nsp.device line (a pty or a serial port) when set; '
    f'{NSP_FRAMES_TOPIC} while nsp.frames is true',
)
"""The topics `wheel_node --help` lists."""

COMMAND_QOS = qos_profile(telemetry.COMMAND_QOS)
TELEMETRY_QOS = qos_profile(telemetry.TELEMETRY_QOS)

SLEEP_CHUNK_S = 0.05
"""Longest single sleep of the physics loop between cycles: how soon it notices a stop."""

PHYSICS_FAULT = 'physics_error'
"""Fault flagged in the cycle where the model failed on its input and the wheel was reset."""

CLOCK_JUMP_FAULT = 'clock_jump'
"""Fault flagged in the first cycle after /clock jumped back or leapt forward (a new grid)."""

__all__ = ['STATUS_KEYS', 'StartupError', 'WheelNode', 'main']


class WheelNode(Node):
    """One reaction wheel: commands in, telemetry out every cycle, parameters to the contract."""

    def __init__(self, params_files: Sequence[str] = (),
                 flat: Mapping[str, Any] | None = None) -> None:
        super().__init__(NODE_NAME)
        self.refusals = RefusalCounter(self.get_logger())
        try:
            checked = flat is not None
            if flat is None:  # made directly, not by main: read the files here
                flat = read_files(WHEEL, params_files, self.get_fully_qualified_name())
            self._config = declare_config(self, WHEEL, flat,
                                          ', '.join(params_files) or 'command line', checked)
            c = self._config
            self._schedule = Schedule(load_scenario(c.scenario_file, c) if c.scenario_file
                                      else (), c.physics_rate)
        except (ParameterError, ParamsFileError, ScheduleError) as err:
            self.destroy_node()
            raise StartupError(str(err)) from None
        c = self._config
        self._warn_speed_loop(c)
        self._warn_sampling(c)
        self._wheel = Wheel(c, namespace=self.get_namespace())
        self._inbox = Inbox()
        self._stop = threading.Event()
        self._failed = False
        self._reset_pending = False
        self._resets = [0, 0]  # requested, applied (coalesced within a cycle)
        self._last_error_s = -math.inf
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_clock = SimClock(self.refusals, self.get_logger())
        guard_time_source(self, self.refusals, count=False)  # SimClock counts a refused /clock
        self._status_name = status_name(self.get_fully_qualified_name())
        self._hardware_id = hardware_id(self.get_namespace())
        self._messages = TelemetryMessages(c.frame_id, c.joint_name, self._status_name,
                                           self._hardware_id)
        as_objects = self._messages.use_encoders(self._wheel.initial_output())
        if as_objects:  # only where this middleware encodes otherwise than plain CDR
            self.get_logger().warn(f'telemetry {", ".join(as_objects)} published as message '
                                   'objects: its bytes encoder disagrees with rclpy\'s own')
        self._pubs = {name: self.create_publisher(kind, name, TELEMETRY_QOS,
                                                        event_callbacks=QUIET_PUBLISHER)
                      for name, kind in TELEMETRY_TOPICS.items()}
        # Bytes go out through each publisher's rclpy handle (`_publish`), held in use for the
        # physics loop's life (`_run`) as Publisher.publish holds it for each call: its type
        # checks and use count cost ~1 µs of its ~2.5 µs a topic, eight topics a cycle. None
        # with an rclpy whose handle has no publish_raw (Publisher.publish then).
        self._handles = [pub.handle for pub in self._pubs.values()]
        self._raw = ({name: pub.handle.publish_raw for name, pub in self._pubs.items()}
                     if all(hasattr(h, 'publish_raw') for h in self._handles) else {})
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, TELEMETRY_QOS,
                                               event_callbacks=QUIET_PUBLISHER)
        subs = [self.create_subscription(Float64, topic, self._command_callback(mode),
                                         COMMAND_QOS) for topic, mode in COMMAND_TOPICS.items()]
        subs.append(self.create_subscription(Float64, BUS_VOLTAGE_TOPIC, self._on_bus_voltage,
                                             COMMAND_QOS))
        if c.body_accel_topic:  # body coupling: follow the spacecraft's angular acceleration
            subs.append(self.create_subscription(AccelStamped, c.body_accel_topic,
                                                 self._on_body_accel, COMMAND_QOS))
        if self._use_sim_time:
            self.create_subscription(Clock, CLOCK_TOPIC, self._sim_clock.on_clock,
                                     qos_profile(telemetry.CLOCK_QOS))
            self._sim_clock.forward = take_over_time_source(self)  # one /clock subscription
        services = [self.create_service(Trigger, '~/reset', self._on_reset),
                    self.create_service(Trigger, '~/clear_faults', self._on_clear_faults)]
        self._changes = ParameterChanges(self, WHEEL, c, self._accept_change)
        self._command_link = 'none'  # which link commanded last: topics or nsp
        try:
            self._nsp = NspPort.open(self, c, self._nsp_command, self._put)
        except OSError as err:
            self.destroy_node()
            raise StartupError(f'nsp.device {c.nsp.device!r}: cannot open it: {err}') from None
        if self._nsp is not None:  # status then ends with the link and the NSP counters
            self._messages.status_extra = self._nsp_status
        self._rates_of: WheelConfig | None = None  # the config _divisors were found for
        self._divisors: tuple[tuple[str, int], ...] = ()
        self._probe = None if self._use_sim_time else CycleProbe.from_env()  # benchmarks only
        self._thread = threading.Thread(target=self._run, name='wheel_physics', daemon=True)
        self.get_logger().info(self._start_line(params_files, subs,
                                                [srv.service_name for srv in services]))

    # ------------------------------------------------------------------ start-up
    def _start_line(self, params_files: Sequence[str], subs: Sequence[Any],
                    services: Sequence[str]) -> str:
        """The one INFO line at start: namespace, model, rates, params files and topics."""
        c = self._config
        clock = '/clock (use_sim_time)' if self._use_sim_time else 'the wall clock'
        telemetry = [p.topic_name for p in (*self._pubs.values(), self._diag_pub)]
        nsp = f'; {self._nsp.describe()}' if self._nsp is not None else ''
        slower = f' ({rates_text(c)})' if rates_text(c) else ''
        return (f'started in namespace {self.get_namespace()}: model {c.model}, telemetry at '
                f'{c.publish_rate:g} Hz{slower}, physics at {c.physics_rate:g} Hz on {clock}; '
                f'params files: {", ".join(params_files) or "none (defaults)"}; commands in: '
                f'{", ".join(sub.topic_name for sub in subs)}; telemetry out: '
                f'{", ".join(telemetry)}; services: {", ".join(services)}{nsp}')

    def start(self) -> None:
        """Start the physics and telemetry thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the physics thread and wait for it."""
        self._stop.set()
        self._sim_clock.wake()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        if self._probe is not None:
            self._probe.save()
        if self._nsp is not None:
            self._nsp.close()

    @property
    def failed(self) -> bool:
        """Whether the physics thread ended on an error."""
        return self._failed

    # ------------------------------------------------------------------ inputs (executor thread)
    def _now(self) -> tuple[int, int]:
        """(now, clock epoch) on the loop's time base: monotonic ns, or the last /clock."""
        if self._use_sim_time:
            state = self._sim_clock.state
            return state if state is not None else (-(2**62), 0)
        return time.monotonic_ns(), 0

    def _put(self, item: Input) -> None:
        now, epoch = self._now()
        self._inbox.put(Arrival(now, item, epoch))

    def _command_callback(self, mode: str):  # noqa: ANN202
        def callback(msg: Float64) -> None:
            self._command_link = 'topics'
            self._put(CommandInput(mode, float(msg.data)))
        return callback

    def _nsp_command(self, mode: str, value: float) -> None:
        """A command from the NSP link (its thread), down the same path as the topics'."""
        self._command_link = 'nsp'
        self._put(CommandInput(mode, value))

    def _nsp_status(self) -> tuple[tuple[str, str], ...]:
        """The status's NSP pairs of this cycle (physics thread; only while NSP is on)."""
        return self._nsp.status_pairs(self._command_link)  # type: ignore[union-attr]

    def _on_bus_voltage(self, msg: Float64) -> None:
        self._put(BusVoltageInput(float(msg.data)))

    def _on_body_accel(self, msg: AccelStamped) -> None:
        a = msg.accel.angular
        self._put(BodyAccelInput((a.x, a.y, a.z)))

    def _on_clear_faults(self, request: Trigger.Request,
                         response: Trigger.Response) -> Trigger.Response:
        latched = self._wheel.latched
        self._put(ClearFaultsInput())
        response.success = True
        response.message = ('overspeed_latch cleared at the next cycle boundary' if latched
                            else 'no latched fault; parameter faults (fault.*) are cleared by '
                            'setting them back')
        return response

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._resets[0] += 1
        response.success = True
        if self._reset_pending:  # one reset per cycle boundary however many are asked for
            response.message = 'reset at the next cycle boundary (already requested)'
            return response
        self._reset_pending = True
        if self._nsp is not None:  # RESET_n: lit again after a TRIP-LCL
            self._nsp.reset()
        self._put(ResetInput())
        response.message = 'reset at the next cycle boundary'
        return response

    def _accept_change(self, before: WheelConfig, after: WheelConfig) -> None:
        """Hand an accepted run-time change to the physics thread (at a cycle boundary)."""
        self._warn_speed_loop(after, before=before)
        self._warn_sampling(after, before=before)
        self._put(ParameterInput.between(before, after))

    def _warn_speed_loop(self, config: WheelConfig, before: WheelConfig | None = None) -> None:
        """Log why speed mode would diverge: at start, and when a change causes or alters it."""
        warning = speed_loop_warning(config)
        if warning is not None and (before is None or warning != speed_loop_warning(before)):
            self.get_logger().warn(warning)

    def _warn_sampling(self, config: WheelConfig, before: WheelConfig | None = None) -> None:
        """Log when the physics rate under-samples ripple or cogging: at start, on a change."""
        warning = sampling_warning(config)
        if warning is not None and (before is None or warning != sampling_warning(before)):
            self.get_logger().warn(warning)

    # ------------------------------------------------------------------ physics thread
    def _run(self) -> None:
        try:
            with contextlib.ExitStack() as held:
                for handle in self._handles:  # in use: destroyed only once the loop is over
                    held.enter_context(handle)
                self._loop()
        except Exception as exc:  # noqa: BLE001 - a dying context at shutdown ends the loop
            if self._stop.is_set() or not self.context.ok():
                return
            self._failed = True
            self.get_logger().fatal(f'physics loop failed: {type(exc).__name__}: {exc}')
            self.context.try_shutdown()
        finally:
            # A context shut down behind a woken executor (rclpy's own signal handling, when a
            # program spins the node itself) leaves it waiting with no timeout. This thread sees
            # the dead context within a cycle, so it wakes the executor once more.
            executor = self.executor
            if executor is not None and not self._stop.is_set():
                executor.wake()

    def _running(self) -> bool:
        """Whether the physics loop should go on: not stopped, and the ROS context alive."""
        return not self._stop.is_set() and self.context.ok()

    def _wait_for_start(self) -> tuple[int, int, int] | None:
        """(base_ns, t_start_ns, epoch) when the loop starts; None if stopped first."""
        if not self._use_sim_time:
            base = time.monotonic_ns()
            return base, self.get_clock().now().nanoseconds, 0
        while self._running():
            state = self._sim_clock.state
            if state is not None:
                return state[0], state[0], state[1]
            self._wait(0)
        return None

    def _loop(self) -> None:
        started = self._wait_for_start()
        if started is None:
            return
        base, t_start, epoch = started
        rate = self._config.publish_rate
        # From the grid's start (wall clock: `base` itself), so the first report covers a full
        # second of cycles: cycle `rate` is not due before then.
        stats = CycleStats(time.monotonic() if self._use_sim_time else base * 1e-9)
        first = self._publish(self._checked(self._wheel.initial_output()), t_start, 0)
        answer = FirstAnswer(self._pubs, first) if self._use_sim_time else None
        k = k0 = 0  # cycle, and the cycle at which the grid last started (base, t_start)
        due = cycle_offset_ns(1, rate)  # offset of cycle k + 1 from the grid's start, ns
        period_s, diagnostics_every = 1.0 / rate, max(1, round(rate))
        jumped = False
        while self._running():
            now, now_epoch = self._now()
            if now_epoch != epoch:  # /clock jumped: a new grid from the new time on
                base = t_start = now
                k0, epoch, jumped = k, now_epoch, True
                due = cycle_offset_ns(1, rate)
            due_offset = now - base
            if due > due_offset:
                if k == 0 and answer is not None:
                    answer.send_to_late_readers()
                self._wait(base + due)
                continue
            while not self._stop.is_set() and due <= due_offset:
                k += 1
                offset, due = due, cycle_offset_ns(k - k0 + 1, rate)
                out = self._safe_cycle(k - k0, base, rate, epoch)
                if jumped:
                    out = dataclasses.replace(out, faults=(*out.faults, CLOCK_JUMP_FAULT))
                    jumped = False
                stamp = t_start + offset
                if self._probe is None:
                    self._publish(out, stamp, k - k0)
                else:
                    computed = time.monotonic_ns()
                    self._publish(out, stamp, k - k0)
                    self._probe.note(base + offset, now, computed, time.monotonic_ns())
                stats.cycle(time.monotonic(), period_s)
                if k % diagnostics_every == 0:
                    self._publish_diagnostics(out, stamp, stats)

    def _wait(self, deadline_ns: int) -> None:
        """Sleep towards the deadline: at most SLEEP_CHUNK_S, so that a stop is seen soon."""
        if self._use_sim_time:
            self._sim_clock.event.wait(0.1)
            self._sim_clock.event.clear()
            return
        delay = (deadline_ns - time.monotonic_ns()) * 1e-9
        if delay > 0.0:
            # A plain sleep costs a third less CPU a wake-up than Event.wait's lock machinery
            # (benchmarks/CPU_PROFILE.md); the loop looks at the stop flag after each.
            time.sleep(min(delay, SLEEP_CHUNK_S))

    def _safe_cycle(self, j: int, base: int, rate: float, epoch: int) -> Output:
        """Cycle j of the grid; should the model fail on its input, reset it and flag the cycle."""
        try:
            out = self._cycle(j, base, rate, epoch)
            bad = non_finite_field(out)
            if bad is None:
                return out
            reason = f'non-finite {bad}'
        except (ArithmeticError, ValueError) as exc:
            reason = f'{type(exc).__name__}: {exc}'
        self._log_error(f'physics failed ({reason}); the wheel is reset')
        self._restart()
        return self._checked(self._wheel.initial_output(), PHYSICS_FAULT)

    def _checked(self, out: Output, *faults: str) -> Output:
        """An output with `faults` added; if it is not finite, zeros in its place (never sent)."""
        bad = non_finite_field(out)
        if bad is not None:  # an initial state the model cannot represent
            self._log_error(f'physics failed (non-finite {bad} in the initial state)')
            out, faults = zero_output(out), (*faults, PHYSICS_FAULT)
        return dataclasses.replace(out, faults=(*out.faults, *faults)) if faults else out

    def _log_error(self, text: str) -> None:
        """An ERROR line at most once a second, cheaply (rclpy's throttle costs ~0.6 ms a call)."""
        now = time.monotonic()
        if now - self._last_error_s >= 1.0:
            self._last_error_s = now
            self.get_logger().error(text)

    def _cycle(self, j: int, base: int, rate: float, epoch: int) -> Output:
        """Advance cycle j: the scenario's and the received inputs at their physics step
        (scenario first), parameter changes, resets and fault clearing at its end."""
        wheel = self._wheel
        n = wheel.config.steps_per_publish
        start = cycle_offset_ns(j - 1, rate)
        length = cycle_offset_ns(j, rate) - start
        inputs: list[tuple[int, Input]] = self._schedule.take(wheel.step_index, n)
        received: list[tuple[int, Input]] = []
        reset = False
        for item in self._inbox.take_until(base + start + length, epoch):
            if isinstance(item.input, ResetInput):
                self._reset_pending = False
                if reset:
                    continue
                reset = True
            if item.epoch < epoch:
                step = 0 if not received else received[-1][0]  # from before a clock jump: at once
            elif item.at_boundary or (received and received[-1][0] == n):
                step = n  # at the boundary, and everything after it, in order
            else:
                step = min(n, max(0, math.ceil((item.arrival_ns - base - start) * n / length)))
            received.append((step, item.input))
        if not inputs and not received:
            return wheel.advance(n)  # most cycles
        inputs = sorted(inputs + received, key=lambda pair: pair[0])  # stable: scenario first
        return wheel.advance(n, [(step, self._applier(item)) for step, item in inputs])

    def _applier(self, item: Input) -> Callable[[], None]:
        """The action that applies one input at its step: the core's rule, refusals counted."""
        def apply() -> None:
            if isinstance(item, ResetInput):
                self._resets[1] += 1
                self._restart()
                return
            refusal = apply_input(self._wheel, item)
            if refusal is not None:
                self.refusals.refuse(_COMMAND_KINDS.get(refusal.what, refusal.what),
                                     refusal.reason)
        return apply

    def _restart(self) -> None:
        """Reset the wheel and replay the scenario from model time 0. Its parameter changes are
        an overlay on the node's parameters, undone here, so a campaign replays as it ran."""
        if len(self._schedule):
            self._wheel.update_config(self._changes.config)
        apply_input(self._wheel, ResetInput())
        self._schedule.rewind()

    def _publish(self, out: Output, stamp_ns: int, j: int) -> dict[str, Any]:
        """Cycle j of the grid's telemetry: every topic whose rate divisor divides j; what was
        published, by topic."""
        config = self._wheel.config  # the rates in force (changes apply at a cycle boundary)
        if config is not self._rates_of:
            self._rates_of = config
            self._divisors = _divisors(config)
        skip = frozenset(t for t, n in self._divisors if j % n) if self._divisors else None
        pubs, raw = self._pubs, self._raw
        messages = self._messages.live(out, stamp_ns, skip)
        for topic, msg in messages.items():
            if msg.__class__ is bytes and raw:
                raw[topic](msg)  # the handle held by `_run`
            else:
                pubs[topic].publish(msg)  # a message object
        if self._nsp is not None:
            self._nsp.observe(out, self._wheel)
        return messages

    def _publish_diagnostics(self, out: Output, stamp_ns: int, stats: CycleStats) -> None:
        rate_hz, worst_ms = stats.report(time.monotonic())
        refused = self.refusals.counts()
        status = diagnostic_status(out, self._status_name, self._hardware_id, extra=(
            ('achieved_rate_hz', f'{rate_hz:.3f}'),
            ('worst_period_error_ms', f'{worst_ms:.3f}'),
            ('publish_rate_hz', repr(self._config.publish_rate)),
            ('model', self._wheel.config.model),
            ('refused_clock', str(refused.get('clock', 0))),
            ('callback_errors', str(refused.get('callback', 0))),
            ('resets_requested', str(self._resets[0])),
            ('resets_applied', str(self._resets[1])),
            (COMMAND_LINK_KEY, self._command_link),
            *(self._nsp.status_items() if self._nsp is not None else ()),
        ))
        msg = diagnostic_array(stamp_ns, '', [status])
        # the rule of every node: WARN while it refused something in the last second (ERROR
        # for a failed callback), so an aggregator never reads OK over refused input
        self._diag_pub.publish(apply_refusal_status(msg, self.refusals))


_COMMAND_KINDS = {mode: command_topic(mode) for mode in (*COMMAND_TOPICS.values(), 'idle')}


def _divisors(config: WheelConfig) -> tuple[tuple[str, int], ...]:
    """(topic, cycles per message) of each telemetry topic sent below publish_rate."""
    found = ((topic, config.topic_divisor(name.split('.', 1)[1]))
             for topic, name in TOPIC_RATES.items())
    return tuple((topic, n) for topic, n in found if n > 1)


def rates_text(config: WheelConfig) -> str:
    """The topics below publish_rate and their rates, for the start line ('' if none)."""
    return ', '.join(f'{topic} at {config.publish_rate / n:g} Hz'
                     for topic, n in _divisors(config))


def main(args: Sequence[str] | None = None) -> int:
    """Run one wheel node until SIGINT or SIGTERM; return the exit status (1: refused to start)."""
    return run_node(NODE_NAME, WHEEL, lambda files, flat: WheelNode(files, flat), args,
                    topics=HELP_TOPICS)


if __name__ == '__main__':
    sys.exit(main())
