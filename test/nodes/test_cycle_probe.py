"""The benchmarks' cycle probe (issue 23.3) in a real wheel_node: RW_ROS_CYCLE_PROBE makes the
node write, per published cycle, when it was due, when it woke, when its physics was done and when
its messages were handed over; the rows are the node's grid, in order, each time after the last."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from node_helpers import Probe, WheelProcess, wait_for, write_params
from sensor_msgs.msg import JointState

from rw_ros.nodes.conversions import cycle_offset_ns
from rw_ros.nodes.cycle_probe import PROBE_ENV, load

NS = '/t_probe'
RATE = 100.0


def test_the_probe_writes_every_cycle_of_the_grid_in_order(tmp_path: Path) -> None:
    params = write_params(tmp_path, 'wheel.yaml', {'publish_rate': RATE})
    out = tmp_path / 'probe.npy'
    probe = Probe('test_cycle_probe')
    states = probe.collect(f'{NS}/joint_states', JointState)
    proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={NS}'], tmp_path / 'n.log',
                        env={**os.environ, PROBE_ENV: str(out)})
    try:
        assert wait_for(lambda: len(states.snapshot()) >= 20), proc.output()
    finally:
        assert proc.stop() == 0, proc.output()
        probe.close()
    c = load(out)
    due = c['due_ns']
    # cycles 1, 2, ... of one grid (cycle 0, the initial state, is published before the loop)
    assert due.size >= 19
    k = np.arange(1, due.size + 1)
    base = int(due[0]) - cycle_offset_ns(1, RATE)
    assert list(due - base) == [cycle_offset_ns(int(j), RATE) for j in k]
    assert np.all(c['woke_ns'] >= due)
    assert np.all(c['computed_ns'] >= c['woke_ns'])
    assert np.all(c['published_ns'] >= c['computed_ns'])
    assert np.all(np.diff(c['published_ns']) >= 0)
