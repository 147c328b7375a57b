"""The reaction wheel on ROS 2: a thin node over the physics core, speaking INTERFACE.md."""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
import rclpy.logging
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

from rw_ros.model.errors import ParameterError, ParamsFileError
from rw_ros.model.loader import ROS_OWN_KEYS, ROS_OWN_PREFIXES, read_params_file
from rw_ros.model.parameters import (
    SPECS,
    WheelConfig,
    config_from_flat,
    config_to_flat,
    parameter_specs,
    replace_parameters,
)
from rw_ros.model.sampling import sampling_warning
from rw_ros.model.speed_loop import speed_loop_warning
from rw_ros.model.wheel import Output, Wheel
from rw_ros.nodes.conversions import (
    STATUS_KEYS,
    TelemetryMessages,
    cycle_offset_ns,
    diagnostic_status,
    time_from_ns,
)
from rw_ros.nodes.params import (
    declare_from_specs,
    node_name_from_args,
    params_files_from_args,
    to_python,
)

NODE_NAME = 'wheel_node'
COMMAND_TOPICS = {'cmd/torque': 'torque', 'cmd/current': 'current', 'cmd/speed': 'speed'}
TELEMETRY_TOPICS = {'joint_states': JointState, 'momentum': Vector3Stamped,
                    'reaction_torque': Vector3Stamped, 'imbalance': WrenchStamped,
                    'wrench': WrenchStamped, 'status': DiagnosticArray}

# A best-effort subscription connects to reliable and best-effort publishers alike.
COMMAND_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.BEST_EFFORT)
# Deep enough to hold the burst of cycles published when the loop catches up after a late wake-up,
# and one second at 1 kHz for a reliable subscriber (a recorder) whose process stalls: the writer
# drops samples it has not had acknowledged once this many newer ones are published.
TELEMETRY_QOS = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                           reliability=ReliabilityPolicy.RELIABLE)

PHYSICS_FAULT = 'physics_error'
"""Fault flagged in the cycle where the model failed on its input and the wheel was reset."""

_COMMAND, _BUS, _CONFIG, _RESET, _ACCEL = 'command', 'bus', 'config', 'reset', 'accel'

# A node parameter, not a physics one: the geometry_msgs/AccelStamped topic of the body's angular
# acceleration (body frame) the wheel follows; '' (the default) is a fixed base.
BODY_ACCEL_TOPIC = 'body_accel_topic'

__all__ = ['STATUS_KEYS', 'StartupError', 'WheelNode', 'main']


class StartupError(Exception):
    """The node refuses to start; the message names the parameter, the value and the rule."""


@dataclass(frozen=True)
class _Input:
    """Something for the physics thread, stamped on the loop's time base (ns)."""

    arrival_ns: int
    kind: str
    mode: str = ''
    value: float = 0.0
    config: WheelConfig | None = None
    vector: tuple[float, float, float] = (0.0, 0.0, 0.0)


class _Inbox:
    """Inputs from the executor thread to the physics thread, in arrival order."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._items: list[_Input] = []

    def put(self, item: _Input) -> None:
        """Append one input."""
        with self._lock:
            self._items.append(item)

    def take_until(self, t_ns: int) -> list[_Input]:
        """Remove and return the inputs that arrived at or before t_ns."""
        with self._lock:
            n = 0
            while n < len(self._items) and self._items[n].arrival_ns <= t_ns:
                n += 1
            taken, self._items = self._items[:n], self._items[n:]
        return taken


class WheelNode(Node):
    """One reaction wheel: commands in, telemetry out every cycle, parameters to the contract."""

    def __init__(self, params_files: Sequence[str] = ()) -> None:
        super().__init__(NODE_NAME)
        try:
            self._config = self._load_config(params_files)
        except (ParameterError, ParamsFileError) as err:
            self.destroy_node()
            raise StartupError(str(err)) from None
        c = self._config
        self._warn_speed_loop(c)
        self._warn_sampling(c)
        self._latest_config = c  # the config after every accepted change, not yet applied
        self._config_lock = threading.Lock()
        self._wheel = Wheel(c, namespace=self.get_namespace())
        self._inbox = _Inbox()
        self._stop = threading.Event()
        self._failed = False
        self._use_sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_now_ns: int | None = None
        self._clock_event = threading.Event()
        self._base_ns: int | None = None  # loop time base at cycle 0 (monotonic or /clock)
        self._messages = TelemetryMessages(c.frame_id, c.joint_name,
                                           f'{self.get_fully_qualified_name()}', self._hw_id())
        self._pubs = {name: self.create_publisher(kind, name, TELEMETRY_QOS)
                      for name, kind in TELEMETRY_TOPICS.items()}
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', TELEMETRY_QOS)
        for topic, mode in COMMAND_TOPICS.items():
            self.create_subscription(Float64, topic, self._command_callback(mode), COMMAND_QOS)
        self.create_subscription(Float64, 'bus_voltage', self._on_bus_voltage, COMMAND_QOS)
        accel_topic = self.declare_parameter(BODY_ACCEL_TOPIC, '', ParameterDescriptor(
            description='geometry_msgs/AccelStamped topic of the body angular acceleration '
                        "(body frame) the wheel follows; '' = fixed base", read_only=True)).value
        if accel_topic:
            self.create_subscription(AccelStamped, accel_topic, self._on_body_accel, COMMAND_QOS)
        if self._use_sim_time:
            clock_qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
            self.create_subscription(Clock, '/clock', self._on_clock, clock_qos)
        self.create_service(Trigger, '~/reset', self._on_reset)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._thread = threading.Thread(target=self._run, name='wheel_physics', daemon=True)

    # ------------------------------------------------------------------ start-up
    def _hw_id(self) -> str:
        return self.get_namespace()

    def _load_config(self, params_files: Sequence[str]) -> WheelConfig:
        """Validate the params files with the core, declare every parameter, re-validate."""
        flat = _read_files(params_files, self.get_fully_qualified_name())
        # What rcl gives the node: the files merged with `-p name:=value`, checked by the core too.
        overrides = {name: to_python(p.value)
                     for name, p in getattr(self, '_parameter_overrides', {}).items()
                     if name not in ROS_OWN_KEYS and not name.startswith(ROS_OWN_PREFIXES)
                     and name != BODY_ACCEL_TOPIC}
        flat.update(overrides)
        source = ', '.join(params_files) or 'command line'
        start = config_from_flat(flat, source=source)
        declared = declare_from_specs(self, parameter_specs(), config_to_flat(start))
        return config_from_flat(declared, source=source)

    def start(self) -> None:
        """Start the physics and telemetry thread."""
        self._thread.start()

    def stop(self) -> None:
        """Stop the physics thread and wait for it."""
        self._stop.set()
        self._clock_event.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)

    @property
    def failed(self) -> bool:
        """Whether the physics thread ended on an error."""
        return self._failed

    # ------------------------------------------------------------------ inputs (executor thread)
    def _now_ns(self) -> int:
        """Now on the loop's time base: monotonic ns, or the last /clock under use_sim_time."""
        if self._use_sim_time:
            return self._sim_now_ns if self._sim_now_ns is not None else -(2**62)
        return time.monotonic_ns()

    def _command_callback(self, mode: str):  # noqa: ANN202
        def callback(msg: Float64) -> None:
            self._inbox.put(_Input(self._now_ns(), _COMMAND, mode=mode, value=float(msg.data)))
        return callback

    def _on_bus_voltage(self, msg: Float64) -> None:
        self._inbox.put(_Input(self._now_ns(), _BUS, value=float(msg.data)))

    def _on_body_accel(self, msg: AccelStamped) -> None:
        a = msg.accel.angular
        self._inbox.put(_Input(self._now_ns(), _ACCEL, vector=(a.x, a.y, a.z)))

    def _on_clock(self, msg: Clock) -> None:
        t = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self._sim_now_ns is None or t > self._sim_now_ns:
            self._sim_now_ns = t
        self._clock_event.set()

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        self._inbox.put(_Input(self._now_ns(), _RESET))
        response.success = True
        response.message = 'reset at the next cycle boundary'
        return response

    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: to_python(p.value) for p in params if p.name in SPECS}
        if not changes:
            return SetParametersResult(successful=True)
        with self._config_lock:
            try:
                candidate = replace_parameters(self._latest_config, changes)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
            self._warn_speed_loop(candidate, before=self._latest_config)
            self._warn_sampling(candidate, before=self._latest_config)
            self._latest_config = candidate
            self._inbox.put(_Input(self._now_ns(), _CONFIG, config=candidate))
        return SetParametersResult(successful=True)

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
            self._loop()
        except Exception as exc:  # noqa: BLE001 - a dying context at shutdown ends the loop
            if self._stop.is_set() or not self.context.ok():
                return
            self._failed = True
            self.get_logger().fatal(f'physics loop failed: {type(exc).__name__}: {exc}')
            self.context.try_shutdown()
        finally:
            # On SIGINT or SIGTERM rclpy wakes the executor, then shuts the context down. An
            # executor that woke in between finds the context still valid and waits again, with
            # no timeout: seen as a node that never exits. This thread sees the dead context
            # within a cycle, so it wakes the executor once more, which then ends the spin.
            executor = self.executor
            if executor is not None and not self._stop.is_set():
                executor.wake()

    def _running(self) -> bool:
        """Whether the physics loop should go on: not stopped, and the ROS context alive."""
        return not self._stop.is_set() and self.context.ok()

    def _wait_for_start(self) -> tuple[int, int] | None:
        """(base_ns, t_start_ns) when the loop starts; None if stopped first."""
        if not self._use_sim_time:
            base = time.monotonic_ns()
            return base, self.get_clock().now().nanoseconds
        while self._running():
            if self._sim_now_ns is not None and self._sim_now_ns > 0:
                return self._sim_now_ns, self._sim_now_ns
            self._clock_event.wait(0.1)
            self._clock_event.clear()
        return None

    def _loop(self) -> None:
        started = self._wait_for_start()
        if started is None:
            return
        base, t_start = started
        self._base_ns = base
        rate = self._config.publish_rate
        self._publish(self._wheel.initial_output(), t_start)
        stats = _Stats(time.monotonic())
        k = 0
        while self._running():
            now = self._now_ns()
            due_offset = now - base
            if cycle_offset_ns(k + 1, rate) > due_offset:
                self._wait(base + cycle_offset_ns(k + 1, rate))
                continue
            while not self._stop.is_set() and cycle_offset_ns(k + 1, rate) <= due_offset:
                k += 1
                out = self._safe_cycle(k, base, rate)
                self._publish(out, t_start + cycle_offset_ns(k, rate))
                stats.cycle(time.monotonic(), 1.0 / rate)
                if k % max(1, round(rate)) == 0:
                    self._publish_diagnostics(out, t_start + cycle_offset_ns(k, rate), stats)

    def _wait(self, deadline_ns: int) -> None:
        if self._use_sim_time:
            self._clock_event.wait(0.1)
            self._clock_event.clear()
            return
        delay = (deadline_ns - time.monotonic_ns()) * 1e-9
        if delay > 0.0:
            self._stop.wait(delay)

    def _safe_cycle(self, k: int, base: int, rate: float) -> Output:
        """Cycle k; should the model fail on what it was sent, reset it and flag the cycle."""
        try:
            out = self._cycle(k, base, rate)
            if math.isfinite(out.speed_rad_s) and math.isfinite(out.angle_rad):
                return out
            reason = f'non-finite state (speed {out.speed_rad_s!r} rad/s)'
        except (ArithmeticError, ValueError) as exc:
            reason = f'{type(exc).__name__}: {exc}'
        self.get_logger().error(f'physics failed ({reason}); the wheel is reset',
                                throttle_duration_sec=1.0)
        self._wheel.reset()
        out = self._wheel.initial_output()
        return dataclasses.replace(out, faults=(*out.faults, PHYSICS_FAULT))

    def _cycle(self, k: int, base: int, rate: float) -> Output:
        """Advance cycle k: inputs at their physics step, config and reset at its end."""
        wheel = self._wheel
        n = wheel.config.steps_per_publish
        start = cycle_offset_ns(k - 1, rate)
        length = cycle_offset_ns(k, rate) - start
        inputs: list[tuple[int, Callable[[], None]]] = []
        for item in self._inbox.take_until(base + start + length):
            if item.kind in (_CONFIG, _RESET) or (inputs and inputs[-1][0] == n):
                step = n  # at the boundary, and everything after it, in order
            else:
                step = min(n, max(0, math.ceil((item.arrival_ns - base - start) * n / length)))
            inputs.append((step, functools.partial(self._apply_input, item)))
        return wheel.advance(n, inputs)

    def _apply_input(self, item: _Input) -> None:
        wheel = self._wheel
        if item.kind == _COMMAND:
            result = wheel.set_command(item.mode, item.value)
            if not result.accepted:
                self.get_logger().warn(f'cmd/{item.mode} refused: {result.reason}',
                                       throttle_duration_sec=1.0)
        elif item.kind == _BUS:
            if not wheel.set_bus_voltage(item.value):
                self.get_logger().warn(f'bus_voltage refused: {item.value!r} (a finite value '
                                       '>= 0.0 V)', throttle_duration_sec=1.0)
        elif item.kind == _ACCEL:
            if not wheel.set_body_acceleration(item.vector):
                self.get_logger().warn(f'{BODY_ACCEL_TOPIC} refused: {item.vector!r} (finite '
                                       'rad/s²)', throttle_duration_sec=1.0)
        elif item.kind == _CONFIG and item.config is not None:
            wheel.update_config(item.config)
        elif item.kind == _RESET:
            wheel.reset()

    def _publish(self, out: Output, stamp_ns: int) -> None:
        for topic, msg in self._messages.build(out, stamp_ns).items():
            self._pubs[topic].publish(msg)

    def _publish_diagnostics(self, out: Output, stamp_ns: int, stats: _Stats) -> None:
        rate_hz, worst_ms = stats.report(time.monotonic())
        status = diagnostic_status(out, self.get_fully_qualified_name(), self._hw_id(), extra=(
            ('achieved_rate_hz', f'{rate_hz:.3f}'),
            ('worst_period_error_ms', f'{worst_ms:.3f}'),
            ('publish_rate_hz', repr(self._config.publish_rate)),
            ('model', self._wheel.config.model),
        ))
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = time_from_ns(stamp_ns)
        self._diag_pub.publish(msg)


class _Stats:
    """Achieved rate and worst period error of the telemetry loop since the last report."""

    def __init__(self, now_s: float) -> None:
        self._t_report = now_s
        self._t_last = now_s
        self._count = 0
        self._worst_s = 0.0

    def cycle(self, now_s: float, period_s: float) -> None:
        """Record one published cycle at wall time now_s."""
        self._worst_s = max(self._worst_s, abs((now_s - self._t_last) - period_s))
        self._t_last = now_s
        self._count += 1

    def report(self, now_s: float) -> tuple[float, float]:
        """(achieved rate in Hz, worst period error in ms) since the last report; restart."""
        span = now_s - self._t_report
        rate = self._count / span if span > 0.0 else 0.0
        worst = self._worst_s * 1e3
        self._t_report, self._count, self._worst_s = now_s, 0, 0.0
        return rate, worst


def _one_line(text: str) -> str:
    """Collapse a message to one log line."""
    return ' '.join(text.split())


def _read_files(paths: Sequence[str], node_fqn: str) -> dict[str, Any]:
    """The node's values from the params files merged in order, each file checked by its name."""
    flat: dict[str, Any] = {}
    for path in paths:
        values = read_params_file(path, node_fqn=node_fqn)
        topic = values.pop(BODY_ACCEL_TOPIC, '')
        if not isinstance(topic, str):
            raise ParameterError(BODY_ACCEL_TOPIC, topic, "a topic name, or '' for none", path)
        config_from_flat(values, source=path)  # refuse a file by its own name
        flat.update(values)
    return flat


def _check_files(argv: Sequence[str], files: Sequence[str]) -> str | None:
    """Check the params files with the core before rcl reads them; the refusal, or None."""
    try:
        _read_files(files, node_name_from_args(argv, NODE_NAME))
    except (ParameterError, ParamsFileError) as err:
        return f'refusing to start: {err}'
    return None


def main(args: Sequence[str] | None = None) -> int:
    """Run one wheel node until SIGINT or SIGTERM; return the exit status (1: refused to start)."""
    argv = list(sys.argv if args is None else args)
    files = params_files_from_args(argv)
    logger = rclpy.logging.get_logger(NODE_NAME)
    refusal = _check_files(argv, files)
    if refusal is not None:
        logger.fatal(_one_line(refusal))
        return 1
    try:
        rclpy.init(args=argv)
    except KeyboardInterrupt:
        return 0
    except Exception as exc:  # noqa: BLE001 - rcl's errors have no common type; report in a line
        logger.fatal(_one_line(f'refusing to start: ROS refused the command line: {exc}'))
        return 1
    node: WheelNode | None = None
    status = 0
    try:
        node = WheelNode(files)
        node.start()
        rclpy.spin(node)
    except StartupError as err:
        logger.fatal(_one_line(f'refusing to start: {err}'))
        status = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.stop()
            status = 1 if node.failed else status
            node.destroy_node()
        rclpy.try_shutdown()
    return status


if __name__ == '__main__':
    sys.exit(main())
