"""The closed loop live: wheel, spacecraft and controller nodes as real processes over DDS.

Every run here is on the spacecraft's paced `/clock` at clock.speed 0.0, so simulated minutes
take wall seconds and the result does not depend on how the machine schedules the processes.
Waits are bounded by wall time; nothing asserts a wall-clock timing.
"""

from __future__ import annotations

import csv
import math
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from loop_helpers import (
    ANGLE_DEG,
    CONTROLLER_STATUS,
    RUN_WAIT_S,
    SPACECRAFT_STATUS,
    STATUS_TOPICS,
    WHEELS,
    Loop,
    error_deg,
    loop_yaml,
    model_time_s,
)
from node_helpers import (
    CONTROLLER_MODULE,
    NODE_MODULE,
    SPACECRAFT_MODULE,
    Collector,
    Probe,
    WheelProcess,
    wait_for,
)
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu, JointState

from rw_ros.nodes.spacecraft_node import CLOCK_START_NS


@pytest.fixture
def loop(tmp_path: Path) -> Iterator[Loop]:
    lp = Loop(tmp_path, loop_yaml())
    try:
        yield lp
    finally:
        lp.close()


def settle_time_s(errors: list[tuple[float, float]], band_deg: float) -> float:
    """The last time the error was outside band_deg (0.0 if never), s."""
    outside = [t for t, e in errors if e > band_deg]
    return max(outside) if outside else 0.0


@pytest.fixture(scope='class')
def slewed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Loop, Collector]]:
    """One loop run to 60 s of model time and its /accel, for the tests of `TestOneSlew`, which
    only look at it (what it published, the graph); stopped after them (class scope: before
    any other test of the module starts a loop in the same domain), every node with exit
    status 0."""
    from geometry_msgs.msg import AccelStamped
    lp = Loop(tmp_path_factory.mktemp('slewed'), loop_yaml())
    try:
        accel = lp.probe.collect('/accel', AccelStamped, depth=10000)
        lp.start_all()
        lp.run_until(60.0)
        yield lp, accel
    finally:
        statuses = lp.close()
    assert statuses == dict.fromkeys(statuses, 0)


class TestOneSlew:
    """The tests that share one loop (`slewed`)."""

    def test_the_slew_converges_live(self, slewed: tuple[Loop, Collector]) -> None:
        """(Every node's exit status 0 at the end: `slewed`.)"""
        loop, accel = slewed
        errors = loop.errors()
        # accel is the mean angular acceleration over the period ending at its stamp
        rates = {round(model_time_s(m) * 20): (m.angular_velocity.x, m.angular_velocity.y,
                                               m.angular_velocity.z)
                 for m in loop.spacecraft_imu()}
        checked = 0
        for m in accel.snapshot():
            k = round(model_time_s(m) * 20)
            if k >= 1 and k - 1 in rates and k in rates:
                a = (m.accel.angular.x, m.accel.angular.y, m.accel.angular.z)
                for i in range(3):
                    assert a[i] == pytest.approx((rates[k][i] - rates[k - 1][i]) * 20.0,
                                                 abs=1e-12)
                checked += 1
        assert checked > 500  # of 1200 periods: the probe may match after the first ones
        assert errors[0] == (0.0, pytest.approx(ANGLE_DEG, abs=1e-9))
        # one imu per period, none skipped or doubled, whatever the processes' scheduling (the
        # first is repeated while the clock holds at the start for a controller to hear it)
        times = [t for t, _ in errors if t > 0.0]
        assert times == pytest.approx([k / 20.0 for k in range(1, len(times) + 1)], abs=1e-9)
        assert errors[-1][1] < 0.05, errors[-20:]
        assert settle_time_s(errors, 1.0) < 40.0
        # every wheel was heard in every period and none timed out
        statuses = [s for s in loop.spacecraft_status() if float(s['t']) > 0.0]
        assert statuses and all(s['wheels_heard'] == ','.join(WHEELS) for s in statuses)
        assert all(s['wheels_timed_out'] == '' for s in statuses)
        assert {s['level'] for s in statuses} == {'OK'}
        # the pacing recognised the controller's status by its name and waited for every tick
        assert {s['controller'] for s in statuses} == {'answering'}
        # each says it is up in one line, with its own status topic among the topics out
        for label, status_topic in zip(('spacecraft', 'controller'), STATUS_TOPICS, strict=True):
            [line] = [x for x in loop.procs[label].output().splitlines()
                      if 'started in namespace /:' in x]
            ins, outs = line.split('; topics in: ')[1].split('; topics out: ')
            assert status_topic in outs.split(', ') and '/rosout' not in outs, line
            if label == 'spacecraft':
                assert STATUS_TOPICS[1] in ins.split(', ') and '/rw1/wrench' in ins, line

    def test_the_controllers_readers_are_a_hidden_node_without_services(
            self, slewed: tuple[Loop, Collector]) -> None:
        """Its wheels' momentum and joint_states readers and its /clock (taken at each tick, at
        each imu, rw_ros.nodes.attitude_controller_node.TelemetryReaders) are on
        `_attitude_controller_node_telemetry`: on the graph with those subscriptions, and no
        service that no executor would answer. The controller's own node keeps its imu and no
        /clock (its time source's subscription is taken over)."""
        from rw_ros.interface.names import CONTROLLER_NODE, readers_node

        loop, _ = slewed  # ticks ran: the readers' messages were taken
        node, hidden = loop.probe.node, readers_node(CONTROLLER_NODE)
        wheels = {f'{ns}/{t}' for ns in WHEELS for t in ('momentum', 'joint_states')}
        wanted = wheels | {'/clock'}

        def topics() -> set[str]:  # the graph's node info may come after the endpoints
            if (hidden, '/') not in node.get_node_names_and_namespaces():
                return set()
            return {t for t, _ in node.get_subscriber_names_and_types_by_node(hidden, '/')}

        assert wait_for(lambda: topics() == wanted), (topics(), wanted)
        assert node.get_service_names_and_types_by_node(hidden, '/') == []
        controller = {t for t, _ in
                      node.get_subscriber_names_and_types_by_node(CONTROLLER_NODE, '/')}
        assert not controller & wanted, controller
        assert '/imu' in controller, controller


def test_without_a_paced_clock_the_loop_runs_on_the_wall_clock(tmp_path: Path) -> None:
    from geometry_msgs.msg import AccelStamped
    lp = Loop(tmp_path, loop_yaml().replace('publish: true', 'publish: false'))
    accel = lp.probe.collect('/accel', AccelStamped, depth=10000)
    diagnostics = lp.probe.collect('/diagnostics', DiagnosticArray, depth=1000)
    try:
        lp.start_all(sim_time=False)
        assert wait_for(lambda: len(lp.spacecraft_imu()) > 100, RUN_WAIT_S), lp.logs()
        first = lp.spacecraft_imu()[0]
        assert wait_for(lambda: model_time_s(lp.spacecraft_imu()[-1]) - model_time_s(first)
                        > 5.0, RUN_WAIT_S)
        imu = lp.spacecraft_imu()
        stamps = [model_time_s(m) for m in imu]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
        # wall-clock stamps, not the paced clock's (which starts at 1 s)
        assert imu[0].header.stamp.sec > 1_000_000
        assert error_deg(imu[-1]) < error_deg(imu[0])  # slewing
        assert wait_for(lambda: any(s['wheels_heard'] == ','.join(WHEELS)
                                    for s in lp.spacecraft_status()), RUN_WAIT_S)
        assert accel.snapshot()

        def reports() -> dict[tuple[str, str], dict[str, str]]:
            return {(s.name, s.hardware_id): {kv.key: kv.value for kv in s.values}
                    for m in diagnostics.snapshot() for s in m.status}
        # once a second, named and identified as wheel_node's are, with the rate achieved
        assert wait_for(lambda: {SPACECRAFT_STATUS, CONTROLLER_STATUS} <= set(reports()),
                        RUN_WAIT_S), set(reports())
        for key in (SPACECRAFT_STATUS, CONTROLLER_STATUS):
            assert float(reports()[key]['achieved_rate_hz']) > 0.0, reports()[key]
    finally:
        statuses = lp.close()
    assert statuses == dict.fromkeys(statuses, 0)


def test_a_wheel_killed_mid_slew_is_flagged_and_the_loop_converges_after_its_restart(
        tmp_path: Path) -> None:
    # wheel_timeout 5 s of wall time, as the demo has it (rw_ros.live.demo.demo_params), not
    # the 15 s the other tests give a stalled process: the test waits for it to pass once; a
    # wheel the machine stalls for longer is flagged and back as soon as it answers again,
    # and nothing below depends on which other wheel that was
    loop = Loop(tmp_path, loop_yaml(timeout_s=5.0))
    try:
        _killed_and_restarted(loop)
    finally:
        loop.close()


def _killed_and_restarted(loop: Loop) -> None:
    loop.start_all()
    loop.run_until(3.0)
    loop.procs['/rw2'].proc.kill()
    loop.procs['/rw2'].wait()

    def flagged() -> dict[str, str] | None:
        return next((s for s in reversed(loop.spacecraft_status())
                     if '/rw2' in s['wheels_timed_out'].split(',')), None)
    assert wait_for(flagged, RUN_WAIT_S), loop.logs()
    flagged_at = float(flagged()['t'])
    assert flagged()['level'] == 'ERROR'  # the loop misses a wheel's torque
    loop.run_until(flagged_at + 2.0)  # the clock goes on without it
    loop.start('/rw2', NODE_MODULE, '/rw2')
    back = wait_for(lambda: next((s for s in reversed(loop.spacecraft_status())
                                  if float(s['t']) > flagged_at + 2.0
                                  and s['wheels_timed_out'] == ''
                                  and '/rw2' in s['wheels_heard']), None), RUN_WAIT_S)
    assert back, loop.logs()
    loop.run_until(float(back['t']) + 60.0)
    assert loop.errors()[-1][1] < 0.05, loop.errors()[-10:]


def test_nothing_a_publisher_sends_stops_a_node(loop: Loop) -> None:
    from geometry_msgs.msg import QuaternionStamped, Vector3Stamped
    loop.start_all()
    loop.run_until(1.0)
    bad_imu = Imu()
    bad_imu.orientation.x = math.nan
    zero_target = QuaternionStamped()
    zero_target.quaternion.w = 0.0
    bad_momentum = Vector3Stamped()
    bad_momentum.vector.x = math.inf
    for topic, msg in (('/imu', bad_imu), ('/target_attitude', zero_target),
                       ('/rw1/momentum', bad_momentum), ('/external_torque', bad_momentum)):
        pub = loop.probe.publisher(topic, type(msg))
        listeners = 2 if topic == '/imu' else 1  # the probe itself listens to /imu
        loop.probe.handshake(pub, listeners)  # matched on the nodes' side too
        for _ in range(5):
            pub.publish(msg)
    loop.run_until(loop.model_time() + 5.0)
    for label, proc in loop.procs.items():
        assert proc.proc.poll() is None, f'{label} ended\n{loop.logs()}'
    controller = [s for m in loop.status.snapshot() for s in m.status
                  if s.name == CONTROLLER_STATUS[0]]
    refused = int({kv.key: kv.value for kv in controller[-1].values}['refused_inputs'])
    assert refused >= 15  # imu, target and momentum, five each
    assert int(loop.spacecraft_status()[-1]['refused_inputs']) >= 5


def test_a_target_attitude_message_replaces_the_target(loop: Loop) -> None:
    from geometry_msgs.msg import QuaternionStamped
    loop.start_all()
    loop.run_until(20.0)  # most of the way to TARGET
    back = QuaternionStamped()
    back.quaternion.w = 1.0  # back to the start attitude
    pub = loop.probe.publisher('/target_attitude', QuaternionStamped)
    loop.probe.handshake(pub)  # matched on the nodes' side too
    pub.publish(back)
    sent_at = loop.model_time()
    loop.run_until(sent_at + 60.0)
    last = loop.spacecraft_imu()[-1]
    q = last.orientation
    angle_to_start = math.degrees(Rotation.from_quat([q.x, q.y, q.z, q.w]).magnitude())
    assert angle_to_start < 0.05
    assert error_deg(last) == pytest.approx(ANGLE_DEG, abs=0.05)


@pytest.mark.parametrize('sig, record', [(signal.SIGINT, False), (signal.SIGTERM, True)])
def test_rw_ros_launch_stops_every_process(tmp_path: Path, sig: int, record: bool) -> None:
    import re
    import sys

    from rw_ros.files import bags
    params = tmp_path / 'loop.yaml'
    params.write_text(loop_yaml(), encoding='utf-8')
    probe = Probe('launch_probe')
    imu = probe.collect('/imu', Imu, depth=100)
    joints = probe.collect('/rw1/joint_states', JointState, depth=100)
    bag = tmp_path / 'bag'
    extra = ['--record', str(bag)] if record else []
    launch = WheelProcess([], tmp_path / 'launch.log', ros=False, command=[
        sys.executable, '-m', 'rw_ros.cli', 'launch', str(params), *extra])
    n_procs = 6 if record else 5
    pids: list[int] = []
    try:
        assert wait_for(lambda: len(imu.snapshot()) > 10, RUN_WAIT_S), launch.output()
        if record:  # the recorder (a process of its own) has subscribed to what is read below
            assert wait_for(lambda: all(f'+ {t} [' in launch.output()
                                        for t in ('/imu', '/rw1/joint_states')), RUN_WAIT_S), \
                launch.output()
            # and the launcher has set the file's clock.speed (its release): a speed set before
            # that would be overwritten by the file's 1e-9, and the loop would stand still
            assert wait_for(lambda: 'rw-ros launch: clock released' in launch.output(),
                            RUN_WAIT_S), launch.output()
        # The file's clock holds at its start (clock.speed 1e-9): release it, so that the loop
        # runs (and the bag gets wheel telemetry) when the signal comes.
        (result,) = probe.set_parameters('/spacecraft_node', {'clock.speed': 0.0})
        assert result.successful, result.reason
        assert wait_for(lambda: len(joints.snapshot()) > 10, RUN_WAIT_S), launch.output()
        pids = [int(p) for p in re.findall(r'started .+? \(pid (\d+)\)', launch.output())]
        assert len(pids) == n_procs, launch.output()
        status = launch.stop(sig, timeout=60.0)
        out = launch.output()
        assert status == 0, out
        assert f'all {n_procs} processes stopped cleanly' in out
        if record:  # the recorder closed its bag readable, with the loop's topics in it
            recorded = bags.open_bag(bag)
            assert recorded.messages['/imu'], sorted(recorded.messages)
            assert recorded.messages['/rw1/joint_states'], sorted(recorded.messages)
            # the pose (issue 22): per stamp, the imu's attitude, read back from the bag
            from rw_ros.interface.telemetry import stamp_ns
            imu_q = {stamp_ns(m): m.orientation for _, m in recorded.messages['/imu']}
            poses = {stamp_ns(m): m.pose.orientation for _, m in recorded.messages['/pose']}
            common = sorted(set(imu_q) & set(poses))
            assert common, sorted(recorded.messages)
            assert all(imu_q[s] == poses[s] for s in common)
            assert recorded.messages['/pose'][0][1].header.frame_id == 'inertial'
        for pid in pids:
            assert not Path(f'/proc/{pid}').exists() or \
                'zombie' in Path(f'/proc/{pid}/status').read_text()
    finally:
        pids = pids or [int(p) for p in re.findall(r'started .+? \(pid (\d+)\)',
                                                   launch.output())]
        launch.stop(signal.SIGKILL)
        for pid in pids:
            try:
                import os
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        probe.close()


def test_rw_ros_launch_killed_takes_its_nodes_along(tmp_path: Path) -> None:
    """A launcher that dies by SIGKILL (no chance to pass a signal on) leaves no node running."""
    import os
    import re
    import sys
    params = tmp_path / 'loop.yaml'
    params.write_text(loop_yaml(), encoding='utf-8')
    launch = WheelProcess([], tmp_path / 'launch.log', ros=False,
                          command=[sys.executable, '-m', 'rw_ros.cli', 'launch', str(params)])
    pids: list[int] = []

    def started() -> list[int]:
        return [int(p) for p in re.findall(r'started .+? \(pid (\d+)\)', launch.output())]

    def alive(pid: int) -> bool:
        try:
            return 'zombie' not in Path(f'/proc/{pid}/status').read_text()
        except FileNotFoundError:
            return False

    try:
        assert wait_for(lambda: len(started()) == 5, RUN_WAIT_S), launch.output()
        pids = started()
        launch.stop(signal.SIGKILL)
        assert wait_for(lambda: not any(alive(p) for p in pids), 30.0), \
            [p for p in pids if alive(p)]
    finally:
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass


BAD_FILES = [
    (SPACECRAFT_MODULE, 'inertia', 'inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]\n'
     '    wheels', 'inertia: [10.0, 1.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]\n    wheels'),
    (SPACECRAFT_MODULE, 'inertia', 'inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]\n'
     '    wheels', 'inertia: [10.0, 0.0, 0.0, 0.0, -10.0, 0.0, 0.0, 0.0, 10.0]\n    wheels'),
    (SPACECRAFT_MODULE, 'wheels', "    wheels: ['/rw1', '/rw2', '/rw3']\n    publish_rate",
     '    publish_rate'),
    (SPACECRAFT_MODULE, 'initial_attitude', '    wheel_timeout:',
     '    initial_attitude: [0.0, 0.0, 0.0, 0.0]\n    wheel_timeout:'),
    (CONTROLLER_MODULE, 'wheel_axes', 'wheel_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]',
     'wheel_axes: [1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]'),
    (CONTROLLER_MODULE, 'wheel_max_torque', 'wheel_max_torque: [0.5, 0.5, 0.5]',
     'wheel_max_torque: [0.5, 0.5]'),
]


@pytest.mark.parametrize('module, name, old, new', BAD_FILES)
def test_a_bad_file_is_refused_at_start_in_one_line(tmp_path: Path, module: str, name: str,
                                                    old: str, new: str) -> None:
    text = loop_yaml()
    assert old in text
    params = tmp_path / 'bad.yaml'
    params.write_text(text.replace(old, new, 1), encoding='utf-8')
    proc = WheelProcess(['--params-file', str(params)], tmp_path / 'node.log', module=module)
    status = proc.wait(60.0)
    out = proc.output().strip().splitlines()
    assert status == 1 and len(out) == 1, out
    assert name in out[0] and str(params) in out[0], out


@pytest.fixture(scope='module')
def demo_run(tmp_path_factory: pytest.TempPathFactory
             ) -> tuple[Path, subprocess.CompletedProcess[str]]:
    """`rw-ros demo` as `make demo` runs it, once (its live run is the suite's longest loop):
    the output directory and the finished process. The two tests below only read what it
    printed and left: its bag, its live CSV (run_live's columns, floats as repr) and logs."""
    out = tmp_path_factory.mktemp('demo') / 'demo'
    proc = subprocess.run([sys.executable, '-m', 'rw_ros.cli', 'demo', '--out-dir', str(out)],
                          capture_output=True, text=True, timeout=300)
    return out, proc


def _csv_columns(path: Path) -> dict[str, np.ndarray]:
    """The columns of a loop CSV by name, in their order (the values exact: written as repr)."""
    with open(path, encoding='utf-8', newline='') as f:
        header, *rows = list(csv.reader(f))
    values = np.array([[float(x) for x in row] for row in rows])
    return {name: values[:, i] for i, name in enumerate(header)}


def test_live_and_offline_agree_on_the_demo_slew(
        demo_run: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    """The demo's 90° slew with four wheels coupled to the body, recorded by rw-ros record:
    nothing lost from model time 0, the settle time from the bag within 5 % of the offline
    loop's, and the error history (so also the final error) within what the live wheels'
    later body acceleration can move it (`rw_ros.live.demo.coupling_lag_bound_deg`). The live
    run is `rw-ros demo`'s (`run_live`, its columns as it wrote them to loop_live.csv)."""
    from rw_ros.cli import LOOP_DEMO_DURATION_S, LOOP_SETTLE_DEG
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.telemetry import WHEEL_TELEMETRY, stamp_ns
    from rw_ros.live.demo import DEMO_RATE_HZ, coupling_lag_bound_deg, demo_params
    from rw_ros.offline.loop import load_loop, run_loop
    from rw_ros.offline.loop import settle_time_s as loop_settle_time_s
    from rw_ros.resources import config_path

    out, proc = demo_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    params = out / 'closed_loop_demo.yaml'  # the demo's own, as demo_params writes it
    assert params.read_text(encoding='utf-8') == demo_params(
        config_path('closed_loop.yaml'), out.parent / 'demo.yaml').read_text(encoding='utf-8')
    columns, offline = run_loop(params, LOOP_DEMO_DURATION_S)
    _, fixed_base = run_loop(params, LOOP_DEMO_DURATION_S, body_coupling=False)
    wheels = [c[:-len('_speed')] for c in columns if c.endswith('_speed')]
    bag_dir = out / 'loop_live'
    live_columns = _csv_columns(out / 'loop_live.csv')
    assert tuple(live_columns) == columns
    live = np.column_stack(list(live_columns.values()))
    assert live.shape == offline.shape
    assert live[:, 0] == pytest.approx(offline[:, 0], abs=1e-9)
    assert np.all(np.isfinite(live)), 'a value missing from the bag'
    # the bag holds every cycle from model time 0, in order, on every topic the loop's rows use
    bag = open_bag(bag_dir)
    cycles = round(LOOP_DEMO_DURATION_S * DEMO_RATE_HZ)
    grid = [CLOCK_START_NS + round(k * 1e9 / DEMO_RATE_HZ) for k in range(cycles + 1)]
    topics = ['/imu', '/angular_momentum', '/attitude_error', '/control_torque'] + [
        f'/{w}/{t}' for w in wheels for t in WHEEL_TELEMETRY]
    for topic in topics:
        stamps = [stamp_ns(m) for _, m in bag.messages[topic]]
        first = list(dict.fromkeys(stamps))  # the start's state is republished while held
        assert first[:len(grid)] == grid, topic
    assert len(bag.messages['/rw1/cmd/torque']) >= cycles
    e = columns.index('error_deg')
    settle = [loop_settle_time_s(r[:, 0], r[:, e], LOOP_SETTLE_DEG) for r in (offline, live)]
    assert settle[1] == pytest.approx(settle[0], rel=0.05)
    # Live the wheels follow the body a period later than offline (coupling_lag_bound_deg:
    # 0.0018° for this file; 0.0002° in the runs made here, where the live run equalled
    # rw-ros loop with the wheels fed the last period's accel, row for row, test_loop.py). The
    # final error, 0.001° (the integral still working off the friction offset), is thus
    # compared within that bound, not relatively.
    bound = coupling_lag_bound_deg(load_loop(params))
    assert np.max(np.abs(live[:, e] - offline[:, e])) < bound
    # and the live wheels did follow the body: on a fixed base the slew parts by over 0.02°
    assert np.max(np.abs(live[:, e] - fixed_base[:, e])) > 10.0 * bound
    # The recorder says when it falls behind (a busy machine: its honest WARN, the bag whole as
    # checked above); anything else it warns of, or an error, fails.
    assert not [line for line in (out / 'logs' / 'rw_ros_record.log').read_text(
        encoding='utf-8').splitlines() if 'Traceback' in line or 'error:' in line
        or ('warning:' in line and ' behind: ' not in line)]
    # with the integral on it settles below 0.01° and stays there (issue 8)
    assert math.isfinite(settle[0]), f'not settled below {LOOP_SETTLE_DEG}°: {offline[-1, e]}°'
    assert offline[-1, e] < LOOP_SETTLE_DEG and settle[0] < LOOP_DEMO_DURATION_S - 10.0


def test_make_demo_records_its_live_run_and_plots_from_the_bag(
        demo_run: tuple[Path, subprocess.CompletedProcess[str]]) -> None:
    """`rw-ros demo` as `make demo` runs it: a bag, its figure and the numbers from the bag."""
    from rw_ros.live.demo import coupling_lag_bound_deg
    from rw_ros.offline.loop import load_loop

    out, proc = demo_run
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from rw_ros.files.bags import open_bag
    assert open_bag(out / 'loop_live').has_closed_loop()
    assert (out / 'loop_live.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    report = re.compile(r'  (offline|live): (?:settled below 0.01° from ([\d.]+) s|not settled '
                        r'below 0.01°), final error ([\d.e+-]+)°')
    found = {m.group(1): (float(m.group(2) or 'inf'), float(m.group(3)))
             for m in map(report.match, proc.stdout.splitlines()) if m}
    assert set(found) == {'offline', 'live'}, proc.stdout
    assert found['live'][0] == pytest.approx(found['offline'][0], rel=0.05)  # settle time
    # the final errors (about 0.001°) within what the live coupling's lag moves the attitude
    bound = coupling_lag_bound_deg(load_loop(out / 'closed_loop_demo.yaml'))
    assert found['live'][1] == pytest.approx(found['offline'][1], abs=bound)
    assert 'recorded by rw-ros record' in proc.stdout
    assert not list(out.glob('*.tmp*'))


def test_rw_ros_launch_fails_when_a_node_refuses_to_start(tmp_path: Path) -> None:
    import sys
    params = tmp_path / 'loop.yaml'
    params.write_text(loop_yaml().replace('wheel_max_torque: [0.5, 0.5, 0.5]',
                                          'wheel_max_torque: [0.5, 0.5]'), encoding='utf-8')
    launch = WheelProcess([], tmp_path / 'launch.log', ros=False,
                          command=[sys.executable, '-m', 'rw_ros.cli', 'launch', str(params)])
    status = launch.wait(RUN_WAIT_S)
    out = launch.output()
    assert status == 1, out
    assert '/attitude_controller_node ended: stopping every node' in out
    assert 'wheel_max_torque' in out  # the node's own one-line refusal, on the same terminal
    assert '/attitude_controller_node exited with status 1' in out
