"""wheel_node as a system: three wheels side by side, /clock, 1 kHz, signals, a colcon install."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from colcon_helpers import Workspace, workspace_fixture  # noqa: F401 - the fixture workspace
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from node_helpers import (
    Probe,
    WheelProcess,
    stamp_ns,
    status_values,
    statuses,
    stop_processes,
    wait_for,
    write_params,
)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from rw_ros.nodes.conversions import cycle_offset_ns, time_from_ns

REPO = Path(__file__).resolve().parents[2]
THREE = REPO / 'config' / 'three_wheels.yaml'


@pytest.fixture(scope='module')
def probe() -> Iterator[Probe]:
    p = Probe('test_wheel_node_system_probe')
    yield p
    p.close()


def test_three_wheels_side_by_side(probe: Probe, tmp_path: Path) -> None:
    axes = {'/rw1': (1.0, 0.0, 0.0), '/rw2': (0.0, 1.0, 0.0), '/rw3': (0.0, 0.0, 1.0)}
    joints = {ns: probe.collect(f'{ns}/joint_states', JointState) for ns in axes}
    moms = {ns: probe.collect(f'{ns}/momentum', Vector3Stamped) for ns in axes}
    imbs = {ns: probe.collect(f'{ns}/imbalance', WrenchStamped) for ns in axes}
    procs = [WheelProcess(['--params-file', str(THREE), '-r', f'__ns:={ns}'],
                          tmp_path / f'{ns[1:]}.log') for ns in axes]
    try:
        for ns in axes:
            assert wait_for(lambda ns=ns: joints[ns].last()), procs[0].output()
            assert list(joints[ns].last().name) == [ns[1:]]  # joint_name per wheel section
            probe.send(f'{ns}/cmd/torque', 0.02)
        for ns, axis in axes.items():
            assert wait_for(lambda ns=ns: joints[ns].last().velocity[0] > 2.0), ns
            assert wait_for(lambda ns=ns: moms[ns].last() and imbs[ns].last()), ns
            h = moms[ns].last().vector
            h_vec = (h.x, h.y, h.z)
            big = max(range(3), key=lambda i: abs(h_vec[i]))
            assert axis[big] == 1.0 and h_vec[big] > 0.0, (ns, h_vec)
            assert [h_vec[i] for i in range(3) if i != big] == [0.0, 0.0], (ns, h_vec)
            f = imbs[ns].last().wrench.force
            f_vec = (f.x, f.y, f.z)
            assert f_vec[big] == pytest.approx(0.0, abs=1e-15)  # orthogonal to the axis
            assert sum(x * x for x in f_vec) > 0.0  # seed paper static imbalance, spinning
    finally:
        codes = stop_processes(procs)
        for p in procs:
            assert codes[p] == 0, p.output()


def test_sim_time_advances_with_clock_faster_than_real_time(probe: Probe,
                                                            tmp_path: Path) -> None:
    ns = '/t_sim'
    params = write_params(tmp_path, 'sim.yaml', {'model': 'ideal', 'wheel.inertia': 0.031})
    status = probe.collect(f'{ns}/status', DiagnosticArray)
    joints = probe.collect(f'{ns}/joint_states', JointState)
    clock = probe.publisher('/clock', Clock)
    torque = probe.publisher(f'{ns}/cmd/torque')
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}', '-p',
                       'use_sim_time:=true'], tmp_path / 'sim.log') as proc:
        assert wait_for(lambda: probe.node.count_publishers(f'{ns}/status') == 1
                        and probe.node.count_publishers(f'{ns}/joint_states') == 1
                        and clock.get_subscription_count() >= 1
                        and torque.get_subscription_count() == 1), proc.output()
        probe.known_to(f'{ns}/wheel_node')  # the wheel has matched every endpoint above
        time.sleep(1.0)  # nothing happens without /clock
        assert status.snapshot() == []
        t0 = 1_000 * 1_000_000_000
        clock.publish(Clock(clock=time_from_ns(t0)))
        first = wait_for(status.last)
        assert first, proc.output()
        assert stamp_ns(first) == t0  # t_start = the first /clock; cycle 0 = initial state
        assert status_values(first)['model_time_s'] == '0.0'
        tau, inertia = 0.0031, 0.031
        torque.publish(Float64(data=tau))
        time.sleep(0.3)
        n_cycles = 200  # 2 s of simulated time, pushed in about 0.4 s
        for k in range(1, n_cycles + 1):
            clock.publish(Clock(clock=time_from_ns(t0 + cycle_offset_ns(k, 100.0))))
            time.sleep(0.002)
        assert wait_for(lambda: len(status.snapshot()) == n_cycles + 1), len(status.snapshot())
        stamps = [int(s['stamp_ns']) for s in statuses(status)]
        assert stamps == [t0 + cycle_offset_ns(k, 100.0) for k in range(n_cycles + 1)]
        assert wait_for(lambda: len(joints.snapshot()) == n_cycles + 1)
        js = joints.snapshot()
        alpha = tau / inertia
        for k in range(2, n_cycles + 1):
            assert js[k].velocity[0] - js[k - 1].velocity[0] == pytest.approx(alpha * 0.01,
                                                                             rel=1e-9)
        t_cmd = 2.0 - js[-1].velocity[0] / alpha  # on the physics grid, in the first cycle
        assert abs(t_cmd * 1e3 - round(t_cmd * 1e3)) < 1e-6 and 0.0 <= t_cmd < 0.01
        time.sleep(0.3)
        assert len(status.snapshot()) == n_cycles + 1  # the clock stopped: so did the wheel


def test_1khz_stamps_exact_and_no_cycle_skipped_or_doubled(probe: Probe, tmp_path: Path) -> None:
    ns = '/t_1k'
    params = write_params(tmp_path, 'fast.yaml', {'model': 'ideal', 'publish_rate': 1000.0,
                                                  'physics_rate': 1000.0})
    status = probe.collect(f'{ns}/status', DiagnosticArray, depth=5000)
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                      tmp_path / 'fast.log') as proc:
        assert wait_for(lambda: len(status.snapshot()) > 1500), proc.output()
    got = statuses(status)
    ks = [round(float(s['model_time_s']) * 1000.0) for s in got]
    t_start = int(got[0]['stamp_ns']) - cycle_offset_ns(ks[0], 1000.0)
    for k, s in zip(ks, got, strict=True):
        assert int(s['stamp_ns']) == t_start + cycle_offset_ns(k, 1000.0)
    assert ks == sorted(set(ks)), 'a cycle doubled or out of order'
    # the physics never skipped a cycle: model time and stamps advance together
    assert ks[-1] - ks[0] == (int(got[-1]['stamp_ns']) - int(got[0]['stamp_ns'])) // 1_000_000


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_signal_ends_the_node_cleanly(probe: Probe, tmp_path: Path, sig: int) -> None:
    ns = f'/t_{sig.name.lower()}'
    joints = probe.collect(f'{ns}/joint_states', JointState)
    proc = WheelProcess(['--params-file', str(REPO / 'config' / 'wheel.yaml'), '-r',
                         f'__ns:={ns}'], tmp_path / 'node.log')
    try:
        assert wait_for(lambda: len(joints.snapshot()) > 10), proc.output()
    finally:
        code = proc.stop(sig, timeout=5.0)  # 5 s allowed; then SIGABRT: -6, stacks logged
    assert code == 0, proc.output()
    assert 'Traceback' not in proc.output()


# The state rclpy's signal handling can leave behind: the executor already woken (by the
# signal's guard condition) while the context was still valid, then the context shut down in C,
# with no Python callback to wake the executor again. The node must still end its spin.
SHUTDOWN_BEHIND_THE_EXECUTOR = """
import sys, threading, time
import rclpy
from rclpy.executors import ExternalShutdownException
from rw_ros.nodes.wheel_node import WheelNode

rclpy.init(args=['wheel_node', '--ros-args', '-r', '__ns:=/t_ctx'])
node = WheelNode([sys.argv[1]])
node.start()

def shut_down_in_c():
    time.sleep(1.0)
    with node.context.handle:
        node.context.handle.shutdown()  # what rclpy's signal thread does; no callbacks run

threading.Thread(target=shut_down_in_c, daemon=True).start()
try:
    rclpy.spin(node)
except ExternalShutdownException:
    print('spin ended')
finally:
    node.stop()
    node.destroy_node()
    rclpy.try_shutdown()
"""


def test_context_shut_down_behind_the_executor_ends_the_spin(tmp_path: Path) -> None:
    script = tmp_path / 'shutdown.py'
    script.write_text(SHUTDOWN_BEHIND_THE_EXECUTOR, encoding='utf-8')
    proc = WheelProcess([], tmp_path / 'shutdown.log',
                        command=[sys.executable, str(script), str(REPO / 'config' / 'wheel.yaml')])
    try:
        code = proc.wait()
    except subprocess.TimeoutExpired:
        pytest.fail(f'the spin never ended:\n{proc.output()}')
    finally:
        proc.stop()  # already ended: closes the log
    assert code == 0, proc.output()
    assert 'spin ended' in proc.output()


def test_colcon_built_wheel_node_starts(probe: Probe, workspace: Workspace,
                                        tmp_path: Path) -> None:
    script = workspace.prefix / 'lib' / 'rw_ros' / 'wheel_node'
    assert script.is_file()
    params = workspace.prefix / 'share' / 'rw_ros' / 'config' / 'wheel.yaml'
    joints = probe.collect('/t_colcon/joint_states', JointState)
    launch = ['bash', '-c', f'cd {workspace.root} && source install/setup.bash && exec "$@"',
              'bash', str(script)]
    with WheelProcess(['--params-file', str(params), '-r', '__ns:=/t_colcon'],
                      tmp_path / 'colcon.log', command=launch, env=workspace.env) as proc:
        assert wait_for(lambda: len(joints.snapshot()) > 5), proc.output()
        assert list(joints.last().name) == ['wheel']
        assert proc.stop() == 0, proc.output()


ONE_CLOCK_SUBSCRIPTION = """
import sys
import rclpy
from rosgraph_msgs.msg import Clock
from rw_ros.nodes.wheel_node import WheelNode

rclpy.init(args=['wheel_node', '--ros-args', '-r', '__ns:=/t_clock', '-p', 'use_sim_time:=true'])
node = WheelNode([sys.argv[1]])
clocks = [s for s in node.subscriptions if s.topic_name == '/clock']
msg = Clock()
msg.clock.sec, msg.clock.nanosec = 5, 250
node._sim_clock.on_clock(msg)
after_good = node.get_clock().now().nanoseconds
msg.clock.sec, msg.clock.nanosec = 0, 0  # no time: refused, the node clock keeps its time
node._sim_clock.on_clock(msg)
print(len(clocks), after_good, node.get_clock().now().nanoseconds, node.refusals.count())
node.destroy_node()
rclpy.try_shutdown()
"""


def test_a_wheel_on_sim_time_takes_clock_once_for_its_loop_and_its_node_clock(
        tmp_path: Path) -> None:
    """One /clock subscription serves the physics loop and the node's clock (rclpy's time
    source gave every wheel a second one: 100 more messages a second per wheel when paced);
    a /clock the wheel refuses reaches neither."""
    script = tmp_path / 'clock.py'
    script.write_text(ONE_CLOCK_SUBSCRIPTION, encoding='utf-8')
    out = subprocess.run([sys.executable, str(script), str(REPO / 'config' / 'wheel.yaml')],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.split()[-4:] == ['1', '5000000250', '5000000250', '1'], out.stdout


def test_a_reader_matched_after_the_first_answer_gets_it_while_the_clock_holds(
        probe: Probe, tmp_path: Path) -> None:
    """A paced spacecraft can match a wheel's writers after the wheel answered the first /clock
    (DDS announces its readers apart from its writers): the loop would hold at model time 0. So
    while no second cycle is due, a reader of `wrench` or `momentum` matched after the first
    period went out gets that period, once; other topics are not sent again."""
    ns = '/t_late'
    params = write_params(tmp_path, 'late.yaml', {'model': 'ideal'})
    joints = probe.collect(f'{ns}/joint_states', JointState)
    clock = probe.publisher('/clock', Clock)
    t0 = 1_000 * 1_000_000_000
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}', '-p',
                       'use_sim_time:=true'], tmp_path / 'late.log') as proc:
        assert wait_for(lambda: joints.matched() and clock.get_subscription_count() >= 1), \
            proc.output()
        probe.known_to(f'{ns}/wheel_node')
        clock.publish(Clock(clock=time_from_ns(t0)))
        assert wait_for(lambda: joints.snapshot()), proc.output()  # the first answer went out
        wrench = probe.collect(f'{ns}/wrench', WrenchStamped)
        momentum = probe.collect(f'{ns}/momentum', Vector3Stamped)
        for late in (wrench, momentum):
            assert wait_for(lambda c=late: [stamp_ns(m) for m in c.snapshot()] == [t0]), \
                proc.output()
        time.sleep(0.5)  # the wheel looks again every 0.1 s while it waits: nothing more comes
        assert [stamp_ns(m) for m in wrench.snapshot()] == [t0]
        assert [stamp_ns(m) for m in momentum.snapshot()] == [t0]
        assert [stamp_ns(m) for m in joints.snapshot()] == [t0]
