"""`rw-ros view`: a Foxglove WebSocket server relaying the live rw_ros topics (issue 22).

Foxglove opens it as it opens a ROS 2 robot (`ws://HOST:PORT`, subprotocol `foxglove.sdk.v1`):
every topic a wheel, spacecraft or controller node publishes or subscribes to (found as
`rw-ros record` finds them, `rw_ros.files.record_node.rw_node_topics`, twice a second) is a
channel with encoding `cdr`, schema encoding `ros2msg` and the type's full definition (its
dependencies concatenated, as rosbag2 writes them into MCAP: rosbags' `generate_msgdef`), and
each message is the CDR bytes the node sent, taken from a raw subscription and passed on as they
are (nothing decoded or encoded per message). `/tf` adds the transform tree
(`rw_ros.live.view_frames`) as foxglove.FrameTransforms.

What it costs the nodes: a channel is advertised from the graph alone; the DDS subscription of a
topic exists only while a client is subscribed to it (its last unsubscribe, or disconnect,
removes it), so with no client the nodes send the view nothing. A slow client never slows
them: the SDK keeps a bounded backlog per client (BACKLOG messages) and drops that client's
oldest when it fills, while the DDS callbacks only hand bytes over and return. The SDK says
when it drops for a client (its `send_lossy` notice, rate-limited, without a count of messages);
the view counts those notices per client (`Drops`) and prints them (a line when they change,
the totals at the end). SIGINT or SIGTERM (`rw_ros.nodes.stopping`) stops it, status 0.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from rw_ros.interface.closed_loop import POSE_TOPIC, SPACECRAFT_TELEMETRY, TF_TOPIC
from rw_ros.interface.names import VIEW_NODE, WHEEL_NODE, fqn
from rw_ros.interface.telemetry import wheel_namespace

DEFAULT_PORT = 8765
DEFAULT_HOST = '127.0.0.1'
BACKLOG = 8192
"""Messages the SDK queues per client before it drops that client's oldest (about 10 s of a
three-wheel loop's telemetry at 100 Hz seen whole)."""
DISCOVERY_PERIOD_S = 0.5
SUBSCRIPTION_DEPTH = 10000
"""Samples the view's DDS reader keeps until its callback takes them (as the recorder's)."""
POSE_TYPE = SPACECRAFT_TELEMETRY[POSE_TOPIC]
DROP_LOGGER = 'foxglove.websocket.connected_client.send_lossy'
"""The SDK's logger that notes a client's backlog full (its oldest messages dropped)."""


class Drops(logging.Handler):
    """Counts the SDK's notices that a client's backlog overflowed, per client address."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.counts: dict[str, int] = {}
        self._lock_counts = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        """Count one notice (`outbox for client ADDRESS full`)."""
        text = record.getMessage()
        if 'full' not in text:
            return
        client = text.split('client', 1)[-1].replace('full', '').strip() or '?'
        with self._lock_counts:
            self.counts[client] = self.counts.get(client, 0) + 1

    def snapshot(self) -> dict[str, int]:
        """Client address -> overflow notices so far."""
        with self._lock_counts:
            return dict(self.counts)


def schema_text(store: Any, type_name: str) -> str:
    """The full ros2msg definition of `type_name`: its fields, then each dependency after a
    `====` line and `MSG: pkg/Name`, as ROS 2 bridges and rosbag2's MCAP give it."""
    if type_name not in store.fielddefs:
        from rosbags.typesys import get_types_from_msg

        from rw_ros.files.record_node import message_definition

        text = message_definition(type_name)
        if text is None:
            raise ValueError(f'no message definition of {type_name} installed')
        store.register(get_types_from_msg(text, type_name))
    return store.generate_msgdef(type_name, ros_version=2)[0]


def transforms_message(tree: Any, pose: Any) -> Any:
    """The foxglove.FrameTransforms of `tree` (a `FrameTree`) at a PoseStamped (rosbags'),
    stamped as the pose."""
    from foxglove.messages import FrameTransform, FrameTransforms, Quaternion, Timestamp, Vector3

    q = pose.pose.orientation
    stamp = Timestamp(pose.header.stamp.sec, pose.header.stamp.nanosec)
    return FrameTransforms(transforms=[
        FrameTransform(timestamp=stamp, parent_frame_id=parent, child_frame_id=child,
                       translation=Vector3(x=t[0], y=t[1], z=t[2]),
                       rotation=Quaternion(x=r[0], y=r[1], z=r[2], w=r[3]))
        for parent, child, t, r in tree.transforms((q.x, q.y, q.z, q.w))])


class Relay:
    """One topic: its Foxglove channel, and its raw DDS subscription while a client wants it."""

    def __init__(self, topic: str, type_name: str, channel: Any) -> None:
        self.topic = topic
        self.type_name = type_name
        self.channel = channel
        self.clients = 0  # subscriptions of clients to the channel
        self.subscription: Any = None
        self.relayed = 0


class ViewServer:
    """The rclpy node of `rw-ros view` and its Foxglove server, run by `serve`."""

    def __init__(self, context: Any, host: str, port: int, say: Callable[[str], None],
                 backlog: int = BACKLOG) -> None:
        import foxglove
        from rclpy.node import Node

        from rw_ros.files.bags import typestore
        from rw_ros.live.view_frames import FrameTree

        self._say = say
        self._store = typestore()
        self.node = Node(VIEW_NODE, context=context, start_parameter_services=False,
                         enable_rosout=False)
        self._lock = threading.Lock()
        self._pending: list[tuple[int, int]] = []  # (channel id, +1 subscribe / -1 unsubscribe)
        self.relays: dict[str, Relay] = {}
        self._by_channel: dict[int, Relay] = {}
        self._refused: set[str] = set()
        self.tree = FrameTree()
        self._asked: dict[str, Any] = {}  # wheel namespace -> its parameter service client
        self._retry: set[str] = set()  # wheels whose parameter service was not ready yet
        self.drops = Drops()
        logger = logging.getLogger(DROP_LOGGER)
        logger.addHandler(self.drops)
        logger.setLevel(logging.INFO)
        logger.propagate = False
        self._told_drops: dict[str, int] = {}
        self._wake = self.node.create_guard_condition(self._apply_subscriptions)
        self._fox = foxglove.Context()
        self.server = foxglove.start_server(
            name='rw_ros', host=host, port=port, context=self._fox, server_listener=self,
            message_backlog_size=backlog)
        from foxglove.channels import FrameTransformsChannel

        self._tf = FrameTransformsChannel(TF_TOPIC, context=self._fox)
        self._tf_clients = 0
        steady = _steady_clock()
        self.node.create_timer(DISCOVERY_PERIOD_S, self.discover, clock=steady)
        self.node.create_timer(1.0, self._housekeeping, clock=steady)
        self.discover()

    @property
    def port(self) -> int:
        """The port the server listens on (the one given, or the system's choice for 0)."""
        return self.server.port

    # ------------------------------------------------------------------ the SDK's callbacks
    def on_subscribe(self, client: Any, channel: Any) -> None:
        """A client subscribed to a channel (SDK thread): subscribe on the node's thread."""
        self._queue(channel.id, +1)

    def on_unsubscribe(self, client: Any, channel: Any) -> None:
        """A client unsubscribed or left (SDK thread)."""
        self._queue(channel.id, -1)

    def _queue(self, channel_id: int, step: int) -> None:
        with self._lock:
            self._pending.append((channel_id, step))
        self._wake.trigger()

    def _apply_subscriptions(self) -> None:
        """On the node's thread: a DDS subscription per topic while a client wants it (the
        transform tree wants the pose's)."""
        with self._lock:
            pending, self._pending = self._pending, []
        for channel_id, step in pending:
            if channel_id == self._tf.id():
                self._tf_clients = max(0, self._tf_clients + step)
            elif channel_id in self._by_channel:
                relay = self._by_channel[channel_id]
                relay.clients = max(0, relay.clients + step)
        for relay in self.relays.values():
            wanted = relay.clients > 0 or (relay.type_name == POSE_TYPE and self._tf_clients > 0)
            if wanted and relay.subscription is None:
                self._subscribe(relay)
            elif not wanted and relay.subscription is not None:
                self.node.destroy_subscription(relay.subscription)
                relay.subscription = None

    # ------------------------------------------------------------------ discovery
    def discover(self) -> None:
        """Advertise every rw_ros topic not yet advertised; ask new wheels where they are."""
        from rw_ros.files.record_node import rw_node_topics

        for topic, type_name in rw_node_topics(self.node).items():
            if topic not in self.relays and topic not in self._refused:
                self._advertise(topic, type_name)
            ns = wheel_namespace(topic)
            if ns is not None and ns not in self._asked:
                self._ask_wheel(ns)

    def _advertise(self, topic: str, type_name: str) -> None:
        from foxglove import Channel, Schema

        try:
            text = schema_text(self._store, type_name)
        except (ValueError, KeyError, ImportError) as exc:
            self._refused.add(topic)
            self._say(f'rw-ros view: warning: not relaying {topic} [{type_name}]: {exc}')
            return
        channel = Channel(topic, schema=Schema(name=type_name, encoding='ros2msg',
                                               data=text.encode()),
                          message_encoding='cdr', context=self._fox)
        relay = Relay(topic, type_name, channel)
        self.relays[topic] = relay
        self._by_channel[channel.id()] = relay
        self._say(f'+ {topic} [{type_name}]')
        if type_name == POSE_TYPE and self._tf_clients > 0:
            self._subscribe(relay)

    def _subscribe(self, relay: Relay) -> None:
        from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

        from rw_ros.files.record_node import message_class, reader_qos

        infos = self.node.get_publishers_info_by_topic(relay.topic)
        qos = (reader_qos([i.qos_profile for i in infos]) if infos else QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=SUBSCRIPTION_DEPTH,
            reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
        relay.subscription = self.node.create_subscription(
            message_class(relay.type_name), relay.topic, self._receiver(relay), qos, raw=True)

    def _receiver(self, relay: Relay) -> Callable[[bytes], None]:
        """The callback of a topic: its bytes to the channel as they came (and the pose's to
        the transform tree)."""
        log = relay.channel.log
        pose = relay.type_name == POSE_TYPE

        def on_message(data: bytes) -> None:
            now = time.time_ns()
            relay.relayed += 1
            if relay.clients:
                log(data, log_time=now)
            if pose and self._tf_clients:
                self._log_tree(data, now)

        return on_message

    # ------------------------------------------------------------------ the transform tree
    def _log_tree(self, pose_cdr: bytes, now_ns: int) -> None:
        msg = self._store.deserialize_cdr(pose_cdr, POSE_TYPE)
        self._tf.log(transforms_message(self.tree, msg), log_time=now_ns)

    def _ask_wheel(self, ns: str) -> None:
        """Ask the wheel node of `ns` for its axis and position (once it answers)."""
        from rcl_interfaces.srv import GetParameters

        from rw_ros.live.view_frames import WHEEL_PARAMETERS

        client = self._asked.get(ns)
        if client is None:
            client = self._asked[ns] = self.node.create_client(
                GetParameters, f'{fqn(ns or "/", WHEEL_NODE)}/get_parameters')
        if not client.service_is_ready():  # asked again by the next housekeeping
            self._retry.add(ns)
            return
        future = client.call_async(GetParameters.Request(names=list(WHEEL_PARAMETERS)))
        future.add_done_callback(lambda f, ns=ns: self._placed(ns, f))

    def _placed(self, ns: str, future: Any) -> None:
        try:
            axis, position = (list(v.double_array_value) for v in future.result().values)
            self.tree.set_wheel(ns, axis, position)
        except (ValueError, TypeError, ZeroDivisionError, AttributeError) as exc:
            self._say(f'rw-ros view: warning: wheel {ns or "/"} not placed: {exc}')

    # ------------------------------------------------------------------ drops
    def _housekeeping(self) -> None:
        """Once a second: ask the wheels not yet placed again; say new overflows."""
        for ns in sorted(self._retry):
            self._retry.discard(ns)
            self._ask_wheel(ns)
        counts = self.drops.snapshot()
        if counts != self._told_drops:
            self._told_drops = counts
            self._say('rw-ros view: a slow client: backlog overflowed (its oldest messages '
                      'dropped): ' + ', '.join(f'{c} {n}' for c, n in sorted(counts.items())))

    def close(self) -> None:
        """Stop the server and the node."""
        self.server.stop()
        logging.getLogger(DROP_LOGGER).removeHandler(self.drops)
        self.node.destroy_node()


VIEW_LABEL = 'rw-ros view'
"""The view's name in `rw-ros launch --view`'s lines."""


def view_command(port: int = DEFAULT_PORT, host: str = DEFAULT_HOST) -> list[str]:
    """`rw-ros view --port PORT --host HOST` from this Python environment."""
    return [sys.executable, '-m', 'rw_ros.cli', 'view', '--port', str(port), '--host', host]


def _steady_clock() -> Any:
    from rclpy.clock import Clock, ClockType

    return Clock(clock_type=ClockType.STEADY_TIME)


def serve(host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, backlog: int = BACKLOG,
          say: Callable[[str], None] | None = None,
          stop: threading.Event | None = None) -> int:
    """Serve until SIGINT/SIGTERM (or `stop`); the exit status (1: the port could not open)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from rw_ros.nodes import stopping

    say = say if say is not None else (lambda text: print(text, file=sys.stderr, flush=True))
    stop = stop if stop is not None else threading.Event()
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    view = None
    try:
        try:
            view = ViewServer(context, host, port, say, backlog)
        except RuntimeError as exc:  # the SDK's error: the address in use, not allowed
            say(f'rw-ros view: error: cannot serve on {host}:{port}: {exc}')
            return 1
        say(f'rw-ros view: serving ws://{host}:{view.port} (Foxglove: open connection, '
            'Foxglove WebSocket)')
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(view.node)
        while not stop.is_set() and not stopping.requested() and context.ok():
            executor.spin_once(timeout_sec=0.1)
        totals = view.drops.snapshot()
        say('rw-ros view: stopped; ' + (
            'backlog overflows per client: ' + ', '.join(f'{c} {n}' for c, n in
                                                          sorted(totals.items()))
            if totals else 'no client fell behind'))
        return 0
    finally:
        if view is not None:
            view.close()
        context.try_shutdown()
