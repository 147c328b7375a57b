"""The Makefile in the environment of a sourced ROS 2 install: its own variables decide."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.skipif(shutil.which('make') is None, reason='GNU make is not installed')


def _make(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    """Run make in the repository with `env` added to this process's environment."""
    # Not the session's own choice of distribution (.ci/run exports RW_ROS_DISTRO=kilted).
    inherited = {k: v for k, v in os.environ.items() if k != 'RW_ROS_DISTRO'}
    return subprocess.run(['make', '--no-print-directory', *args], cwd=REPO_ROOT,
                          env={**inherited, **env}, capture_output=True, text=True, timeout=60)


def test_a_sourced_ros_distro_neither_chooses_nor_stops_the_build() -> None:
    """`ROS_DISTRO=humble` (what `source /opt/ros/humble/setup.bash` exports) is not ours."""
    result = _make('help', ROS_DISTRO='humble')
    assert result.returncode == 0, result.stderr
    assert '(ROS 2 jazzy)' in result.stdout


def test_rw_ros_distro_chooses_the_environment() -> None:
    """`RW_ROS_DISTRO=kilted` selects .venv-kilted; an unknown value is refused by its name."""
    result = _make('-n', '-B', 'venv', RW_ROS_DISTRO='kilted', ROS_DISTRO='humble')
    assert result.returncode == 0, result.stderr
    assert '.venv-kilted/bin/python' in result.stdout
    bad = _make('help', RW_ROS_DISTRO='humble')
    assert bad.returncode != 0
    assert 'RW_ROS_DISTRO=humble: expected jazzy (the default) or kilted' in bad.stderr


def test_a_sourced_pythonpath_does_not_reach_the_venv() -> None:
    """The recipes run without PYTHONPATH, which a sourced install points at its own rclpy."""
    probe = 'rw-ros-probe: ; @echo "PYTHONPATH=[$${PYTHONPATH-}]"'
    result = _make('--eval', probe, 'rw-ros-probe',
                   PYTHONPATH='/opt/ros/humble/lib/python3.10/site-packages')
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == 'PYTHONPATH=[]'
