"""Every node answers `--help` and `-h` with its usage and every parameter, and starts nothing."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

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


def _help(node: str) -> str:
    out = subprocess.run([sys.executable, '-m', f'rw_ros.nodes.{node}', '--help'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.mark.parametrize('node', sorted(NODES))
def test_help_lists_the_topics_and_points_to_a_doc_that_is_there(node: str) -> None:
    """The topics the node publishes and takes, from its own lists; the doc it names exists."""
    import importlib

    module = importlib.import_module(f'rw_ros.nodes.{node}')
    text = _help(node)
    topics = text.split(f'{node}: topics', 1)[1].split(f'{node}: parameters', 1)[0]
    assert 'publishes:' in topics and 'subscribes:' in topics
    published = {'wheel_node': lambda: list(module.TELEMETRY_TOPICS),
                 'spacecraft_node': lambda: [name for name, _ in module.PUBLISHED],
                 'attitude_controller_node': lambda: ['control_torque', 'attitude_error']}[node]()
    for topic in [*published, '/diagnostics']:
        assert topic in topics, topic
    if node == 'wheel_node':
        assert all(topic in topics for topic in module.COMMAND_TOPICS)
    doc = next(line.split(': ', 1)[1] for line in text.splitlines()
               if line.startswith('Topics, units and the parameters below: '))
    assert doc.endswith('doc/interface.md') and Path(doc).is_file(), doc

