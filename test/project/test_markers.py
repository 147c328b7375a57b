"""The `ros` marker (test/conftest.py): `pytest -m "not ros"` runs the pure core without ROS 2."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO_ROOT, TEST_DIR, _NoRos, ros_reason


def test_the_pure_selection_collects_with_every_ros_import_refused() -> None:
    """`-m "not ros"` in a session where importing rclpy or a message package raises: every
    model test is there, no module that needs ROS 2 is, and none failed to import."""
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}  # a session of its own
    env['RW_ROS_BLOCK_ROS'] = '1'
    result = subprocess.run(
        [sys.executable, '-m', 'pytest', '--collect-only', '-q', '-p', 'no:cacheprovider',
         '-m', 'not ros'], cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    modules = {line.split('::')[0] for line in result.stdout.splitlines() if '::' in line}
    model = {p.relative_to(REPO_ROOT).as_posix() for p in (TEST_DIR / 'model').glob('test_*.py')
             if not ros_reason(p)}
    assert len(model) >= 15 and model <= modules, sorted(model - modules)
    ros = {p.relative_to(REPO_ROOT).as_posix() for p in TEST_DIR.rglob('test_*.py')
           if ros_reason(p)}
    assert 'test/nodes/test_wheel_node_start.py' in ros and not ros & modules, \
        sorted(ros & modules)


def test_the_blocker_refuses_ros_and_only_ros() -> None:
    finder = _NoRos()
    for name in ('rclpy', 'rclpy.node', 'std_msgs.msg', 'std_srvs', 'rcl_interfaces.srv'):
        with pytest.raises(ImportError, match='blocked'):
            finder.find_spec(name, None)
    for name in ('numpy', 'scipy.spatial', 'yaml', 'rosbags', 'rw_ros.model.wheel'):
        assert finder.find_spec(name, None) is None


@pytest.mark.parametrize('source, needs_ros', [
    ('import numpy\nfrom rw_ros.model import wheel\n', False),
    ('def f():\n    import rclpy\n', True),  # an import inside a function counts
    ('from sensor_msgs.msg import JointState\n', True),
    ('from node_helpers import wait_for\n', True),  # through a helper of test/
    ('from rw_ros.files import bags\n', True),  # through a module of the package
    ("CMD = ['python', '-m', 'rw_ros.nodes.wheel_node']\n", True),  # runs a node
    ("from rw_ros.nodes import stopping\n", False),  # the stop handler alone is no ROS
], ids=['model', 'lazy-rclpy', 'message', 'helper', 'package-module', 'node-program',
        'stopping'])
def test_a_module_needs_ros_by_what_it_imports(tmp_path: Path, source: str,
                                               needs_ros: bool) -> None:
    module = tmp_path / 'test_x.py'
    module.write_text(source, encoding='utf-8')
    assert (ros_reason(module) is not None) == needs_ros, ros_reason(module)


def test_this_session_marks_by_module(request: pytest.FixtureRequest) -> None:
    """Every collected test carries `ros` exactly when its module needs ROS 2."""
    for item in request.session.items:
        assert (item.get_closest_marker('ros') is not None) == bool(ros_reason(item.path)), \
            item.nodeid
