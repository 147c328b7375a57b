"""The Makefile in the environment of a sourced ROS 2 install: its own variables decide."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]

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


def _hogs_of(output: str) -> list[int]:
    """The CPU hogs' process IDs that `make test-under-load` names."""
    line = next(x for x in output.splitlines() if 'CPU hogs beside the suite' in x)
    return [int(pid) for pid in line.split('(pids ', 1)[1].rstrip(')').split()]


def _running(pid: int) -> bool:
    """Whether a process runs (a zombie, ended but not yet reaped, does not)."""
    try:
        stat = Path(f'/proc/{pid}/stat').read_text(encoding='ascii')
    except OSError:
        return False
    return stat.rsplit(')', 1)[1].split()[0] != 'Z'


@pytest.mark.parametrize('pytest_args, passes', [('--version', True),
                                                 ('--no-such-option', False)],
                         ids=['passing', 'failing'])
def test_test_under_load_runs_the_suite_beside_hogs_and_always_stops_them(
        pytest_args: str, passes: bool) -> None:
    """Twice as many hogs as cores run while `make test` does; none is left when it ends, and
    the suite's status is the target's. (INSTALL_STAMP= : no reinstall from inside a test.)"""
    # The session's own distribution: its venv is the one a fresh clone has built (a Kilted run
    # has no .venv of Jazzy's).
    distro = os.environ.get('RW_ROS_DISTRO', 'jazzy')
    result = _make('test-under-load', f'PYTEST_ARGS={pytest_args}', 'INSTALL_STAMP=',
                   RW_ROS_DISTRO=distro)
    assert (result.returncode == 0) == passes, result.stdout + result.stderr
    hogs = _hogs_of(result.stdout)
    assert len(hogs) == 2 * len(os.sched_getaffinity(0))  # as nproc counts
    assert ('run 1 passed' in result.stdout) == passes
    deadline = time.monotonic() + 10.0  # a killed process may take a moment to be gone
    while any(map(_running, hogs)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [pid for pid in hogs if _running(pid)]
