"""rw-ros simulate --replay: a recorded session rerun offline, against the live telemetry."""

from __future__ import annotations

import signal
import time
from pathlib import Path

import numpy as np
import pytest
from node_helpers import Probe, WheelProcess, record_command, wait_for, write_params
from sensor_msgs.msg import JointState

from rw_ros.cli import main
from rw_ros.files import bags
from rw_ros.interface import telemetry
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


def test_replayed_session_matches_the_live_wheel(tmp_path: Path) -> None:
    params = write_params(tmp_path, 'live.yaml', {'model': 'ideal', 'wheel.inertia': INERTIA,
                                                  'publish_rate': RATE})
    out = tmp_path / 'session'
    probe = Probe('replay_probe')
    try:
        with WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw4'],
                          tmp_path / 'wheel.log'):
            recorder = WheelProcess([], tmp_path / 'rec.log', command=record_command(out))
            try:
                pub = probe.publisher('/rw4/cmd/torque')
                assert wait_for(lambda: '+ /rw4/cmd/torque [' in recorder.output()), \
                    recorder.output()
                joints = probe.collect('/rw4/joint_states', JointState)
                probe.handshake(pub, 2)  # the wheel and the recorder, each on its side
                heard = len(joints.snapshot())
                for value in COMMANDS:
                    probe.send('/rw4/cmd/torque', value)
                    time.sleep(0.7)  # the commands' spacing
                # The bag must hold over two seconds of cycles: wait for the wheel to publish
                # three from here (not for a time, which under load is fewer cycles).
                assert wait_for(lambda: len(joints.snapshot()) - heard > 3 * RATE), \
                    recorder.output()
            finally:
                assert recorder.stop(signal.SIGINT, timeout=20.0) == 0, recorder.output()
    finally:
        probe.close()
    bag = bags.open_bag(out)
    assert [c[2] for c in telemetry.commands(bag.messages, '/rw4')] == list(COMMANDS)
    live = telemetry.wheel_columns(bag.messages, '/rw4')
    assert main(['simulate', '--params-file', str(params), '--node', '/rw4/wheel_node',
                 '--replay', str(out), '--out', str(tmp_path / 'replay.csv')]) == 0
    replay = read_csv_columns(tmp_path / 'replay.csv')
    n = min(len(live['speed']), len(replay['speed']))
    assert n > 2 * RATE
    # Node and recorder hear each command at slightly different times; each applies it within a
    # telemetry cycle of the other, so the speeds differ by at most |Δτ| · (one period) / I per
    # command change (with a second period of slack for a busy machine).
    steps = np.abs(np.diff([0.0, *COMMANDS]))
    tolerance = float(np.sum(steps)) * 2.0 / RATE / INERTIA
    error = np.max(np.abs(live['speed'][:n] - replay['speed'][:n]))
    assert error <= tolerance, (error, tolerance)
    np.testing.assert_allclose(replay['speed'][n - 1], live['speed'][n - 1], atol=tolerance)
