"""The receive path of ``rw-ros record``: an rclpy node whose DDS callbacks only queue bytes.

Each subscription is raw (the serialized bytes are what a bag stores). Its callback stamps the
message with the receive time, queues it on the `Recording` and takes whatever else the topic's
reader holds in the same call (up to TAKE_BATCH): one executor wait per batch instead of one per
message, which is most of rclpy's cost of a message taken. Writing is the `Recording`'s thread.
Once a second the node publishes its status (``~/status`` and ``/diagnostics``, as every rw_ros
node: lag, queue, counts) and WARNs on stderr while it is more than LAG_WARN_S behind.
"""

from __future__ import annotations

import importlib
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rw_ros.files.bags import BagError, qos_from_policies
from rw_ros.files.record_writer import OTHER_CLOCK_S, Recording
from rw_ros.interface.names import (
    DIAGNOSTICS_TOPIC,
    NODE_PROGRAMS,
    OWN_STATUS_TOPIC,
    RECORDER_COMPONENT,
    RECORDER_NODE,
    ROS_OWN_TOPICS,
    hardware_id,
    status_name,
)
from rw_ros.nodes.loop_conversions import status_array
from rw_ros.nodes.runtime import take_pending

RW_NODES = NODE_PROGRAMS
"""Node names whose topics are recorded by default, in any namespace."""
SKIPPED = ROS_OWN_TOPICS
"""Topics every node has, left out unless named."""
NODE_NAME = RECORDER_NODE

DISCOVERY_PERIOD_S = 0.5
STATUS_PERIOD_S = 1.0
LAG_WARN_S = 1.0
"""Lag (receive time minus stamp) or queue wait beyond which the status is WARN."""
WARN_REPEAT_S = 10.0
"""While behind, the WARN line on stderr is repeated this often."""
SUBSCRIPTION_DEPTH = 10000
"""Samples a reader keeps until the receive path takes them (10 s of a 1 kHz topic): it only
has to bridge the moments the recorder's thread does not run, since taking is a queue append."""
TAKE_BATCH = 1000
"""Messages one callback takes from its reader before the executor serves the others."""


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


def offered(profile: Any) -> Any:
    """The rosbags QoS of an rclpy QoSProfile a publisher offers."""
    return qos_from_policies(
        int(profile.history), profile.depth, int(profile.reliability), int(profile.durability),
        profile.deadline.nanoseconds, profile.lifespan.nanoseconds, int(profile.liveliness),
        profile.liveliness_lease_duration.nanoseconds)


def reader_qos(profiles: Sequence[Any]) -> QoSProfile:
    """Reliable when every publisher offers reliable, transient local when every one does
    (as ``ros2 bag record`` adapts); SUBSCRIPTION_DEPTH deep."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
    latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def rw_node_topics(node: Node) -> dict[str, str]:
    """Topic -> type name of every topic a wheel, spacecraft or controller node (any namespace)
    publishes or subscribes to, as `node` sees the graph now (`rw-ros record`, `rw-ros view`)."""
    found: dict[str, str] = {}
    for name, ns in node.get_node_names_and_namespaces():
        if name not in RW_NODES:
            continue
        for lister in (node.get_publisher_names_and_types_by_node,
                       node.get_subscriber_names_and_types_by_node):
            try:
                listed = lister(name, ns)
            except RuntimeError:  # rclpy's NodeNameNonExistentError: it has just ended
                continue
            found.update({t: k[0] for t, k in listed if t not in SKIPPED and k})
    return found


class Recorder(Node):
    """Raw subscriptions into a `Recording`'s queue; discovery and the status on timers."""

    def __init__(self, recording: Recording, topics: Sequence[str], all_topics: bool,
                 use_sim_time: bool, say: Callable[[str], None], context: Any) -> None:
        # No parameter services or /rosout: fewer entities for the executor to wait on.
        super().__init__(NODE_NAME, context=context, parameter_overrides=[
            Parameter('use_sim_time', Parameter.Type.BOOL, use_sim_time)],
            start_parameter_services=False, enable_rosout=False)
        self.recording = recording
        self.received = 0
        self.subscriptions_by_topic: dict[str, Any] = {}
        self._explicit = ['/' + t.lstrip('/') for t in topics]
        self._all = all_topics
        self._sim = use_sim_time
        self._say = say
        self._early: list[tuple[str, bytes]] = []  # taken before the first /clock
        self._refused: set[str] = set()
        self._warned_at = -math.inf
        self._take_lag_ns = 0  # the longest a message waited in DDS for the receive path
        self._told_other_clock: set[str] = set()
        self._status_pubs = [self.create_publisher(DiagnosticArray, name, 10)
                             for name in (OWN_STATUS_TOPIC, DIAGNOSTICS_TOPIC)]
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # not /clock: it may stand still
        self.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=steady)
        self.create_timer(STATUS_PERIOD_S, self.report, clock=steady)
        self.discover()

    # ------------------------------------------------------------------ discovery
    def wanted(self) -> dict[str, str]:
        """Topic -> type name of what is to be recorded and has a publisher now."""
        types = {name: kinds[0] for name, kinds in self.get_topic_names_and_types() if kinds}
        if self._explicit:
            return {t: types[t] for t in self._explicit if t in types}
        if self._all:
            return {t: k for t, k in types.items() if t not in SKIPPED}
        return self._rw_node_topics()

    def _rw_node_topics(self) -> dict[str, str]:
        """Every topic a wheel, spacecraft or controller node publishes or subscribes to."""
        return rw_node_topics(self)

    def discover(self) -> None:
        """Subscribe to every wanted topic not yet subscribed that has a publisher."""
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
            store = self.recording.bag.store
            self.recording.add_topic(topic, type_name, [offered(i.qos_profile) for i in infos],
                                     None if type_name in store.fielddefs
                                     else message_definition(type_name))
        except (ImportError, AttributeError, ValueError, BagError) as exc:
            self._refused.add(topic)
            self._say(f'rw-ros record: warning: not recording {topic} [{type_name}]: {exc}')
            return
        events = SubscriptionEventCallbacks(
            message_lost=lambda info: self.recording.message_lost(topic, info.total_count_change))
        holder: list[Any] = []
        self.subscriptions_by_topic[topic] = sub = self.create_subscription(
            cls, topic, self._receiver(topic, holder), reader_qos([i.qos_profile for i in infos]),
            raw=True, event_callbacks=events)
        holder.append(sub)
        self._say(f'+ {topic} [{type_name}]')

    # ------------------------------------------------------------------ the receive path
    def _receiver(self, topic: str, holder: list[Any]) -> Callable[[bytes, dict], None]:
        """The callback of a topic: queue the message and what else its reader holds."""
        clock = self.get_clock()

        def on_message(data: bytes, info: dict) -> None:
            now = clock.now().nanoseconds
            waited = time.time_ns() - info.get('source_timestamp', 0)  # the batch's oldest
            if waited > self._take_lag_ns:
                self._take_lag_ns = waited
            self._queue(topic, now, [data, *take_pending(holder[0], True, TAKE_BATCH - 1)])

        return on_message

    def _queue(self, topic: str, now: int, batch: list[bytes]) -> None:
        """Queue a batch received at `now` (ns). Under use_sim_time a message taken before the
        first /clock is held back and queued at the first /clock time, so that no message has a
        receive time of 0 (the ROS time before any clock) and none of that first clock is lost."""
        self.received += len(batch)
        if self._sim and now == 0:
            self._early.extend((topic, data) for data in batch)
            return
        self._release_early(now)
        put = self.recording.put
        for data in batch:
            put(topic, now, data)

    def _release_early(self, now: int) -> None:
        """Queue the messages held back before the first /clock, at `now` (ns)."""
        for topic, data in self._early:
            self.recording.put(topic, now, data)
        self._early.clear()

    # ------------------------------------------------------------------ status
    def report(self) -> None:
        """The 1 Hz status: lag, queue and counts; a WARN while behind, on stderr too."""
        if self._early and (now := self.get_clock().now().nanoseconds) > 0:
            self._release_early(now)
        rec = self.recording
        lag_s, lag_topic = rec.take_lag()
        queued, waited_s = len(rec.queue), rec.queue_age_s()
        taken_s, self._take_lag_ns = max(0, self._take_lag_ns) * 1e-9, 0
        # On /clock the lag is in clock seconds, which a clock run faster than real time makes
        # many of a harmless wall delay: there the WARN follows the waits, in wall seconds.
        behind = max(taken_s if self._sim or not math.isfinite(lag_s) else lag_s, waited_s)
        level, message = DiagnosticStatus.OK, 'recording'
        if behind > LAG_WARN_S:
            level = DiagnosticStatus.WARN
            message = (f'{behind:.1f} s behind: lag {lag_s:.3f} s on {lag_topic or "-"} '
                       f'(receive time minus stamp), {queued} messages queued for '
                       f'{waited_s:.1f} s, taken at most {taken_s:.3f} s after publication')
            if max(waited_s, taken_s) <= LAG_WARN_S:
                message += ' (the recorder keeps up: the publisher stamps late)'

            self._warn(message)
        elif self._warned_at > -math.inf:
            self._say(f'rw-ros record: caught up ({queued} messages queued)')
            self._warned_at = -math.inf
        self._take_lag_ns = 0  # the longest a message waited in DDS for the receive path
        self._tell_other_clock()
        pairs = [('lag_s', lag_s), ('lag_topic', lag_topic), ('queue', queued),
                 ('queue_age_s', waited_s), ('take_lag_s', taken_s), ('received', self.received),
                 ('written', rec.message_count), ('topics', len(rec.topics)),
                 ('bytes_written', rec.bag.bytes_written), ('lost', sum(rec.lost.values()))]
        msg = status_array(self.get_clock().now().nanoseconds,
                           status_name(self.get_fully_qualified_name(), RECORDER_COMPONENT),
                           hardware_id(self.get_namespace()), level, message, pairs, '')
        for pub in self._status_pubs:
            pub.publish(msg)

    def _warn(self, message: str) -> None:
        now = time.monotonic()
        if now - self._warned_at >= WARN_REPEAT_S:
            self._say(f'rw-ros record: warning: {message}')
            self._warned_at = now

    def _tell_other_clock(self) -> None:
        for topic in sorted(self.recording.other_clock - self._told_other_clock):
            self._told_other_clock.add(topic)
            hint = '' if self._sim else ' (--use-sim-time records on /clock)'
            self._say(f'rw-ros record: note: the stamps of {topic} are over {OTHER_CLOCK_S:g}'
                      f' s from the receive times: on another clock, no lag{hint}')
