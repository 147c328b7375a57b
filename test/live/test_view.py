"""`rw-ros view` against real nodes, with a real Foxglove WebSocket client (`websockets`).

What a Foxglove user relies on: the subprotocol, every topic of a running loop advertised with a
ros2msg schema a parser accepts, CDR payloads that deserialise (rosbags) to exactly what the
node published, in order and none lost, the transform tree, a slow client that costs the nodes
nothing, a client that leaves leaving everything running.
"""

from __future__ import annotations

import math
import signal
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from loop_helpers import RUN_WAIT_S, WHEELS, Loop, loop_yaml
from node_helpers import (
    WAIT_S,
    HeldClock,
    Probe,
    WheelProcess,
    stamp_ns,
    wait_for,
    write_params,
)
from rclpy.serialization import serialize_message
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import JointState, Temperature
from view_helpers import FoxgloveClient, frame_transforms, plain, start_view, store_of

from rw_ros.interface.closed_loop import TF_TOPIC, loop_topics
from rw_ros.interface.telemetry import WHEEL_TELEMETRY

RATE_HZ = 100.0
SPAN_S = 60.0
"""Model time relayed at 100 Hz (the issue's 60 s), on the test's own /clock."""
CHUNK_S = 1.0
"""The clock advances this much, then holds until the client has it all: at most 100 cycles of
the wheel's topics (800 messages) are in flight, inside every queue on the way (the writers'
1000 samples, the view's reader, BACKLOG), however late the client reads them."""
BACKLOG = 2000
"""The server's queue per client: a chunk's messages and more (the slow client's overflows
come from what the sockets cannot hold over the whole span, some 3 MB of 5)."""
PACE = 5.0
"""Model seconds per wall second at most while the clock advances."""
CLASSES = {'joint_states': JointState, 'momentum': Vector3Stamped,
           'reaction_torque': Vector3Stamped, 'imbalance': WrenchStamped,
           'wrench': WrenchStamped, 'status': DiagnosticArray,
           'truth/joint_states': JointState, 'temperature': Temperature}


def test_a_running_loop_is_advertised_with_parseable_schemas_and_its_tree(
        tmp_path: Path) -> None:
    """The three-wheel loop: every topic of the interface table advertised as cdr/ros2msg with
    a schema rosbags parses, payloads that deserialise to their types, the pose the imu's
    attitude, and /tf inertial -> body (the pose) -> rw1 (z along its axis, x)."""
    loop = Loop(tmp_path, loop_yaml())
    view, port = start_view(tmp_path)
    client = None
    try:
        loop.start_all()
        client = FoxgloveClient(port)
        wanted = loop_topics(WHEELS)
        assert wait_for(lambda: wanted <= set(client.topics()), RUN_WAIT_S), \
            (sorted(wanted - set(client.topics())), view.output())
        channels = client.topics()
        for topic, channel in channels.items():
            if topic == TF_TOPIC:
                assert (channel['encoding'], channel['schemaName']) == (
                    'protobuf', 'foxglove.FrameTransforms')
            else:
                assert (channel['encoding'], channel['schemaEncoding']) == ('cdr', 'ros2msg')
        store = store_of(channels)  # raises on a schema the parser refuses
        client.subscribe(['/imu', '/pose', TF_TOPIC, '/rw1/joint_states', '/diagnostics',
                          '/attitude_controller_node/status', '/control_torque'])
        assert wait_for(lambda: len(client.received(TF_TOPIC)) > 20
                        and len(client.received('/control_torque')) > 2, RUN_WAIT_S), \
            view.output()
        for topic in ('/imu', '/pose', '/rw1/joint_states', '/diagnostics',
                      '/attitude_controller_node/status', '/control_torque'):
            msg = store.deserialize_cdr(client.received(topic)[-1], channels[topic]['schemaName'])
            assert msg.__msgtype__ == channels[topic]['schemaName']
        imu = {stamp_ns(m): m.orientation for m in (
            store.deserialize_cdr(p, 'sensor_msgs/msg/Imu') for p in client.received('/imu'))}
        poses = {stamp_ns(m): m for m in (store.deserialize_cdr(p, 'geometry_msgs/msg/PoseStamped')
                                          for p in client.received('/pose'))}
        common = set(imu) & set(poses)
        assert common and all(plain(poses[s].pose.orientation) == plain(imu[s]) for s in common)
        trees = [frame_transforms(p) for p in client.received(TF_TOPIC)]

        def body_of(tree: list[dict]) -> dict:
            return next(t for t in tree if (t['parent'], t['child']) == ('inertial', 'body'))
        # the newest tree whose pose the client has too: /tf and /pose are two channels, and
        # /tf was read after /pose, so its newest trees may be of poses not yet received
        tree = next(t for t in reversed(trees) if body_of(t)['stamp_ns'] in poses)
        body = body_of(tree)
        q = poses[body['stamp_ns']].pose.orientation
        assert body['rotation'] == pytest.approx((q.x, q.y, q.z, q.w), abs=1e-12)
        assert math.dist(body['rotation'], (0, 0, 0, 1)) > 1e-6  # the body has turned
        wheels = {t['child']: t for t in tree if t['parent'] == 'body'}
        assert sorted(wheels) == ['rw1', 'rw2', 'rw3'], view.output()
        for name, axis in (('rw1', (1, 0, 0)), ('rw2', (0, 1, 0)), ('rw3', (0, 0, 1))):
            spin = Rotation.from_quat(wheels[name]['rotation']).apply([0.0, 0.0, 1.0])
            np.testing.assert_allclose(spin, axis, atol=1e-12)
            assert wheels[name]['translation'] == (0.0, 0.0, 0.0)  # the default position
    finally:
        if client is not None:
            client.close()
        assert view.stop(signal.SIGINT, timeout=30.0) == 0, view.output()
        assert set(loop.close().values()) == {0}


def _wheel_on_held_clock(tmp_path: Path, probe: Probe) -> tuple[WheelProcess, HeldClock]:
    params = write_params(tmp_path, 'w.yaml', {'model': 'ideal', 'publish_rate': RATE_HZ,
                                               'physics_rate': 1000.0})
    clock = HeldClock(probe, period_ns=round(1e9 / RATE_HZ))
    wheel = WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw1',
                          '-p', 'use_sim_time:=true'], tmp_path / 'wheel.log')
    return wheel, clock


def test_every_message_of_a_100hz_wheel_in_order_none_lost_beside_slow_and_leaving_clients(
        tmp_path: Path) -> None:
    """SPAN_S of model time at 100 Hz on every topic of a wheel: the fast client gets every
    message the node published, in order, each deserialising to what the probe received; a
    slow client (never reading) beside it costs the node no cycle and only ever loses messages,
    never reorders them; a client that leaves mid-stream leaves the view and the wheel running,
    and a new client is served. The view subscribes to a topic only while a client watches it.
    (The node's pace is the test's clock: the slow client leaving it unchanged means every
    cycle published on every topic beside it, as the probe and the fast client both see.)"""
    probe = Probe('view_probe')
    topics = [f'/rw1/{t}' for t in WHEEL_TELEMETRY]
    published = {t: probe.collect(t, CLASSES[t.removeprefix('/rw1/')], depth=10000)
                 for t in topics}
    wheel, clock = _wheel_on_held_clock(tmp_path, probe)
    view, port = start_view(tmp_path, '--backlog', str(BACKLOG))
    clients: list[FoxgloveClient] = []
    try:
        fast = FoxgloveClient(port)
        clients.append(fast)
        assert wait_for(lambda: set(topics) <= set(fast.topics()), WAIT_S), view.output()
        slow = FoxgloveClient(port, slow=True)
        clients.append(slow)
        slow.read_now(quiet_s=1.0)  # its advertisements
        assert set(topics) <= set(slow.topics())
        leaving = FoxgloveClient(port)
        clients.append(leaving)
        assert wait_for(lambda: set(topics) <= set(leaving.topics()), WAIT_S)
        # advertised from the graph alone: the view has no DDS subscription until a client asks
        assert all(probe.node.count_subscribers(t) == 1 for t in topics), view.output()
        for c in (fast, slow, leaving):
            c.subscribe(topics)
        assert wait_for(lambda: clock.subscribers() >= 1 and all(
            c.matched() for c in published.values()), WAIT_S), wheel.output()
        probe.known_to('/rw1/wheel_node')
        probe.send('/rw1/cmd/torque', 0.01)  # the wheel spins up: values change every cycle
        # the view's subscriptions exist once a client asked for them: cycle 0 reaches it too
        assert wait_for(lambda: all(
            probe.node.count_subscribers(t) >= 2 for t in topics), WAIT_S), view.output()
        assert clock.hold(lambda: all(fast.received(t) for t in topics)), view.output()
        chunks = round(SPAN_S / CHUNK_S)
        for k in range(chunks):
            clock.advance(CHUNK_S, pace=PACE)
            now = clock.now_ns
            assert clock.hold(lambda n=now: all(
                published[t].snapshot() and stamp_ns(published[t].last()) == n
                and len(fast.received(t)) == len(published[t].snapshot())
                for t in topics)), (k, view.output())
            if k == 2:  # mid-stream, messages still coming
                assert leaving.received(topics[0])
                leaving.close()
        assert view.proc.poll() is None and wheel.proc.poll() is None
        _check_all_received(fast, published, topics, chunks)
        _check_slow_client(slow, published, topics)
        got = sum(len(slow.received(t)) for t in topics)
        sent = sum(len(published[t].snapshot()) for t in topics)
        # 60 s of the wheel's topics are some 5 MB, more than the sockets hold (about 3 MB
        # here): the server dropped for the slow client, and said so, naming it alone
        assert got < sent, (got, sent)
        port_of = {c: c.ws.local_address[1] for c in (fast, slow)}
        assert wait_for(lambda: f':{port_of[slow]} ' in view.output()), view.output()
        assert f':{port_of[fast]} ' not in view.output()
        late = FoxgloveClient(port)  # the server still serves
        clients.append(late)
        assert wait_for(lambda: set(topics) <= set(late.topics()), WAIT_S)
        late.subscribe(topics[:1])
        clock.advance(0.1)
        assert clock.hold(lambda: late.received(topics[0])), view.output()
        for c in clients:  # no client left: the view unsubscribes, the nodes send it nothing
            c.close()
        assert wait_for(lambda: all(probe.node.count_subscribers(t) == 1 for t in topics)), \
            view.output()
    finally:
        for c in clients:
            c.close()
        clock.stop()
        statuses = (view.stop(signal.SIGINT, timeout=30.0), wheel.stop(signal.SIGINT))
        probe.close()
    assert statuses == (0, 0), view.output() + wheel.output()


def _check_all_received(fast: FoxgloveClient, published: dict, topics: list[str],
                        chunks: int) -> None:
    """Every message the probe received, on every topic, in order: deserialised by rosbags
    from the client's payload, equal to the probe's message; one per 10 ms of the span."""
    store = store_of(fast.topics())
    for topic in topics:
        type_name = fast.topics()[topic]['schemaName']
        sent = published[topic].snapshot()
        got = [store.deserialize_cdr(p, type_name) for p in fast.received(topic)]
        assert len(got) == len(sent) >= chunks * CHUNK_S * RATE_HZ, topic
        stamps = [stamp_ns(m) for m in got]
        assert np.all(np.diff(stamps) == round(1e9 / RATE_HZ)), f'{topic}: a cycle lost'
        for mine, theirs in zip(got, sent, strict=True):
            assert plain(mine) == plain(store.deserialize_cdr(serialize_message(theirs),
                                                              type_name)), topic
    speeds = [m.velocity[0] for m in published['/rw1/joint_states'].snapshot()]
    assert speeds[-1] > speeds[0]  # the values compared are not all the same


def _check_slow_client(slow: FoxgloveClient, published: dict, topics: list[str]) -> None:
    """The slow client: what it gets is in order (the server drops for it, never reorders);
    the node published every cycle beside it (the fast client's check)."""
    slow.read_now(quiet_s=2.0)
    store = store_of(slow.topics())
    for topic in topics:
        type_name = slow.topics()[topic]['schemaName']
        stamps = [stamp_ns(store.deserialize_cdr(p, type_name)) for p in slow.received(topic)]
        assert stamps == sorted(set(stamps)), topic
        assert set(stamps) <= {stamp_ns(m) for m in published[topic].snapshot()}, topic


def test_rw_ros_launch_view_serves_beside_the_nodes_and_stops_with_them(tmp_path: Path) -> None:
    """`rw-ros launch FILE --view`: the view is one more process of the launch; a client sees
    the loop's topics and messages; SIGINT stops all six processes cleanly."""
    import socket
    import sys

    params = tmp_path / 'loop.yaml'
    params.write_text(loop_yaml(), encoding='utf-8')
    with socket.socket() as s:  # a port free now (the view refuses, loudly, one taken since)
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    launch = WheelProcess([], tmp_path / 'launch.log', ros=False, command=[
        sys.executable, '-m', 'rw_ros.cli', 'launch', str(params), '--view',
        '--view-port', str(port)])
    client = None
    try:
        assert wait_for(lambda: f'serving ws://127.0.0.1:{port}' in launch.output(),
                        RUN_WAIT_S), launch.output()
        client = FoxgloveClient(port)
        assert wait_for(lambda: {'/imu', '/rw1/joint_states'} <= set(client.topics()),
                        RUN_WAIT_S), launch.output()
        client.subscribe(['/imu'])
        assert wait_for(lambda: client.received('/imu'), RUN_WAIT_S), launch.output()
    finally:
        if client is not None:
            client.close()
        status = launch.stop(signal.SIGINT, timeout=60.0)
    assert status == 0, launch.output()
    assert 'all 6 processes stopped cleanly' in launch.output()


def test_a_bag_is_served_paused_then_played_sought_and_paused_as_the_client_asks(
        tmp_path: Path) -> None:
    """`rw-ros view BAG` on a `rw-ros loop --out` bag: its topics (and /tf) advertised with the
    live view's schemas, ranged playback over its span; nothing before play; played from the
    start, every /imu the bag's bytes exactly, in order, and /tf the pose's; after a seek to
    the middle, a pause and a play, every message from there to the end once, in order."""
    from view_helpers import PAUSE, PLAY, PLAYBACK_STATE, playback_request

    from rw_ros.cli import main
    from rw_ros.files.bags import open_bag

    bag_dir = tmp_path / 'bag'
    assert main(['loop', '--params-file', 'config/closed_loop_three_wheels.yaml',
                 '--duration', '2', '--out', str(bag_dir)]) == 0
    bag = open_bag(bag_dir)
    imu = [raw for _, raw in bag.messages.raw('/imu')]
    times = [t for t, _ in bag.messages.raw('/imu')]
    view, port = start_view(tmp_path, str(bag_dir))
    client = None
    try:
        client = FoxgloveClient(port)
        assert wait_for(lambda: set(client.topics()) == {*bag.types, TF_TOPIC}, WAIT_S), \
            view.output()
        assert 'playbackControl' in client.server_info['capabilities']
        start = client.server_info['dataStartTime']
        assert start['sec'] * 1_000_000_000 + start['nsec'] == min(
            t for topic in bag.types for t, _ in bag.messages.raw(topic))
        store = store_of(client.topics())
        client.subscribe(['/imu', '/pose', TF_TOPIC])
        assert not client.received('/imu')  # paused at its start
        client.ws.send(playback_request(PLAY, 20.0, times[0], 'from-the-start'))
        assert wait_for(lambda: len(client.received('/imu')) == len(imu), WAIT_S), \
            view.output()
        assert client.received('/imu') == imu  # the bag's bytes, in order
        tree = frame_transforms(client.received(TF_TOPIC)[-1])
        pose = store.deserialize_cdr(client.received('/pose')[-1], 'geometry_msgs/msg/PoseStamped')
        q = pose.pose.orientation
        assert tree[0]['rotation'] == pytest.approx((q.x, q.y, q.z, q.w), abs=1e-15)
        middle = times[len(times) // 2]
        before = len(client.received('/imu'))
        client.ws.send(playback_request(PLAY, 1.0, middle, 'seek'))
        client.ws.send(playback_request(PAUSE, 1.0, None, 'pause'))
        client.ws.send(playback_request(PLAY, 5.0, None, 'play-on'))
        rest = [raw for t, raw in zip(times, imu, strict=True) if t >= middle]
        assert wait_for(lambda: len(client.received('/imu')) - before == len(rest), WAIT_S), \
            view.output()
        assert client.received('/imu')[before:] == rest
        assert PLAYBACK_STATE in client.binary_opcodes  # the server answered the requests
    finally:
        if client is not None:
            client.close()
        assert view.stop(signal.SIGINT, timeout=30.0) == 0, view.output()
