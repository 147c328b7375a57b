"""Every node answers `--help` and `-h` with its usage and every parameter, and starts nothing."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.spacecraft import SPACECRAFT
from rw_ros.model.wheel.parameters import WHEEL

NODES = {'wheel_node': WHEEL, 'spacecraft_node': SPACECRAFT,
         'attitude_controller_node': CONTROLLER}


@pytest.mark.parametrize('flag', ['--help', '-h'])
@pytest.mark.parametrize('node', sorted(NODES))
def test_help_prints_usage_and_every_parameter(node: str, flag: str) -> None:
    """Exit 0, the usage first, every declared parameter listed, a pointer to doc/, no ROS."""
    out = subprocess.run([sys.executable, '-m', f'rw_ros.nodes.{node}', flag],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f'usage: {node} [--ros-args')
    assert 'doc/interface.md' in out.stdout
    listed = {line.split(' = ', 1)[0].strip() for line in out.stdout.splitlines()
              if line.startswith('  ') and line[2] != ' ' and ' = ' in line}
    assert listed == set(NODES[node].specs)
    assert out.stderr == '', out.stderr  # no ROS log line: nothing started
