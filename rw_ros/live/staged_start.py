"""One start rule for a recorded loop: `rw-ros launch FILE --record DIR` and `make demo`.

Every node publishes its first period once (the wheels on the first `/clock`, the controller
on the first `imu`), and `rw-ros record` subscribes only to topics it has seen a publisher of.
So a recorded loop starts in stages, and the bag's first `/imu` is model time 0 with every
period of every fixed-rate topic after it:

1. the recorder, the wheels and the controller (on the paced clock they wait for `/clock`);
2. once the recorder has subscribed to every topic of theirs in the plan (it prints
   `+ TOPIC [TYPE]` for each), the spacecraft, its clock held at the start (`-p
   clock.speed:=HELD_SPEED`): it republishes its first state while held;
3. once the recorder has subscribed to the spacecraft's topics too, the clock is released:
   clock.speed set to the speed asked for (the file's, or the demo's 0.0) through the
   spacecraft's parameter service.

On the wall clock (clock.publish false) there is no clock to hold: the recorder starts first
and the nodes once it is on the graph, but it subscribes to a topic only once that topic's
publisher is discovered, so the first messages of a topic can be missing (doc/closed_loop.md);
the paced clock is the way to record from the first period.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import IO, Any

from rw_ros.interface.closed_loop import CLOCK_TOPIC, CONTROLLER_TELEMETRY, SPACECRAFT_TELEMETRY
from rw_ros.interface.names import (
    CONTROLLER_NODE,
    LAUNCHER_NODE,
    RECORDER_NODE,
    SPACECRAFT_NODE,
    WHEEL_NODE,
    command_topic,
    fqn,
    status_topic,
)
from rw_ros.interface.telemetry import CLOCK_QOS, WHEEL_TELEMETRY
from rw_ros.live.launch_runner import STOP_GRACE_S, Launch, NodeLaunch, NodeProcess

HELD_SPEED = 1e-9
"""clock.speed the spacecraft starts with: held at its first period until released."""
STAGE_WAIT_S = 120.0
"""Longest wall time a stage waits for the recorder's subscriptions."""
MATCH_S = 0.5
"""Wall time left after the recorder subscribed for the publishers to match it."""
RECORDER_LABEL = 'rw-ros record'
RECORDER_LOG = f'{RECORDER_NODE}.log'

_ADDED = re.compile(r'^\+ (\S+) \[')


def recorder_command(bag_dir: Path, use_sim_time: bool) -> list[str]:
    """`rw-ros record --out BAG [--use-sim-time]` from this Python environment."""
    return [sys.executable, '-m', 'rw_ros.cli', 'record', '--out', str(bag_dir),
            *(['--use-sim-time'] if use_sim_time else [])]


def plan_topics(nodes: Sequence[NodeLaunch], command_mode: str) -> tuple[set[str], set[str]]:
    """(the topics of the wheels and the controller, every topic of the plan) to be recorded
    before the clock is released; `command_mode` is the controller's (cmd/<mode>)."""
    wheels = [n.namespace for n in nodes if n.executable == WHEEL_NODE]
    first = {f'{ns}/{t}' for ns in wheels for t in WHEEL_TELEMETRY}
    for n in nodes:
        if n.executable == CONTROLLER_NODE:
            first |= {f'{ns}/{command_topic(command_mode)}' for ns in wheels}
            first |= {f'/{t}' for t in CONTROLLER_TELEMETRY} | {status_topic(n.fqn)}
    every = first | {f'/{t}' for t in SPACECRAFT_TELEMETRY}  # /accel too, from the one table
    every |= {status_topic(n.fqn) for n in nodes if n.executable == SPACECRAFT_NODE}
    if any(n.use_sim_time for n in nodes):
        every.add(CLOCK_TOPIC)
    return first, every


class RecorderProcess(NodeProcess):
    """`rw-ros record` with its output read line by line: to a log file or a terminal, and the
    topics it has subscribed to (its `+ TOPIC [TYPE]` lines) kept."""

    def __init__(self, command: Sequence[str], sink: IO[str] | None) -> None:
        super().__init__(RECORDER_LABEL, command, subprocess.PIPE)
        self._sink = sink
        self._topics: set[str] = set()
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, name='recorder_output', daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for raw in self.proc.stdout:
            line = raw.decode('utf-8', errors='replace')
            match = _ADDED.match(line)
            if match:
                with self._lock:
                    self._topics.add(match.group(1))
            if self._sink is not None:
                self._sink.write(line)
                self._sink.flush()

    def topics(self) -> set[str]:
        """The topics subscribed to so far."""
        with self._lock:
            return set(self._topics)

    def finish(self, deadline: float) -> int:
        """As NodeProcess.finish, then the rest of its output read."""
        status = super().finish(deadline)
        self._reader.join(5.0)
        if self.proc.stdout is not None:
            self.proc.stdout.close()
        return status


class ClockHelper:
    """A small rclpy node of the launcher: follows `/clock` and releases the held clock."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from rw_ros.nodes.conversions import qos_profile

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(LAUNCHER_NODE, context=self.context)
        self.clock_ns = 0

        def on_clock(msg: Any) -> None:
            self.clock_ns = max(self.clock_ns, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
        self.node.create_subscription(Clock, CLOCK_TOPIC, on_clock, qos_profile(CLOCK_QOS))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - ends with the context
            pass

    def set_clock_speed(self, speed: float, stop: Callable[[], bool] = lambda: False) -> bool:
        """Set spacecraft_node's clock.speed (the standard parameter service); accepted?"""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        client = self.node.create_client(SetParameters,
                                         f'{fqn("/", SPACECRAFT_NODE)}/set_parameters')
        deadline = time.monotonic() + 30.0
        while not client.wait_for_service(timeout_sec=0.1):
            if stop() or time.monotonic() > deadline:
                return False
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=speed)
        request = SetParameters.Request(parameters=[Parameter(name='clock.speed', value=value)])
        for _ in range(3):  # a response lost to discovery: the request is idempotent
            future = client.call_async(request)
            deadline = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < deadline and not stop():
                time.sleep(0.05)
            if future.done():
                return bool(future.result().results[0].successful)
            client.remove_pending_request(future)
        return False

    def close(self) -> None:
        """Stop listening: the spinning thread first (shutting the context down under a waiting
        executor can deadlock in rclpy's logging shutdown), then the node and the context."""
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


class StagedStart:
    """A recorded loop started in stages (see the module); as `Launch` for `launch_runner.run`:
    `start`, `ended`, `stop`, `failures`. `clock_ns()` is the latest `/clock` heard."""

    def __init__(self, nodes: Sequence[NodeLaunch], bag_dir: Path, release_speed: float,
                 command_mode: str = 'torque', log_dir: Path | None = None,
                 echo: IO[str] | None = sys.stderr,
                 extra: Sequence[tuple[str, list[str]]] = ()) -> None:
        self.paced = any(n.use_sim_time for n in nodes)
        self.release_speed = release_speed
        self.first_topics, self.all_topics = plan_topics(nodes, command_mode)
        hold = ('clock.speed', repr(HELD_SPEED))
        self.first = Launch([n for n in nodes if n.executable != SPACECRAFT_NODE], extra,
                            log_dir=log_dir, echo=echo)
        self.last = Launch([replace(n, overrides=(*n.overrides, hold)) if self.paced else n
                            for n in nodes if n.executable == SPACECRAFT_NODE],
                           log_dir=log_dir, echo=echo)
        self.echo = echo
        self._bag_dir = bag_dir
        self._log_dir = log_dir
        self._log: IO[str] | None = None
        self.recorder: RecorderProcess | None = None
        self.helper: ClockHelper | None = None
        self._fatal = False

    def say(self, text: str) -> None:
        self.first.say(text)

    def clock_ns(self) -> int:
        """The latest /clock the launcher heard, ns (0 before the first)."""
        return self.helper.clock_ns if self.helper is not None else 0

    def start(self, stop: Callable[[], bool] = lambda: False) -> str | None:
        """Start in stages; None once the clock is released (or, on the wall clock, every node
        started), else what went wrong (a process ended, a stage timed out, a stop request)."""
        sink: IO[str] | None = self.echo
        if self._log_dir is not None:
            self._log_dir.mkdir(parents=True, exist_ok=True)
            self._log = sink = open(self._log_dir / RECORDER_LOG, 'w', encoding='utf-8')
        self.recorder = RecorderProcess(recorder_command(self._bag_dir, self.paced), sink)
        self.say(f'started {RECORDER_LABEL} (pid {self.recorder.pid})')
        if not self.paced:  # nothing to hold: the recorder on the graph, then every node
            self.helper = ClockHelper()
            why = self._wait('the recorder to start', lambda: RECORDER_NODE in
                             self.helper.node.get_node_names(), stop)
            self._restart_helper_around(self.first.start, self.last.start)
            return why
        self.first.start()
        self.helper = ClockHelper()  # after the forks: no thread of it while they happen
        late = self._wait('the recorder to subscribe to the wheels and the controller',
                          lambda: self.first_topics <= self.recorder.topics(), stop)
        if late and self._fatal:
            return late
        self._restart_helper_around(self.last.start)
        why = self._wait("the recorder to subscribe to the spacecraft's topics",
                         lambda: self.all_topics <= self.recorder.topics(), stop)
        if why and self._fatal:
            return why
        time.sleep(MATCH_S)  # subscribed there is not yet matched at the publisher
        # a stage that timed out (a topic never came) still releases the clock, and says so
        if not self.helper.set_clock_speed(self.release_speed, stop):
            return f'{SPACECRAFT_NODE} did not accept clock.speed {self.release_speed:g}'
        self.say(f'clock released (clock.speed {self.release_speed:g}): the recorder has '
                  f'subscribed to {len(self.all_topics & self.recorder.topics())} of the '
                  f'{len(self.all_topics)} topics of the plan')
        return late or why

    def _restart_helper_around(self, *starts: Callable[[], None]) -> None:
        """Fork with no thread of the helper running (rclpy holds locks a child inherits)."""
        if self.helper is not None:
            self.helper.close()
        for start in starts:
            start()
        self.helper = ClockHelper()

    def _wait(self, what: str, done: Callable[[], bool], stop: Callable[[], bool]) -> str | None:
        """None once done(); else why not, `_fatal` telling whether the start cannot go on."""
        deadline = time.monotonic() + STAGE_WAIT_S
        while not done():
            ended = [p.label for p in self.ended()]
            self._fatal = bool(ended or stop())
            if self._fatal or time.monotonic() > deadline:
                why = (f'{", ".join(ended)} ended' if ended else 'stopped' if stop()
                       else f'not within {STAGE_WAIT_S:g} s')
                return f'waiting for {what}: {why}'
            time.sleep(0.05)
        return None

    @property
    def processes(self) -> list[NodeProcess]:
        """Every process started so far, the recorder first."""
        head = [self.recorder] if self.recorder is not None else []
        return head + self.first.processes + self.last.processes

    def ended(self) -> list[NodeProcess]:
        """The processes that have ended by themselves."""
        return [p for p in self.processes if p.proc.poll() is not None]

    def stop(self, sig: int = signal.SIGINT, grace_s: float = STOP_GRACE_S) -> dict[str, int]:
        """Stop the nodes, then the recorder (it writes what it has received and closes)."""
        if self.helper is not None:
            self.helper.close()
            self.helper = None
        statuses = self.last.stop(sig, grace_s)
        statuses.update(self.first.stop(sig, grace_s))
        if self.recorder is not None:
            self.recorder.signal(sig)
            statuses[RECORDER_LABEL] = self.recorder.finish(time.monotonic() + grace_s)
        if self._log is not None:
            self._log.close()
        return statuses

    def failures(self, statuses: dict[str, int]) -> list[str]:
        """What failed, one phrase each (as Launch.failures)."""
        out = self.last.failures(statuses) + self.first.failures(statuses)
        rec = self.recorder
        if rec is not None and rec.killed:
            out.append(f'{RECORDER_LABEL} did not stop in time and was killed')
        elif rec is not None and statuses.get(RECORDER_LABEL, 0) != 0:
            out.append(f'{RECORDER_LABEL} exited with status {statuses[RECORDER_LABEL]}')
        return out
