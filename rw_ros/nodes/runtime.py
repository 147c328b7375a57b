"""The runtime every rw_ros node shares: start-up checks, declaration, refusals, clean stops.

A node module's `main` is `run_node(name, table, factory, args)`. Before ROS starts, every
params file and every `-p name:=value` of the command line is read and checked with the core's
parameter table, so that a bad value ends the start in one FATAL line that names the parameter,
the value, the rule and where the value came from. SIGINT and SIGTERM only ask for a stop
(`rw_ros.nodes.stopping`): the spin loop notices within a tenth of a second and the node is torn
down in order, exit status 0, at any moment from the node module's import on.

Hostile input is refused, counted and reported without slowing the loop that refused it:
`RefusalCounter` counts in O(1) on any thread and logs one summary line a second from the
executor. A `/clock` that is invalid, jumps back or leaps forward is handled by `SimClock`.
"""

from __future__ import annotations

import math
import os
import sys
import tempfile
import textwrap
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol

import rclpy
import rclpy.logging
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from rw_ros.interface.names import ROS_OWN_TOPICS, logger_name
from rw_ros.model.tables import read_node_params
from rw_ros.nodes import stopping
from rw_ros.nodes.params import (
    as_declared_kind,
    declare_from_specs,
    node_name_from_args,
    overrides_from_args,
    params_files_from_args,
    rcl_arguments,
    to_python,
)
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.loader import ROS_OWN_KEYS, ROS_OWN_PREFIXES, parse_value

__all__ = ['CLOCK_JUMP_LIMIT_NS', 'CLOCK_WAIT_WARN_S', 'EXECUTOR_ENV', 'MAX_STAMP_NS',
           'QUIET_PUBLISHER',
           'QUIET_SUBSCRIPTION', 'SWITCH_INTERVAL_S', 'ParameterChanges', 'RefusalCounter',
           'SimClock', 'StartupError', 'Table', 'clock_refusal', 'declare_config', 'read_files',
           'ManagedNode', 'make_executor', 'read_start_values', 'run_node', 'start_line',
           'usage', 'warn_while_no_clock']

SPIN_POLL_S = 0.1
"""Longest the executor waits before looking for a stop request."""

FLUSH_LIMIT_S = 1.0
"""Longest a stopping node waits for its reliable readers to acknowledge its last messages."""

EXECUTOR_ENV = 'RW_ROS_EXECUTOR'
"""Environment variable choosing a node's executor: `events` (the default) or `single`."""

CLOCK_WAIT_WARN_S = 3.0
"""How often a node on use_sim_time that has no /clock yet says that it waits for one, s."""

SWITCH_INTERVAL_S = 2e-4
"""Python's GIL switch interval in a node (default 5 ms): a busy executor thread (a service or
parameter flood) then holds up a physics loop due now by at most this, not by 5 ms."""

CLOCK_JUMP_LIMIT_NS = 10 * 1_000_000_000
"""A `/clock` leaping forward by more than this is a discontinuity: skipped, not replayed."""

MAX_STAMP_NS = (2**31 - 1) * 1_000_000_000 + 999_999_999
"""The last time a builtin_interfaces/Time (int32 seconds) can carry."""

# rclpy gives every publisher and subscription two QoS-event handlers by default (warnings of
# an incompatible QoS and of an incompatible type), and its executor rebuilds every handler on
# each wake-up: ~4 µs each per wake-up here (an empty spin_once of a node with 18 endpoints,
# 260 µs with them, 110 µs without; benchmarks/CPU_PROFILE.md). The loop's nodes wake on every
# message they receive, about a thousand a second for the controller. So publishers, and the
# subscriptions to topics only rw_ros's own nodes publish, go without them; the subscribing
# side of a publisher still warns of an incompatible QoS, and the subscriptions that take a
# user's input (commands, bus voltage, /clock, accel, target attitude, external torque) keep
# rclpy's defaults.
QUIET_PUBLISHER = PublisherEventCallbacks(use_default_callbacks=False)
"""`event_callbacks` of a publisher: no QoS-event handlers (see above)."""

QUIET_SUBSCRIPTION = SubscriptionEventCallbacks(use_default_callbacks=False)
"""`event_callbacks` of a subscription to rw_ros's own telemetry: no QoS-event handlers."""


class StartupError(Exception):
    """The node refuses to start; the message names the parameter, the value and the rule."""


class Table(Protocol):
    """What the runtime needs of a core parameter table (`rw_ros.params.specs.ParamTable`)."""

    specs: Mapping[str, Any]  # dotted name -> ParamInfo(name, default, spec)

    def from_flat(self, values: Mapping[str, Any], source: str = '', base: Any = None,
                  start: bool = True, origin: Callable[[str], str] | None = None) -> Any: ...

    def to_flat(self, config: Any) -> dict[str, Any]: ...

    def replace(self, config: Any, changes: Mapping[str, Any],
                source: str = 'runtime change') -> Any: ...


class ManagedNode(Protocol):
    """What the runtime needs of a node besides its being an rclpy `Node`: every rw_ros node
    class implements it (`WheelNode`, `SpacecraftNode`, `AttitudeControllerNode`)."""

    refusals: RefusalCounter
    """The node's refused inputs; the runtime reports them once a second and counts a failed
    callback in them."""

    def start(self) -> None:
        """Start what runs beside the executor (a physics thread), once the node is spun."""

    def stop(self) -> None:
        """Stop it again, before the node is destroyed (also after a failed start)."""

    @property
    def failed(self) -> bool:
        """Whether the node ended on an error (exit status 1)."""


NodeFactory = Callable[[list[str], dict[str, Any]], ManagedNode]
"""`factory(params_files, flat_values) -> node`: an rclpy `Node` that is a `ManagedNode`."""


# ---------------------------------------------------------------------------------- start-up
def _interface_doc() -> str:
    """Where the interface document is here: the installed share/rw_ros/doc, else the sources'."""
    from rw_ros.resources import share_location

    try:
        doc = share_location().path / 'doc' / 'interface.md'
    except FileNotFoundError:
        doc = None
    return str(doc) if doc is not None and doc.is_file() else 'doc/interface.md in the sources'


def usage(name: str, table: Table, topics: Sequence[str] = ()) -> str:
    """The `--help` text: the command line, the node's topics (`topics`, one line each) and every
    parameter with its default and rule."""
    lines = [f'usage: {name} [--ros-args [--params-file FILE]... [-p NAME:=VALUE]...',
             '                 [-r __ns:=/NAMESPACE] [-r __node:=NAME]]', '']
    if topics:
        lines += [f'{name}: topics (relative ones in the node\'s namespace)',
                  *(wrapped for line in topics
                    for wrapped in textwrap.wrap(line, 99, initial_indent='  ',
                                                 subsequent_indent=' ' * 14)), '']
    lines += [f'Topics, units and the parameters below: {_interface_doc()}', '',
              f'{name}: parameters (default; allowed; "runtime" if changeable while running)']
    for pname, info in table.specs.items():
        spec = info.spec
        runtime = '; runtime' if spec.runtime else ''
        default = 'required' if spec.required else repr(info.default)
        lines.append(f'  {pname} = {default}; {spec.allowed()}{runtime}')
        lines.append(f'      {spec.description}')
    return '\n'.join(lines) + '\n'


def _wants_help(argv: Sequence[str]) -> bool:
    """Whether `-h` or `--help` is among the program's own arguments (outside --ros-args)."""
    in_ros = False
    for arg in argv[1:]:
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif not in_ros and arg in ('-h', '--help'):
            return True
    return False


def read_start_values(argv: Sequence[str], name: str, table: Table) -> tuple[list[str],
                                                                             dict[str, Any]]:
    """(params files, the node's flat values): files in order, then `-p` overrides over them.

    Each file is checked on its own and refused by its name; the overrides are checked over the
    files' values and refused as `-p`. Raises ParameterError or ParamsFileError.
    """
    files = params_files_from_args(argv)
    fqn = node_name_from_args(argv, name)
    flat = read_files(table, files, fqn)
    base = table.from_flat(flat, source=', '.join(files)) if files else None
    overrides = {key: parse_value(text, source=f'-p {key}:={text}')
                 for key, text in overrides_from_args(argv, fqn)}
    for key in [k for k in overrides if k in ROS_OWN_KEYS or k.startswith(ROS_OWN_PREFIXES)]:
        value = overrides.pop(key)  # ROS's own: rclpy checks them, but a bool must be a bool
        if key == 'use_sim_time' and not isinstance(value, bool):
            raise ParameterError(key, value, 'true or false', '-p')
    if overrides:  # a rule refusing a value the -p did not give names where that one came from
        given = f'from {", ".join(files)}'
        table.from_flat(overrides, source='-p', base=base,
                        origin=lambda n: given if n in flat else 'the default')
        flat.update(overrides)
    return files, flat


def read_files(table: Table, paths: Sequence[str], node_fqn: str) -> dict[str, Any]:
    """The node's values from the params files merged in order, each file checked by its name."""
    flat: dict[str, Any] = {}
    for path in paths:
        values = read_node_params(path, node_fqn, table)
        table.from_flat(values, source=path)  # refuse a file by its own name
        flat.update(values)
    return flat


def _one_line(text: str) -> str:
    """Collapse a message to one log line."""
    return ' '.join(str(text).split())


def run_node(name: str, table: Table, node_factory: NodeFactory,
             args: Sequence[str] | None = None, topics: Sequence[str] = ()) -> int:
    """Run one node until SIGINT or SIGTERM; the exit status (0 stopped, 1 refused or failed).
    `topics`: the lines of `--help` that list the node's topics."""
    stopping.install()
    try:
        return _start_and_run(name, table, node_factory, args, topics)
    finally:
        stopping.ignore_from_now()  # the interpreter's finalization is not to be killed


def _start_and_run(name: str, table: Table, node_factory: NodeFactory,
                   args: Sequence[str] | None, topics: Sequence[str] = ()) -> int:
    """run_node once the stop handlers are in place."""
    argv = list(sys.argv if args is None else args)
    if _wants_help(argv):
        sys.stdout.write(usage(name, table, topics))
        return 0
    # the node's own logger name (`rw1.wheel_node`), as its lines once it exists read
    logger = rclpy.logging.get_logger(logger_name(node_name_from_args(argv, name)))
    try:
        files, flat = read_start_values(argv, name, table)
    except (ParameterError, ParamsFileError) as err:
        logger.fatal(_one_line(f'refusing to start: {err}'))
        return 1
    stopping.now_running()
    if stopping.requested():
        return 0
    stopping.start_watchdog()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        with tempfile.TemporaryDirectory(prefix='rw_ros_rcl_') as directory:
            rclpy.init(args=rcl_arguments(argv, directory),
                       signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - rcl's errors have no common type; report in a line
        logger.fatal(_one_line(f'refusing to start: ROS refused the command line: {exc}'))
        return 1
    try:
        return _run(name, node_factory, files, flat, logger)
    finally:
        rclpy.try_shutdown()


def _run(name: str, node_factory: NodeFactory, files: list[str], flat: dict[str, Any],
         logger: Any) -> int:
    """Create, start, spin and tear down the node; its exit status."""
    try:
        node = node_factory(files, flat)
    except (StartupError, ParameterError, ParamsFileError) as err:
        logger.fatal(_one_line(f'refusing to start: {err}'))
        return 1
    except Exception as exc:  # noqa: BLE001 - whatever rclpy refuses: one line, not a traceback
        logger.fatal(_one_line(f'refusing to start: {type(exc).__name__}: {exc}'))
        return 1
    ros_node: Any = node  # the same object as an rclpy Node
    executor = make_executor(ros_node)
    try:
        watch_duplicate_names(ros_node)
        warn_while_no_clock(ros_node)
        node.refusals.start_reporting(ros_node)
        node.start()
        spin_until_stopped(executor, ros_node.context, node.refusals)
    finally:
        node.stop()
        failed = node.failed
        executor.shutdown(timeout_sec=1.0)
        flush_publishers(ros_node)
        ros_node.destroy_node()
    return 1 if failed else 0


def flush_publishers(node: Node, limit_s: float = FLUSH_LIMIT_S) -> bool:
    """Wait (at most `limit_s` in all) until every reliable reader has acknowledged what the
    node's publishers sent; whether all had. A stopped node's last messages still in flight
    are otherwise lost with its writers (a recorder that runs behind missed the loop's last
    period when the loop ran fast under load)."""
    deadline = time.monotonic() + limit_s
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=round(left * 1e9))):
            return False
    return True


def make_executor(node: Node) -> Any:
    """The executor `node` spins on, the node added: rclpy's events executor, else (an rclpy
    without it, a node it cannot serve, or RW_ROS_EXECUTOR=single) SingleThreadedExecutor.

    The events executor (`rclpy.experimental`, Jazzy's rclpy 7.1 as Kilted's) waits in C++ and
    calls each callback straight from the middleware's event, where SingleThreadedExecutor
    rebuilds its wait set in Python (every timer, subscription and parameter service of the node)
    on each wake-up and runs each callback through a Task: the loop's spacecraft and controller
    wake about a thousand times a second (benchmarks/CPU_PROFILE.md, issue 23). It supports
    no guard conditions; no rw_ros node has one, and a node that has falls back.
    """
    if os.environ.get(EXECUTOR_ENV, 'events') != 'single' and not list(node.guards):
        try:
            from rclpy.experimental import EventsExecutor
        except ImportError:
            pass
        else:
            executor = EventsExecutor(context=node.context)
            executor.add_node(node)
            return executor
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    return executor


def spin_until_stopped(executor: Any, context: Any, refusals: RefusalCounter | None) -> None:
    """Spin until a stop request or the context's end; a callback that raises is counted.

    The events executor serves whatever comes for SPIN_POLL_S a call (until a future that never
    completes, fresh each call), SingleThreadedExecutor one callback; then the stop is looked at.
    """
    single = isinstance(executor, SingleThreadedExecutor)
    while not stopping.requested() and context.ok():
        try:
            if single:
                executor.spin_once(timeout_sec=SPIN_POLL_S)
            else:
                executor.spin_until_future_complete(Future(), timeout_sec=SPIN_POLL_S)
        except ExternalShutdownException:
            return
        except Exception as exc:  # noqa: BLE001 - hostile input must not end the node
            # e.g. rclpy's own /clock subscription raising on a negative time
            if not context.ok():
                return
            if refusals is None:
                rclpy.logging.get_logger('rw_ros').error(
                    _one_line(f'a callback failed: {type(exc).__name__}: {exc}'),
                    throttle_duration_sec=1.0)
            else:
                refusals.refuse('callback', f'{type(exc).__name__}: {exc}')


def watch_duplicate_names(node: Node, period_s: float = 1.0) -> Any:
    """Warn while another node has this node's fully qualified name (both nodes warn)."""
    me = (node.get_name(), node.get_namespace())
    seen = [1]

    def check() -> None:
        n = sum(1 for x in node.get_node_names_and_namespaces() if tuple(x) == me)
        if n > 1 and n != seen[0]:
            node.get_logger().warning(
                f'{n} nodes are named {node.get_fully_qualified_name()}: their topics, services '
                'and parameters mix; give each its own namespace (-r __ns:=/NAME)')
        seen[0] = n
    return node.create_timer(period_s, check, clock=Clock(clock_type=ClockType.STEADY_TIME))


def start_line(node: Node, summary: str, extra_in: Sequence[str] = ()) -> str:
    """The one INFO line a node logs at start: its namespace, `summary`, and its topics in and
    out as they resolved (ROS's own left out; `extra_in`: topics it reads by other readers), so
    that a launch log says it is up and where."""
    def topics(names: Any) -> str:
        return ', '.join(sorted(set(names) - set(ROS_OWN_TOPICS))) or 'none'
    return (f'started in namespace {node.get_namespace()}: {summary}; topics in: '
            f'{topics([*(e.topic_name for e in node.subscriptions), *extra_in])}; topics out: '
            f'{topics(e.topic_name for e in node.publishers)}')


def take_pending(sub: Any, raw: bool, limit: int | None = None) -> list[Any]:
    """What a subscription's reader holds, oldest first (messages, or their bytes if `raw`), at
    most `limit`, taken outside the executor. rclpy has no public call for it; its own
    `wait_for_message` takes so (`handle.take_message`), on Jazzy's rclpy 7.1 as on Kilted's."""
    taken: list[Any] = []
    handle = sub.handle
    with handle:
        while limit is None or len(taken) < limit:
            one = handle.take_message(sub.msg_type, raw)
            if one is None:
                break
            taken.append(one[0])
    return taken


def warn_while_no_clock(node: Node, period_s: float = CLOCK_WAIT_WARN_S) -> Any:
    """On use_sim_time, WARN every `period_s` (steady time) until the first `/clock` arrives."""
    if not node.get_parameter('use_sim_time').value:
        return None
    since = time.monotonic()
    timer: list[Any] = []

    def check() -> None:
        if node.get_clock().now().nanoseconds != 0:  # ROS time is 0 until a /clock arrives
            timer[0].cancel()
            return
        node.get_logger().warning(
            f'use_sim_time is true and no /clock has arrived in {time.monotonic() - since:.0f} '
            's: waiting for /clock (from spacecraft_node with clock.publish: true, or a '
            'simulator); nothing runs until it comes')
    timer.append(node.create_timer(period_s, check, clock=Clock(clock_type=ClockType.STEADY_TIME)))
    return timer[0]


def declare_config(node: Node, table: Table, flat: Mapping[str, Any], source: str,
                   checked: bool = True) -> Any:
    """Declare each spec once with its descriptor and the start value; the validated config.

    `checked`: `flat` is what `read_start_values` read and checked from the command line, and
    the node runs with exactly that (rcl's own merge of the same files and overrides is not
    used: with several files it lets a later file beat a `-p`). Otherwise rcl's values win.
    """
    start = table.from_flat(flat, source=source)
    declared = declare_from_specs(node, table.specs.values(), table.to_flat(start),
                                  ignore_overrides=checked)
    return table.from_flat(declared, source=source)


# ---------------------------------------------------------------------------------- refusals
class RefusalCounter:
    """Refused inputs by kind, counted in O(1) on any thread; a summary line at most once a second.

    `refuse` takes a lock and stores a reason: a microsecond, where a log call costs rclpy about
    0.6 ms even when throttled. `report` logs what was refused since the last report, from the
    executor thread (`start_reporting` runs it from a steady-clock timer).
    """

    def __init__(self, logger: Any) -> None:
        self._logger = logger
        self._lock = threading.Lock()
        self._counts: dict[str, int] = {}
        self._last: dict[str, str] = {}
        self._when: dict[str, float] = {}  # monotonic time of the latest refusal, by kind
        self._reported: dict[str, int] = {}

    def refuse(self, what: str, reason: str = '') -> None:
        """Count one refused input of kind `what` (e.g. 'cmd/torque'), keeping the last reason."""
        with self._lock:
            self._counts[what] = self._counts.get(what, 0) + 1
            self._last[what] = reason
            self._when[what] = time.monotonic()

    def count(self, what: str | None = None) -> int:
        """Refusals of kind `what` so far (all kinds if None)."""
        with self._lock:
            return sum(self._counts.values()) if what is None else self._counts.get(what, 0)

    def counts(self) -> dict[str, int]:
        """Refusals so far by kind."""
        with self._lock:
            return dict(self._counts)

    def recent(self, window_s: float = 1.0) -> dict[str, int]:
        """Kinds refused within the last `window_s` of steady time, with their counts so far."""
        since = time.monotonic() - window_s
        with self._lock:
            return {k: self._counts[k] for k, t in self._when.items() if t >= since}

    def report(self) -> str | None:
        """Log (WARN) and return a line of what was refused since the last report, or None."""
        with self._lock:
            fresh = {k: n - self._reported.get(k, 0) for k, n in self._counts.items()
                     if n != self._reported.get(k, 0)}
            last = {k: self._last[k] for k in fresh}
            self._reported = dict(self._counts)
        if not fresh:
            return None
        parts = [f'{n} {k} (last: {last[k]})' if last[k] else f'{n} {k}'
                 for k, n in sorted(fresh.items())]
        line = _one_line('refused since the last report: ' + '; '.join(parts))
        self._logger.warning(line)
        return line

    def start_reporting(self, node: Node, period_s: float = 1.0) -> Any:
        """Report every `period_s` of steady time from the node's executor; the timer."""
        return node.create_timer(period_s, self.report,
                                 clock=Clock(clock_type=ClockType.STEADY_TIME))


# ---------------------------------------------------------------------------------- parameters
class ParameterChanges:
    """Run-time parameter changes, validated by the table, the accepted config handed on.

    `accept(old, new)` runs in the executor thread under a lock, once per accepted set (an
    atomic set is one change); a change the table refuses is answered with its reason.
    Parameters the table does not know (`use_sim_time`, ROS's own) pass untouched. An integer
    set on a double parameter is first made the double it means (a pre-set callback: rclpy's
    own type check would refuse it before validation).
    """

    def __init__(self, node: Node, table: Table, config: Any,
                 accept: Callable[[Any, Any], None]) -> None:
        self._table = table
        self._config = config
        self._accept = accept
        self._lock = threading.Lock()
        node.add_pre_set_parameters_callback(self._as_declared_kinds)
        node.add_on_set_parameters_callback(self._on_set)

    def _as_declared_kinds(self, params: list[Parameter]) -> list[Parameter]:
        specs = self._table.specs
        return [as_declared_kind(p, specs[p.name].spec) if p.name in specs else p
                for p in params]

    @property
    def config(self) -> Any:
        """The config after every accepted change."""
        return self._config

    def _on_set(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: to_python(p.value) for p in params if p.name in self._table.specs}
        if not changes:
            return SetParametersResult(successful=True)
        with self._lock:
            try:
                candidate = self._table.replace(self._config, changes)
            except ParameterError as err:
                return SetParametersResult(successful=False, reason=str(err))
            self._accept(self._config, candidate)
            self._config = candidate
        return SetParametersResult(successful=True)


# ---------------------------------------------------------------------------------- /clock
def clock_refusal(msg: Any) -> str | None:
    """Why a /clock message is refused (negative, nanosec of a second or more, time zero, past
    MAX_STAMP_NS), or None for a valid time."""
    sec, nsec = int(msg.clock.sec), int(msg.clock.nanosec)
    t = sec * 1_000_000_000 + nsec
    if sec < 0 or nsec >= 1_000_000_000 or t == 0 or t > MAX_STAMP_NS:
        return f'sec={sec} nanosec={nsec}: a time of 1 ns up to int32 seconds, nanosec < 1e9'
    return None


class SimClock:
    """`/clock` as a node's own loop follows it: invalid times refused, jumps made explicit.

    Refused and counted (kind 'clock'): negative seconds, nanoseconds of a second or more, time
    zero (ROS's "no time yet") and times past MAX_STAMP_NS, so no stamp can ever wrap. A clock
    going back, or leaping forward by more than `jump_limit_ns`, starts a new epoch with a WARN:
    the loop re-bases its cycle grid at the new time instead of freezing or replaying.
    """

    def __init__(self, refusals: RefusalCounter, logger: Any,
                 jump_limit_ns: int = CLOCK_JUMP_LIMIT_NS) -> None:
        self._refusals = refusals
        self._logger = logger
        self._jump_limit_ns = jump_limit_ns
        self._state: tuple[int, int] | None = None  # (now ns, epoch), replaced as a whole
        self._warned: dict[str, float] = {}
        self.jumps = {'back': 0, 'forward': 0}
        """Jumps so far, by direction."""
        self.event = threading.Event()
        """Set at every accepted clock (and by `wake`)."""
        self.forward: Callable[[Any], None] | None = None
        """Given every accepted clock before `event` is set: the node clock's setter
        (`edge.take_over_time_source`), so one /clock subscription serves both."""

    def _warn_jump(self, what: str, last: int, t: int) -> None:
        """WARN of a jump, at most once a second per direction (the others are counted)."""
        self.jumps[what] += 1
        now = time.monotonic()
        if now - self._warned.get(what, -math.inf) < 1.0:
            return
        self._warned[what] = now
        self._logger.warning(f'/clock jumped {what} by {abs(t - last) * 1e-9:.9g} s (from '
                             f'{last} ns to {t} ns; {self.jumps[what]} such jumps so far): the '
                             'cycle grid restarts at the new time, flagged clock_jump')

    @property
    def state(self) -> tuple[int, int] | None:
        """(now ns, epoch) of the last accepted clock, or None before the first."""
        return self._state

    def wake(self) -> None:
        """Wake a loop waiting on `event` (at a stop)."""
        self.event.set()

    def on_clock(self, msg: Any) -> None:
        """The /clock subscription's callback (executor thread)."""
        reason = clock_refusal(msg)
        if reason is not None:
            self._refusals.refuse('clock', reason)
            return
        t = int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)
        state = self._state
        if state is None:
            self._state = (t, 0)
        else:
            last, epoch = state
            jump = t - last
            if jump < 0 or jump > self._jump_limit_ns:
                self._state = (t, epoch + 1)
                self._warn_jump('back' if jump < 0 else 'forward', last, t)
            elif jump > 0:
                self._state = (t, epoch)
        if self.forward is not None:
            self.forward(msg)
        self.event.set()
