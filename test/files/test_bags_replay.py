"""rw-ros simulate --replay: a recorded session rerun offline, against the live telemetry."""

from __future__ import annotations

import signal
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import (
    Collector,
    HeldClock,
    Probe,
    WheelProcess,
    record_command,
    status_values,
    wait_for,
    write_params,
)
from sensor_msgs.msg import JointState

from rw_ros.cli import main
from rw_ros.files import bags
from rw_ros.interface import telemetry
from rw_ros.nodes.conversions import time_from_ns
from rw_ros.offline.simulate import cycle_zero_ns
from rw_ros.plots.plot import read_csv_columns

INERTIA = 0.031
RATE = 100.0
COMMANDS = (0.03, -0.05, 0.02)


def test_replay_of_a_simulated_bag_is_exact(tmp_path: Path) -> None:
    params = write_params(tmp_path, 'w.yaml', {'model': 'proposed', 'friction.coulomb': 0.002,
                                               'imbalance.static': 15e-6})
    profile = tmp_path / 'p.csv'
    profile.write_text('time,value\n0.0,0.05\n0.737,-0.02\n1.5,0.0\n', encoding='utf-8')
    common = ['simulate', '--params-file', str(params), '--node', '/rw1/wheel_node']
    assert main([*common, '--duration', '2', '--profile', str(profile),
                 '--out', str(tmp_path / 'live.csv')]) == 0
    assert main([*common, '--duration', '2', '--profile', str(profile),
                 '--out', str(tmp_path / 'live')]) == 0
    assert main([*common, '--replay', str(tmp_path / 'live'),
                 '--out', str(tmp_path / 'replay.csv')]) == 0
    assert (tmp_path / 'replay.csv').read_text() == (tmp_path / 'live.csv').read_text()


def test_replay_needs_the_wheel_in_the_bag(tmp_path: Path,
                                           capsys: pytest.CaptureFixture) -> None:
    params = write_params(tmp_path, 'w.yaml', {'model': 'ideal'})
    assert main(['simulate', '--params-file', str(params), '--node', '/rw1/wheel_node',
                 '--duration', '0.1', '--torque', '0.01', '--out', str(tmp_path / 'b')]) == 0
    capsys.readouterr()
    assert main(['simulate', '--params-file', str(params), '--node', '/rw7/wheel_node',
                 '--replay', str(tmp_path / 'b'), '--out', str(tmp_path / 'r.csv')]) == 2
    err = capsys.readouterr().err
    assert 'no /rw7/joint_states' in err and '/rw1' in err and len(err.splitlines()) == 1
    assert not (tmp_path / 'r.csv').exists()


def _received(status: Collector) -> int:
    """The recorder's count of messages received, from its newest status (-1: none yet)."""
    last = status.last()
    return int(status_values(last)['received']) if last is not None else -1


def test_replayed_session_matches_the_live_wheel(tmp_path: Path) -> None:
    """The wheel and the recorder on one clock that the test holds while each command goes out.

    Both hear a command at the same instant of that clock (time stands still until the recorder
    counts it), so the bag's receive time is the time the wheel applied it, however late either
    process ran: the replay reproduces the live speeds to rounding.
    """
    params = write_params(tmp_path, 'live.yaml', {'model': 'ideal', 'wheel.inertia': INERTIA,
                                                  'publish_rate': RATE})
    out = tmp_path / 'session'
    probe = Probe('replay_probe')
    clock = HeldClock(probe, period_ns=round(1e9 / RATE))
    try:
        with WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw4',
                           '-p', 'use_sim_time:=true'], tmp_path / 'wheel.log'):
            recorder = WheelProcess([], tmp_path / 'rec.log',
                                    command=record_command(out, '--use-sim-time'))
            try:
                _run_session(probe, clock, recorder)
            finally:
                clock.stop()
                assert recorder.stop(signal.SIGINT, timeout=20.0) == 0, recorder.output()
    finally:
        probe.close()
    bag = bags.open_bag(out)
    assert [c[2] for c in telemetry.commands(bag.messages, '/rw4')] == list(COMMANDS)
    assert main(['simulate', '--params-file', str(params), '--node', '/rw4/wheel_node',
                 '--replay', str(out), '--out', str(tmp_path / 'replay.csv')]) == 0
    replay = read_csv_columns(tmp_path / 'replay.csv')
    # The recorder may have matched the wheel's telemetry a few cycles after cycle 0: rows are
    # compared by the wheel's cycle number, from its status's model time.
    t0 = cycle_zero_ns(bag.messages['/rw4/status'], -1)
    live = {round((telemetry.stamp_ns(m) - t0) * RATE * 1e-9): m.velocity[0]
            for _, m in bag.messages['/rw4/joint_states']}
    assert t0 >= 0 and len(live) > 2 * RATE and max(live) < len(replay['speed'])
    cycles = sorted(live)
    np.testing.assert_allclose(replay['time'][cycles], np.array(cycles) / RATE, atol=1e-12)
    np.testing.assert_allclose(replay['speed'][cycles], [live[k] for k in cycles],
                               rtol=0.0, atol=1e-12)


def _run_session(probe: Probe, clock: HeldClock, recorder: WheelProcess) -> None:
    """Time held at each command until the recorder has it, then 0.7 s of ticks; 1 s to end."""
    pub = probe.publisher('/rw4/cmd/torque')
    assert wait_for(lambda: '+ /rw4/cmd/torque [' in recorder.output()), recorder.output()
    joints = probe.collect('/rw4/joint_states', JointState)
    status = probe.collect('/rw_ros_record/status', DiagnosticArray)
    assert wait_for(lambda: clock.subscribers() >= 2 and joints.matched()), recorder.output()
    probe.handshake(pub, 2)  # the wheel and the recorder, each on its side
    probe.known_to('/rw4/wheel_node')  # and the wheel has matched the joint_states reader
    assert clock.hold(joints.snapshot), recorder.output()  # cycle 0, heard
    for value in COMMANDS:
        # Both processes at the current time first: the wheel has published its cycle, the
        # recorder stamped a status at it (a tick lost or not yet taken would date the command
        # a cycle early in one of them).
        now = time_from_ns(clock.now_ns)
        assert clock.hold(lambda t=now: joints.last().header.stamp == t
                          and status.last() is not None and status.last().header.stamp == t), \
            recorder.output()
        before = _received(status)
        probe.send('/rw4/cmd/torque', value)
        assert clock.hold(lambda n=before: _received(status) > n), recorder.output()
        clock.advance(0.7)
    clock.advance(1.0)
    assert clock.hold(lambda: joints.last().header.stamp == time_from_ns(clock.now_ns)), \
        recorder.output()
