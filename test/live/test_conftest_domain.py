"""The test sessions' ROS domain: an exported ROS_DOMAIN_ID is used, else one is claimed."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import VALID_DOMAIN_IDS

from rw_ros.live.domain import LOCK_DIR as _LOCK_DIR

REPO_ROOT = Path(__file__).resolve().parents[2]


def _session(domain_id: str | None) -> subprocess.CompletedProcess[str]:
    """Collect one small test module in a new pytest session; its header names its domain."""
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    if domain_id is not None:
        env['ROS_DOMAIN_ID'] = domain_id
    return subprocess.run(
        [sys.executable, '-m', 'pytest', '--collect-only', '-p', 'no:cacheprovider',
         'test/project/test_makefile.py'], cwd=REPO_ROOT, env=env, capture_output=True, text=True,
        timeout=120)


def _free_id() -> int:
    """A domain ID above the claimed range that no session holds right now."""
    _LOCK_DIR.mkdir(exist_ok=True)
    for domain_id in range(232, 101, -1):
        with open(_LOCK_DIR / f'{domain_id}.lock', 'w') as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                continue
            return domain_id  # closing the file releases the lock for the session under test
    pytest.fail('no free domain ID above 101')


def test_an_exported_domain_id_is_used() -> None:
    """A session started with ROS_DOMAIN_ID exported runs in that domain and says so."""
    domain_id = _free_id()
    result = _session(str(domain_id))
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'ROS_DOMAIN_ID={domain_id} (from the environment)' in result.stdout


def test_without_an_exported_id_a_free_one_is_claimed() -> None:
    """Unset, the session claims an ID of its own in 1-101."""
    result = _session(None)
    assert result.returncode == 0, result.stdout + result.stderr
    line = next(x for x in result.stdout.splitlines() if x.startswith('ROS_DOMAIN_ID='))
    domain_id = int(line.split('=', 1)[1].split()[0])
    assert 1 <= domain_id <= 101 and '(claimed)' in line
    assert str(domain_id) != os.environ['ROS_DOMAIN_ID']  # this session holds its own


def test_an_exported_id_in_use_or_invalid_is_refused_by_name() -> None:
    """This session's own ID is held: a second session exporting it is refused, as is 'abc'."""
    held = _session(os.environ['ROS_DOMAIN_ID'])
    assert held.returncode != 0
    assert 'is in use by another rw_ros test session' in held.stderr
    for bad in ('abc', str(VALID_DOMAIN_IDS.stop)):
        result = _session(bad)
        assert result.returncode != 0
        assert 'ROS 2 accepts an integer from 0 to 232' in result.stderr, result.stderr
