"""Helpers for node tests: node processes, params files, an rclpy probe to talk to them."""

from __future__ import annotations

import atexit
import os
import signal
import subprocess
import sys
import threading
import time
import warnings
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import rclpy
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue, SetParametersResult
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from type_description_interfaces.srv import GetTypeDescription

from rw_ros.interface.names import readers_owner
from rw_ros.interface.telemetry import stamp_ns
from rw_ros.nodes.conversions import time_from_ns

# Message type support imports rosidl_generator_py, whose parser dependency (lark) imports the
# deprecated sre_parse and sre_constants: third-party DeprecationWarnings that setup.cfg's "error"
# filter would turn into a failure at the first message a test creates. Import it once here with
# just those ignored.
with warnings.catch_warnings():
    warnings.filterwarnings('ignore', r"module 'sre_\w+' is deprecated", DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

# test/conftest.py gives each session its own ROS domain; this is the fallback without it.
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

WAIT_S = 60.0
"""Upper bound of every wait: generous, since the test machines are shared and noisy (a passing
test never waits for it). At a load average of 16 on two cores a wheel_node took over 20 s to
print its start line."""
UNKNOWN_NODE = ('_NODE_NAME_UNKNOWN_', '_NODE_NAMESPACE_UNKNOWN_')
"""How rcl lists the name and namespace of an endpoint's node that it has not heard named yet."""

NODE_MODULE = 'rw_ros.nodes.wheel_node'
"""The node a NodeProcess runs unless told another (`module=`)."""
SPACECRAFT_MODULE = 'rw_ros.nodes.spacecraft_node'
CONTROLLER_MODULE = 'rw_ros.nodes.attitude_controller_node'


def params_text(values: dict[str, Any], section: str = '/**') -> str:
    """A ROS params YAML text with one section of dotted names (nested as ROS writes them)."""
    tree: dict[str, Any] = {}
    for name, value in values.items():
        node = tree
        *groups, key = name.split('.')
        for g in groups:
            node = node.setdefault(g, {})
        node[key] = value
    lines = [f'{section}:', '  ros__parameters:']

    def emit(d: dict[str, Any], indent: int) -> None:
        for k, v in d.items():
            if isinstance(v, dict):
                lines.append(' ' * indent + f'{k}:')
                emit(v, indent + 2)
            else:
                lines.append(' ' * indent + f'{k}: {_yaml(v)}')

    emit(tree, 4)
    return '\n'.join(lines) + '\n'


def _yaml(v: Any) -> str:
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, (list, tuple)):
        return '[' + ', '.join(_yaml(x) for x in v) + ']'
    if isinstance(v, float):
        return repr(v)
    return str(v)


def write_params(directory: Path, name: str, values: dict[str, Any] | str,
                 section: str = '/**') -> Path:
    """Write a params file (dotted names, or raw YAML text) and return its path."""
    path = directory / name
    path.write_text(values if isinstance(values, str) else params_text(values, section),
                    encoding='utf-8')
    return path


def record_command(out: Path, *args: str) -> list[str]:
    """The command line of ``rw-ros record --out OUT ARGS`` (run as a `WheelProcess`)."""
    return [sys.executable, '-m', 'rw_ros.cli', 'record', '--out', str(out), *args]


def exit_statuses(starts: dict[str, Callable[[], WheelProcess]],
                  parallel: int = 4) -> dict[str, tuple[int, str]]:
    """Run processes that end by themselves (a refused start), `parallel` at a time; the exit
    status and output of each. Two dozen node processes at once, each importing rclpy and
    scipy, took over a minute each on a loaded 2-core machine; a few at a time, each given
    4 WAIT_S (four test workers beside a CPU hog took over 60 s to start one: nothing here is
    timed, the wait only bounds a process that never ends)."""
    names = list(starts)
    results: dict[str, tuple[int, str]] = {}
    for first in range(0, len(names), parallel):
        procs = {name: starts[name]() for name in names[first:first + parallel]}
        try:
            for name, proc in procs.items():
                results[name] = (proc.wait(4 * WAIT_S), proc.output())
        finally:
            stop_processes(procs.values())
    return results


def stop_processes(procs: Iterable[WheelProcess]) -> dict[WheelProcess, int]:
    """Stop every process (none left running if one fails) and return their exit statuses.

    Every process is told first and waited for after, so that their teardowns overlap (one
    after another, a loop's five nodes took 6-7 s to stop on a loaded machine)."""
    procs = list(procs)
    for p in procs:
        p.signal(signal.SIGINT)
    return {p: p.stop() for p in procs}


class WheelProcess:
    """A node (wheel_node unless `module` names another) in its own process, its output in a
    file; always stop it (or use `with`).

    Whatever a test leaves running is stopped when the test session ends: a node left over
    would go on publishing in a domain ID that a later session may be given.
    """

    running: set[WheelProcess] = set()

    def __init__(self, ros_args: Sequence[str], log_path: Path,
                 command: Sequence[str] | None = None,
                 env: dict[str, str] | None = None, module: str = NODE_MODULE,
                 ros: bool = True) -> None:
        self.log_path = log_path
        self._log = open(log_path, 'wb')
        cmd = list(command) if command is not None else [sys.executable, '-m', module]
        # PYTHONFAULTHANDLER: a node that will not stop is sent SIGABRT, and its threads' stacks
        # land in the log for the failing test to show.
        env = dict(env or os.environ, PYTHONFAULTHANDLER='1')
        # ros=False: the arguments as they are; without ROS arguments, no --ros-args either.
        args = ['--ros-args', *ros_args] if ros and ros_args else list(ros_args)
        self.proc = subprocess.Popen([*cmd, *args], stdout=self._log,
                                     stderr=subprocess.STDOUT, env=env)
        self._signalled: set[int] = set()
        """The signals `signal` sent (`stop` sends its own only if not among them)."""
        WheelProcess.running.add(self)

    def __enter__(self) -> WheelProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def stop(self, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal the process, wait for it (kill after `timeout`), and return its exit status."""
        WheelProcess.running.discard(self)
        if self.proc.poll() is None:
            if sig not in self._signalled:  # one request to stop: a second is no news
                self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.send_signal(signal.SIGABRT)  # the stacks, then the end
                try:
                    self.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait(5.0)
        self._log.close()
        return self.proc.returncode

    def wait(self, timeout: float = WAIT_S) -> int:
        """Wait for the process to end by itself; after `timeout`, abort it and raise."""
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.stop(signal.SIGABRT, timeout=5.0)  # the stacks into the log, then the end
            raise

    def signal(self, sig: int) -> None:
        """Send a signal, leaving the process to end by itself."""
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            self._signalled.add(sig)

    def catches(self, sig: int) -> bool:
        """Whether the process has a handler installed for `sig` (from /proc/PID/status)."""
        try:
            status = Path(f'/proc/{self.proc.pid}/status').read_text(encoding='ascii')
        except OSError:
            return False
        for line in status.splitlines():
            if line.startswith('SigCgt:'):
                return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
        return False

    def output(self) -> str:
        """Everything the process wrote so far."""
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text(encoding='utf-8', errors='replace')


NodeProcess = WheelProcess
"""The same class, for tests of any node (pass `module=`)."""


class Collector:
    """Messages of one topic, as they arrive."""

    def __init__(self) -> None:
        self.msgs: list[Any] = []
        self._lock = threading.Lock()
        self.subscription: Any = None
        """The probe's subscription that fills it (set by `Probe.collect`)."""

    def matched(self, publishers: int = 1) -> bool:
        """Whether the subscription has matched at least `publishers` publishers (its side)."""
        return self.subscription.get_publisher_count() >= publishers

    def __call__(self, msg: Any) -> None:
        with self._lock:
            self.msgs.append(msg)

    def snapshot(self) -> list[Any]:
        """A copy of the messages so far."""
        with self._lock:
            return list(self.msgs)

    def clear(self) -> None:
        """Forget the messages so far."""
        with self._lock:
            self.msgs.clear()

    def last(self) -> Any:
        """The newest message, or None."""
        with self._lock:
            return self.msgs[-1] if self.msgs else None


class Probe:
    """An rclpy node of the test process in its own context, spun in a background thread."""

    def __init__(self, name: str = 'probe') -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._pubs: dict[tuple[str, bool], Any] = {}
        self._clients: dict[tuple[Any, str], Any] = {}
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except (ExternalShutdownException, Exception):  # noqa: BLE001 - ends with the context
            pass

    def close(self) -> None:
        """Shut the context down and stop spinning."""
        self.context.try_shutdown()
        self._thread.join(5.0)
        self.node.destroy_node()

    def collect(self, topic: str, msg_type: Any, depth: int = 2000,
                reliable: bool = True) -> Collector:
        """Subscribe to `topic` and return the collector of its messages."""
        collector = Collector()
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable
                         else ReliabilityPolicy.BEST_EFFORT)
        collector.subscription = self.node.create_subscription(msg_type, topic, collector, qos)
        return collector

    def publisher(self, topic: str, msg_type: Any = Float64, reliable: bool = True) -> Any:
        """A publisher on `topic` (made once per topic and reliability)."""
        key = (topic, reliable)
        if key not in self._pubs:
            qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE if reliable
                             else ReliabilityPolicy.BEST_EFFORT)
            self._pubs[key] = self.node.create_publisher(msg_type, topic, qos)
        return self._pubs[key]

    def send(self, topic: str, value: float, reliable: bool = True) -> None:
        """Publish one Float64 on `topic` once a subscriber is matched."""
        fresh = (topic, reliable) not in self._pubs
        pub = self.publisher(topic, Float64, reliable)
        assert wait_for(lambda: pub.get_subscription_count() > 0), f'nobody subscribes {topic}'
        if fresh:  # matched here is not yet matched there: the first sample could be lost
            self.handshake(pub)
        pub.publish(Float64(data=float(value)))

    def handshake(self, pub: Any, subscribers: int = 1) -> None:
        """Return once every node subscribed to `pub`'s topic (at least `subscribers` of them)
        has matched `pub` on its own side, so that the next sample reaches each of them.

        A publisher's match count is this side's view only: the node may not have matched it
        yet and would drop a sample (the nodes take commands best effort). See `known_to`.
        """
        topic = pub.topic_name
        assert wait_for(lambda: pub.get_subscription_count() >= subscribers), \
            f'{topic}: {pub.get_subscription_count()} of {subscribers} subscribers matched'
        me = (self.node.get_name(), self.node.get_namespace())

        def named() -> set[tuple[str, str]] | None:
            # An endpoint is discovered before its node's name (which comes on the graph's own
            # topic), and is listed meanwhile as _NODE_NAME_UNKNOWN_: wait for the names.
            nodes = {(e.node_name, e.node_namespace)
                     for e in self.node.get_subscriptions_info_by_topic(topic)} - {me}
            unknown = any(n in UNKNOWN_NODE or ns.strip('/') in UNKNOWN_NODE for n, ns in nodes)
            return None if unknown else nodes

        assert wait_for(lambda: named() is not None), \
            f'{topic}: subscribers without a node name yet'
        for name, namespace in sorted(named() or ()):
            # a node's hidden readers share its process's participant: it answers for them
            self.known_to(f'{namespace.rstrip("/")}/{readers_owner(name) or name}')

    def known_to(self, node_fqn: str) -> None:
        """Return once the node has matched every publisher and subscription this probe made
        before the call: its next samples reach them, and it hears theirs.

        A client made now calls the node's `~/get_type_description` service (every rclpy node
        has it). The node hears the request only once it has matched the client's request
        writer, and the response reaches the probe only once it has matched the client's
        response reader; this participant announced both after every earlier endpoint of its
        kind, in ordered (reliable) discovery streams, so the node had matched those first.
        """
        client = self.node.create_client(GetTypeDescription, f'{node_fqn}/get_type_description')
        try:
            assert client.wait_for_service(timeout_sec=WAIT_S), f'{node_fqn}: no service'
            for _ in range(3):  # a response lost to discovery (see `call`) is asked again
                future = client.call_async(GetTypeDescription.Request(
                    type_name='std_msgs/msg/Float64', include_type_sources=False))
                if wait_for(future.done, WAIT_S / 4):
                    return
                client.remove_pending_request(future)
            raise AssertionError(f'{node_fqn}/get_type_description: no response')
        finally:
            self.node.destroy_client(client)

    def call(self, srv_type: Any, name: str, request: Any) -> Any:
        """Call a service and return its response; a request lost to discovery is sent again.

        DDS can report a service available before the server has matched the client's response
        reader, and a response sent then is lost (a known, rare DDS behaviour). The calls the
        tests make (parameters, reset) are idempotent, so a call unanswered for a while is
        repeated. Clients are kept, so each is discovered once.
        """
        client = self._clients.get((srv_type, name))
        if client is None:
            client = self._clients[(srv_type, name)] = self.node.create_client(srv_type, name)
        assert client.wait_for_service(timeout_sec=WAIT_S), f'no service {name}'
        for _ in range(3):
            future = client.call_async(request)
            if wait_for(future.done, WAIT_S / 4):
                return future.result()
            client.remove_pending_request(future)
        raise AssertionError(f'no response from {name}')

    def reset(self, node_fqn: str) -> Trigger.Response:
        """Call `<node>/reset`."""
        return self.call(Trigger, f'{node_fqn}/reset', Trigger.Request())

    def clear_faults(self, node_fqn: str) -> Trigger.Response:
        """Call `<node>/clear_faults`."""
        return self.call(Trigger, f'{node_fqn}/clear_faults', Trigger.Request())

    def get_parameters(self, node_fqn: str, names: Sequence[str]) -> list[Any]:
        """The values of parameters through the standard service (ParameterValue messages)."""
        resp = self.call(GetParameters, f'{node_fqn}/get_parameters',
                         GetParameters.Request(names=list(names)))
        return list(resp.values)

    def set_parameters(self, node_fqn: str, values: dict[str, Any],
                       atomically: bool = False) -> list[SetParametersResult]:
        """Set parameters through the standard services; the result per parameter (or one)."""
        params = [ParameterMsg(name=k, value=parameter_value(v)) for k, v in values.items()]
        if atomically:
            resp = self.call(SetParametersAtomically, f'{node_fqn}/set_parameters_atomically',
                             SetParametersAtomically.Request(parameters=params))
            return [resp.result]
        resp = self.call(SetParameters, f'{node_fqn}/set_parameters',
                         SetParameters.Request(parameters=params))
        return list(resp.results)


class HeldClock:
    """A `/clock` the test owns, for nodes on `use_sim_time`: they do nothing until it ticks.

    A test that needs a node's first messages starts the node on this clock, waits until its own
    subscriptions have matched (`Collector.matched`) and the node hears the clock
    (`subscribers`), and only then lets time begin; nothing depends on how fast discovery is.
    The nodes subscribe to `/clock` best effort, so one tick can be lost: `hold` repeats the
    current time until a condition holds, and a node catches up on every cycle a later tick
    makes due.
    """

    def __init__(self, probe: Probe, start_ns: int = 1_000 * 1_000_000_000,
                 period_ns: int = 10_000_000) -> None:
        self.publisher = probe.publisher('/clock', Clock, reliable=False)
        self.now_ns = start_ns
        """The time last published (or to be published first), ns."""
        self.period_ns = period_ns
        """The step of `advance` and `run`, ns."""
        self._lock = threading.Lock()
        self._running: threading.Event | None = None
        self._thread: threading.Thread | None = None

    def subscribers(self) -> int:
        """How many `/clock` subscriptions this clock's publisher has matched."""
        return self.publisher.get_subscription_count()

    def publish(self, t_ns: int | None = None) -> None:
        """Publish `t_ns` (it becomes the current time), or the current time again."""
        with self._lock:
            if t_ns is not None:
                self.now_ns = t_ns
            self.publisher.publish(Clock(clock=time_from_ns(self.now_ns)))

    def hold(self, predicate: Callable[[], Any], timeout: float = WAIT_S) -> Any:
        """Publish the current time every 50 ms until `predicate` is truthy (its value) or
        `timeout` passes (None): time stands still, and a lost tick is sent again."""
        return wait_for(lambda: (self.publish(), predicate())[1], timeout, interval=0.05)

    def advance(self, seconds: float, pace: float = 1.0) -> None:
        """Tick `seconds` of model time forward in `period_ns` steps, tick k no sooner than
        k periods / pace of wall time after the call (pace 1.0: never faster than real time)."""
        t0, wall0 = self.now_ns, time.monotonic()
        for k in range(1, round(seconds * 1e9 / self.period_ns) + 1):
            delay = wall0 + k * self.period_ns * 1e-9 / pace - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)  # the pace of the clock, not a wait for something to happen
            self.publish(t0 + k * self.period_ns)

    def run(self, pace: float = 1.0) -> None:
        """Let time go on by itself at `pace` (in a thread) until `stop`; again: no-op."""
        if self._thread is not None:
            return
        self._running = running = threading.Event()
        running.set()

        def tick() -> None:
            wall0, t0, k = time.monotonic(), self.now_ns, 0
            while running.is_set():
                k += 1
                delay = wall0 + k * self.period_ns * 1e-9 / pace - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                self.publish(t0 + k * self.period_ns)
        self._thread = threading.Thread(target=tick, name='held_clock', daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the time that `run` lets go on (it stands at the last tick)."""
        if self._thread is not None and self._running is not None:
            self._running.clear()
            self._thread.join(5.0)
            self._thread = None


def parameter_value(v: Any) -> ParameterValue:
    """A ParameterValue message of a Python value."""
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                          double_array_value=[float(x) for x in v])


def wait_for(predicate: Callable[[], Any], timeout: float = WAIT_S,
             interval: float = 0.02) -> Any:
    """Poll `predicate` until it is truthy (return its value) or `timeout` passes (None)."""
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            return None
        time.sleep(interval)


def start_wheel(directory: Path, ns: str, values: dict[str, Any]) -> WheelProcess:
    """A wheel_node in namespace ns with the given parameters (file and log in directory)."""
    params = write_params(directory, f'{ns.strip("/")}.yaml', values)
    return WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                        directory / f'{ns.strip("/")}.log')


def status_values(msg: Any) -> dict[str, str]:
    """The key/value pairs of a `status` DiagnosticArray's one status."""
    assert len(msg.status) == 1
    return {kv.key: kv.value for kv in msg.status[0].values}


def statuses(collector: Collector, since: int = 0) -> list[dict[str, str]]:
    """Every status message so far (from index `since`; -1: the last) as a dict, with
    `stamp_ns` added. A poll passes `since`: converting every message at each poll of a long
    run starves the probe's spin thread on a busy machine, and its messages arrive late."""
    out = []
    for msg in collector.snapshot()[since:]:
        values = status_values(msg)
        values['stamp_ns'] = str(stamp_ns(msg))
        out.append(values)
    return out


def first_after(items: Iterable[Any], predicate: Callable[[Any], bool]) -> Any:
    """The first item satisfying predicate, or None."""
    return next((x for x in items if predicate(x)), None)


atexit.register(lambda: stop_processes(WheelProcess.running))
