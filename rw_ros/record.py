"""``rw-ros record``: a rosbag2 (MCAP) of ROS topics through rosbags, without the ros2 command.

An rclpy node subscribes with ``raw=True`` (the serialized bytes are what a bag stores) to the
topics given, or to every topic the wheel, spacecraft and controller nodes publish or subscribe
(commands included), found by graph discovery twice a second so that nodes started later are
recorded too. Each topic's offered QoS goes into ``metadata.yaml``; a subscription is reliable
when every publisher offers reliable, best effort otherwise (as ``ros2 bag record`` adapts).
Receive times come from the node's clock: ``/clock`` with ``--use-sim-time``.

The bag is flushed twice a second (`rw_ros.bags.BagWriter.flush`), so a recorder killed with
SIGKILL loses at most the last half second (plus what DDS had not yet delivered);
``rw-ros record --repair DIR`` then makes the bag whole. SIGINT and SIGTERM close it normally.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from rw_ros.bags import BagError, BagWriter, qos_from_policies, repair_bag

RW_NODES = ('wheel_node', 'spacecraft_node', 'attitude_controller_node')
"""Node names whose topics are recorded by default, in any namespace."""

SKIPPED = ('/rosout', '/parameter_events')
"""Topics every node has, left out unless named."""

FLUSH_PERIOD_S = 0.5
DISCOVERY_PERIOD_S = 0.5
SUBSCRIPTION_DEPTH = 10000
"""Samples the recorder's reader keeps when it falls behind (10 s of a topic at 1 kHz)."""

DRAIN_LIMIT_S = 30.0
"""After a stop, how long the recorder goes on writing what DDS has already received."""

EXIT_USAGE = 2


def message_class(type_name: str) -> type:
    """The generated rclpy class of ``pkg/msg/Name`` (imported by name: no rosidl_runtime_py)."""
    package, kind, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.{kind}'), name)


def message_definition(type_name: str) -> str | None:
    """The ``.msg`` text of a type from the installed share/ folder, or None."""
    try:
        from ament_index_python.packages import get_package_share_directory
        package, kind, name = type_name.split('/')
        path = Path(get_package_share_directory(package), kind, f'{name}.msg')
        return path.read_text(encoding='utf-8')
    except (ImportError, LookupError, OSError, ValueError):
        return None


class Status:
    """What the recorder has written: one line redrawn on a terminal, else a line every 5 s."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._last = -1e9

    def line(self, text: str) -> None:
        """Print a line of its own (ending a redrawn status line first)."""
        self.stream.write(('\r\033[K' if self.tty else '') + text + '\n')
        self.stream.flush()

    def update(self, bag: BagWriter, final: bool = False) -> None:
        """Topics, messages and MB so far."""
        now = time.monotonic()
        if not final and now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        text = (f'recording {bag.path}: {len(bag.topics)} topics, {bag.message_count} messages, '
                f'{bag.bytes_written / 1e6:.1f} MB')
        if self.tty and not final:
            self.stream.write('\r\033[K' + text)
            self.stream.flush()
        else:
            self.line(text)


def _make_node(bag: BagWriter, topics: Sequence[str], all_topics: bool, use_sim_time: bool,
               status: Status, context: object) -> object:
    """The recorder node (rclpy imported here, so that ``rw-ros --help`` stays fast)."""
    from rclpy.clock import Clock, ClockType
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    explicit = ['/' + t.lstrip('/') for t in topics]

    class Recorder(Node):
        """Raw subscriptions into the bag; discovery and flushes on timers."""

        def __init__(self) -> None:
            # No parameter services or /rosout: fewer entities for the executor to wait on,
            # which is most of the cost of each message taken.
            super().__init__('rw_ros_record', context=context, parameter_overrides=[
                Parameter('use_sim_time', Parameter.Type.BOOL, use_sim_time)],
                start_parameter_services=False, enable_rosout=False)
            self.subscriptions_by_topic: dict[str, object] = {}
            self.early: list[tuple[str, bytes]] = []  # taken before the first /clock
            self._refused: set[str] = set()
            steady = Clock(clock_type=ClockType.STEADY_TIME)  # not /clock: it may stand still
            self.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=steady)
            self.create_timer(FLUSH_PERIOD_S, self.flush, clock=steady)
            self.discover()

        def wanted(self) -> dict[str, str]:
            """Topic -> type name of what is to be recorded and has a publisher now."""
            types = {name: kinds[0] for name, kinds in self.get_topic_names_and_types() if kinds}
            if explicit:
                return {t: types[t] for t in explicit if t in types}
            if all_topics:
                return {t: k for t, k in types.items() if t not in SKIPPED}
            found: dict[str, str] = {}
            for name, ns in self.get_node_names_and_namespaces():
                if name not in RW_NODES:
                    continue
                for lister in (self.get_publisher_names_and_types_by_node,
                               self.get_subscriber_names_and_types_by_node):
                    try:
                        listed = lister(name, ns)
                    except RuntimeError:  # rclpy's NodeNameNonExistentError: it has just ended
                        continue
                    for topic, kinds in listed:
                        if topic not in SKIPPED and kinds:
                            found[topic] = kinds[0]
            return found

        def discover(self) -> None:
            """Subscribe to every wanted topic not yet subscribed that has a publisher.

            Under use_sim_time a message taken before the first /clock is held back and written
            at the first /clock time, so no message has a receive time of 0 (the ROS time before
            any clock) and none published on that first clock is lost.
            """
            for topic, type_name in self.wanted().items():
                if topic in self.subscriptions_by_topic or topic in self._refused:
                    continue
                infos = self.get_publishers_info_by_topic(topic)
                if infos:
                    self.subscribe(topic, type_name, infos)

        def subscribe(self, topic: str, type_name: str, infos: list) -> None:
            """Add the topic to the bag with its offered QoS and subscribe to its raw bytes."""
            try:
                cls = message_class(type_name)
                bag.add_topic(topic, type_name, [_offered(i.qos_profile) for i in infos],
                              None if type_name in bag.store.fielddefs
                              else message_definition(type_name))
            except (ImportError, AttributeError, ValueError, BagError) as exc:
                self._refused.add(topic)
                status.line(f'rw-ros record: warning: not recording {topic} [{type_name}]: {exc}')
                return
            profiles = [i.qos_profile for i in infos]
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
            latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
                reliability=ReliabilityPolicy.RELIABLE if reliable
                else ReliabilityPolicy.BEST_EFFORT,
                durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                else DurabilityPolicy.VOLATILE)
            clock = self.get_clock()

            def on_message(data: bytes) -> None:
                now = clock.now().nanoseconds
                if use_sim_time and now == 0:
                    self.early.append((topic, data))
                    return
                self.write_early(now)
                bag.write(topic, now, data)

            self.subscriptions_by_topic[topic] = self.create_subscription(
                cls, topic, on_message, qos, raw=True)
            status.line(f'+ {topic} [{type_name}]')

        def write_early(self, now: int) -> None:
            """Write the messages held back before the first /clock, at `now`."""
            while self.early:
                early_topic, data = self.early.pop(0)
                bag.write(early_topic, now, data)

        def flush(self) -> None:
            """Make what is written SIGKILL-safe, and show it."""
            if self.early and self.get_clock().now().nanoseconds > 0:
                self.write_early(self.get_clock().now().nanoseconds)
            bag.flush()
            status.update(bag)

    return Recorder()


def _offered(profile: object) -> object:
    """The rosbags QoS of an rclpy QoSProfile a publisher offers."""
    return qos_from_policies(
        int(profile.history), profile.depth, int(profile.reliability), int(profile.durability),
        profile.deadline.nanoseconds, profile.lifespan.nanoseconds, int(profile.liveliness),
        profile.liveliness_lease_duration.nanoseconds)


def _error(message: object) -> int:
    print(f'rw-ros record: error: {message}', file=sys.stderr)
    return EXIT_USAGE


def record(out: str | Path, topics: Sequence[str] = (), all_topics: bool = False,
           use_sim_time: bool = False, duration_s: float | None = None,
           stop: threading.Event | None = None, status: Status | None = None) -> BagWriter:
    """Record until ``stop`` is set, SIGINT/SIGTERM, or ``duration_s``; return the closed bag."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from rw_ros.nodes import stopping

    stop = stop if stop is not None else threading.Event()
    status = status if status is not None else Status()
    bag = BagWriter(out)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    hurry = threading.Event()  # a second signal: close now, without draining

    def on_signal(*_: object) -> None:
        (hurry if stop.is_set() else stop).set()

    previous = {s: signal.signal(s, on_signal)
                for s in (signal.SIGINT, signal.SIGTERM)
                if threading.current_thread() is threading.main_thread()}
    if stopping.requested():  # a signal while `rw-ros record` started (rw_ros.cli recorded it)
        stop.set()
    node = None
    try:
        bag.open()
        node = _make_node(bag, topics, all_topics, use_sim_time, status, context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = None if duration_s is None else time.monotonic() + duration_s
        while not stop.is_set() and context.ok() and (end is None or time.monotonic() < end):
            executor.spin_once(timeout_sec=0.1)
        _drain(executor, bag, context, status, hurry)
    except BaseException:
        bag.close()
        raise
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
    bag.close()
    status.update(bag, final=True)
    return bag


def _drain(executor: object, bag: BagWriter, context: object, status: Status,
           hurry: threading.Event) -> None:
    """Write what DDS has already received but the recorder has not yet taken (it fell behind).

    Ends at the first moments with nothing waiting (the recorder has caught up), on a second
    SIGINT/SIGTERM, or after DRAIN_LIMIT_S if it cannot catch up with a stream that goes on.
    """
    start = time.monotonic()
    idle = 0
    told = False
    while (context.ok() and not hurry.is_set() and time.monotonic() < start + DRAIN_LIMIT_S
           and idle < 3):
        before = bag.message_count
        executor.spin_once(timeout_sec=0.0)
        idle = idle + 1 if bag.message_count == before else 0
        if not told and time.monotonic() > start + 1.0:
            status.line('rw-ros record: stopping: writing the messages already received '
                        f'(at most {DRAIN_LIMIT_S:g} s; signal again to close now)')
            told = True


def main(args: argparse.Namespace) -> int:
    """``rw-ros record`` with parsed arguments; exit status."""
    if args.repair is not None:
        try:
            kept = repair_bag(args.repair)
        except BagError as exc:
            return _error(exc)
        print(f'repaired {args.repair}: {kept} messages')
        return 0
    if args.out is None:
        return _error('--out DIR is needed (or --repair DIR)')
    if Path(args.out).exists():
        return _error(f'{args.out!r} exists already; a bag is written into a new directory')
    if args.duration is not None and args.duration <= 0.0:
        return _error(f'--duration {args.duration!r}: expected a positive number of seconds')
    try:
        bag = record(args.out, args.topics, args.all, args.use_sim_time, args.duration)
    except BagError as exc:
        return _error(exc)
    print(f'wrote {bag.path}: {len(bag.topics)} topics, {bag.message_count} messages')
    return 0
