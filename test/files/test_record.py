"""rw-ros record against real wheel_node processes: nothing lost, values, QoS, signals, SIGKILL."""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import (
    WAIT_S,
    Collector,
    HeldClock,
    Probe,
    WheelProcess,
    record_command,
    stamp_ns,
    status_values,
    wait_for,
    write_params,
)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rw_ros.files import bags
from rw_ros.interface import telemetry
from rw_ros.nodes.conversions import time_from_ns

TELEMETRY = tuple(telemetry.WHEEL_TELEMETRY)


@pytest.fixture(scope='module')
def probe() -> Iterator[Probe]:
    p = Probe('record_probe')
    yield p
    p.close()


def _start_recording(tmp_path: Path, out: Path, *args: str) -> WheelProcess:
    return WheelProcess([], tmp_path / f'{out.name}.log', command=record_command(out, *args))


def _wait_subscribed(recorder: WheelProcess, topics: list[str]) -> None:
    """Wait until the recorder reports a subscription to every topic."""
    ok = wait_for(lambda: all(f'+ {t} [' in recorder.output() for t in topics), WAIT_S)
    assert ok, recorder.output()


def _model_cycle(msg: object, rate_hz: float) -> int:
    """The cycle index of a status message, from its model time."""
    values = {kv.key: kv.value for kv in msg.status[0].values}
    return round(float(values['model_time_s']) * rate_hz)


def _settled(status: Collector, now: Any) -> bool:
    """Whether the recorder's last two status reports were both made at the clock's time `now`
    (standing still) with one count of messages received: it has taken all it was sent."""
    last = status.snapshot()[-2:]
    return (len(last) == 2 and all(m.header.stamp == now for m in last)
            and len({status_values(m)['received'] for m in last}) == 1)


def test_every_cycle_of_a_1khz_wheel_for_10_s_on_every_topic(probe: Probe,
                                                               tmp_path: Path) -> None:
    """10 s of a 1 kHz wheel, every cycle on every topic, however busy the machine.

    Both run on a `/clock` the test ticks at no more than real time, 0.9 s at a time (less
    than the telemetry writers' history of 1000 samples); before the next 0.9 s it waits until
    the recorder has taken everything sent (two status reports at that time, one count). A slow
    recorder then slows the clock instead of losing samples, as a paced loop does.
    """
    rate = 1000.0
    params = write_params(tmp_path, 'fast.yaml', {'model': 'ideal', 'publish_rate': rate,
                                                  'physics_rate': rate})
    out = tmp_path / 'fast'
    topics = [f'/rw1/{t}' for t in TELEMETRY]
    status = probe.collect('/rw_ros_record/status', DiagnosticArray)
    joints = probe.collect('/rw1/joint_states', JointState)
    clock = HeldClock(probe, period_ns=round(1e9 / rate))
    wheel = WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw1',
                          '-p', 'use_sim_time:=true'], tmp_path / 'wheel.log')
    recorder = _start_recording(tmp_path, out, '--use-sim-time', *topics)
    try:
        _wait_subscribed(recorder, topics)
        assert wait_for(lambda: clock.subscribers() >= 2 and joints.matched()), wheel.output()
        probe.known_to('/rw1/wheel_node')
        assert clock.hold(joints.snapshot), wheel.output()  # cycle 0 out
        for _ in range(12):  # 10.8 s: the recorder's readers may match a little after cycle 0
            clock.advance(0.9)
            now = time_from_ns(clock.now_ns)
            assert clock.hold(lambda t=now: joints.last().header.stamp == t
                              and _settled(status, t)), recorder.output()
        assert wheel.proc.poll() is None, wheel.output()
    finally:
        clock.stop()
        assert wheel.stop(signal.SIGINT) == 0, wheel.output()
        result = recorder.stop(signal.SIGINT, timeout=60.0)
    assert result == 0, recorder.output()
    bag = bags.open_bag(out)
    assert set(bag.types) == set(topics)
    status_msgs = [m for _, m in bag.messages['/rw1/status']]
    k0 = _model_cycle(status_msgs[0], rate)
    t_start = stamp_ns(status_msgs[0]) - round(k0 * 1e9 / rate)
    ranges = []
    for topic in topics:
        stamps = [stamp_ns(m) for _, m in bag.messages[topic]]
        first = round((stamps[0] - t_start) * rate / 1e9)
        expected = [t_start + round(k * 1e9 / rate) for k in range(first, first + len(stamps))]
        assert stamps == expected, (f'{topic}: a cycle missing, doubled or off the grid; the '
                                    f'recorder\'s report:\n{recorder.output()}')
        assert len(stamps) >= 10 * rate, f'{topic}: {len(stamps)} cycles in 10.8 s'
        ranges.append((first, first + len(stamps)))
    # Every cycle between the latest first and the earliest last is on every topic.
    assert max(r[0] for r in ranges) < min(r[1] for r in ranges) - 10 * rate
    receive = [t for t, _ in bag.messages['/rw1/joint_states']]
    assert receive == sorted(receive)


def test_values_commands_and_qos_as_published(probe: Probe, tmp_path: Path) -> None:
    params = write_params(tmp_path, 'w.yaml', {'model': 'ideal', 'wheel.inertia': 0.031})
    out = tmp_path / 'values'
    seen = probe.collect('/rw2/joint_states', JointState)
    with WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw2'],
                      tmp_path / 'wheel2.log') as wheel:
        recorder = _start_recording(tmp_path, out)  # default: every topic of the wheel node
        try:
            _wait_subscribed(recorder, [f'/rw2/{t}' for t in TELEMETRY])
            pub = probe.publisher('/rw2/cmd/torque')
            _wait_subscribed(recorder, ['/rw2/cmd/torque'])
            probe.handshake(pub, 2)  # the wheel and the recorder, each on its side
            probe.send('/rw2/cmd/torque', 0.02)
            time.sleep(0.5)
            probe.send('/rw2/cmd/torque', -0.01)
            time.sleep(1.0)
        finally:
            status = recorder.stop(signal.SIGTERM, timeout=20.0)
        assert status == 0, recorder.output()
        assert 'messages' in recorder.output()  # it showed what it wrote
        assert wheel.proc.poll() is None
    bag = bags.open_bag(out)
    assert bag.types['/rw2/joint_states'] == 'sensor_msgs/msg/JointState'
    assert bag.types['/rw2/imbalance'] == 'geometry_msgs/msg/WrenchStamped'
    assert bag.types['/rw2/cmd/torque'] == 'std_msgs/msg/Float64'
    assert '/rosout' not in bag.types and '/parameter_events' not in bag.types
    published = {stamp_ns(m): m for m in seen.snapshot()}
    recorded = bag.messages['/rw2/joint_states']
    common = [m for _, m in recorded if stamp_ns(m) in published]
    assert len(common) > 50
    for m in common:
        p = published[stamp_ns(m)]
        assert list(m.velocity) == list(p.velocity)
        assert list(m.position) == list(p.position)
        assert list(m.effort) == list(p.effort)
        assert m.name == list(p.name) and m.header.frame_id == p.header.frame_id
    assert [m.data for _, m in bag.messages['/rw2/cmd/torque']][-2:] == [0.02, -0.01]
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['version'] == bags.BAG_VERSION and meta['storage_identifier'] == 'mcap'
    assert meta['relative_file_paths'] == [f'{out.name}.mcap']
    by_name = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert sum(t['message_count'] for t in by_name.values()) == meta['message_count']
    js = by_name['/rw2/joint_states']
    assert js['message_count'] == len(recorded)
    assert js['topic_metadata']['type'] == 'sensor_msgs/msg/JointState'
    assert js['topic_metadata']['serialization_format'] == 'cdr'
    assert js['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    offered = js['topic_metadata']['offered_qos_profiles']
    # Discovery carries reliability, durability, deadline, lifespan and liveliness; not the
    # publisher's history depth (ros2 bag record writes the same: unknown, 0).
    assert offered[0]['reliability'] == 'reliable' and offered[0]['durability'] == 'volatile'
    assert offered[0]['liveliness'] == 'automatic'
    first, last = min(t for t, _ in recorded), max(t for t, _ in recorded)
    assert meta['starting_time']['nanoseconds_since_epoch'] <= first
    assert meta['duration']['nanoseconds'] >= last - first


def test_sigkill_loses_at_most_the_last_second(probe: Probe, tmp_path: Path) -> None:
    params = write_params(tmp_path, 'k.yaml', {'model': 'ideal'})
    out = tmp_path / 'killed'
    seen = probe.collect('/rw3/joint_states', JointState)
    with WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw3'],
                      tmp_path / 'wheel3.log'):
        recorder = _start_recording(tmp_path, out, '/rw3/joint_states', '/rw3/momentum')
        try:
            _wait_subscribed(recorder, ['/rw3/joint_states', '/rw3/momentum'])
            time.sleep(3.0)
            last_published = stamp_ns(seen.last())
        finally:
            recorder.stop(signal.SIGKILL)
    with pytest.raises(bags.BagError, match='truncated.*--repair'):
        bags.open_bag(out)
    assert bags.repair_bag(out) > 0
    bag = bags.open_bag(out)
    for topic in ('/rw3/joint_states', '/rw3/momentum'):
        stamps = [stamp_ns(m) for _, m in bag.messages[topic]]
        steps = {b - a for a, b in zip(stamps, stamps[1:], strict=False)}
        assert steps == {10_000_000}, f'{topic}: contiguous cycles at 100 Hz'
        assert stamps[-1] >= last_published - 1_000_000_000, (
            f'{topic}: lost {(last_published - stamps[-1]) * 1e-9:.2f} s')
    meta = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert meta['message_count'] == sum(len(v) for v in bag.messages.values())


def test_receive_times_on_clock_under_sim_time(probe: Probe, tmp_path: Path) -> None:
    out = tmp_path / 'sim'
    clock = probe.publisher('/clock', Clock)
    recorder = _start_recording(tmp_path, out, '--use-sim-time', '/sim/cmd/torque')
    try:
        clock_ns = 500_000_000_000
        msg = Clock()
        msg.clock.sec = clock_ns // 1_000_000_000
        for _ in range(20):
            clock.publish(msg)
            time.sleep(0.05)
        probe.publisher('/sim/cmd/torque')
        _wait_subscribed(recorder, ['/sim/cmd/torque'])
        # Subscribed on the recorder's side is not yet matched on both: on a loaded machine the
        # first samples can miss the reader. Two seconds of samples leave room for matching.
        for _ in range(20):
            clock.publish(msg)
            probe.send('/sim/cmd/torque', 0.01)
            time.sleep(0.1)
    finally:
        assert recorder.stop(signal.SIGINT, timeout=20.0) == 0, recorder.output()
    recorded = bags.open_bag(out).messages['/sim/cmd/torque']
    assert recorded and {t for t, _ in recorded} == {clock_ns}


def test_record_from_python_all_topics_until_stopped(probe: Probe, tmp_path: Path) -> None:
    import io
    import threading

    from std_msgs.msg import Float64

    from rw_ros.files.record import Status, record

    stop = threading.Event()
    shown = io.StringIO()
    result: dict = {}
    pub = probe.publisher('/chatter_rw_ros', Float64)
    thread = threading.Thread(target=lambda: result.setdefault('bag', record(
        tmp_path / 'all', all_topics=True, stop=stop, status=Status(shown))))
    thread.start()
    try:
        assert wait_for(lambda: '+ /chatter_rw_ros [' in shown.getvalue()), shown.getvalue()
        probe.handshake(pub)  # the recorder on its side too
        for i in range(5):
            pub.publish(Float64(data=float(i)))
            time.sleep(0.05)
        time.sleep(0.5)
    finally:
        stop.set()
        thread.join(WAIT_S)
    assert not thread.is_alive()
    bag = bags.open_bag(tmp_path / 'all')
    assert [m.data for _, m in bag.messages['/chatter_rw_ros']] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert '/rosout' not in bag.types and '/parameter_events' not in bag.types
    assert result['bag'].message_count == sum(len(v) for v in bag.messages.values())
    assert 'messages' in shown.getvalue().splitlines()[-1]
