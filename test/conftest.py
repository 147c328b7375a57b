"""Test scaffolding: a ROS domain of its own per session, numpy warnings as errors, helpers."""

from __future__ import annotations

import fcntl
import os
import shutil
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent

# ROS_DOMAIN_IDs whose DDS ports stay below Linux's ephemeral range: 0-101, without 0, the
# default that every other ROS process on the machine uses.
DOMAIN_IDS = range(1, 102)
# The IDs ROS 2 accepts at all (the DDS port formula leaves the port range above 232).
VALID_DOMAIN_IDS = range(0, 233)
_LOCK_DIR = Path(tempfile.gettempdir(), 'rw_ros_test_domains')
_domain_lock = None  # the open lock file, held for the whole session
_domain_source = 'claimed'  # or 'from the environment'


def _lock(domain_id: int):  # noqa: ANN202 - an open file, or None if another session holds it
    """Take the session's exclusive lock on `domain_id` (released when the process ends)."""
    _LOCK_DIR.mkdir(exist_ok=True)
    lock = open(_LOCK_DIR / f'{domain_id}.lock', 'w')  # held open all session
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return None
    return lock


def _claim_domain_id() -> int:
    """Return a ROS_DOMAIN_ID that no other running rw_ros test session holds.

    Each session takes an exclusive lock on a file per domain ID, starting at one derived from
    its PID; the operating system releases the lock when the session's process ends.
    """
    global _domain_lock
    start = os.getpid() % len(DOMAIN_IDS)
    for i in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + i) % len(DOMAIN_IDS)]
        lock = _lock(domain_id)
        if lock is not None:
            _domain_lock = lock
            return domain_id
    raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is held by a test session')


def _exported_domain_id(text: str) -> int:
    """The ROS_DOMAIN_ID the user exported, locked for this session; a usage error if unusable.

    An exported ID is the user's choice (a domain kept free for tests, say), so the session runs
    in it. Two sessions in one domain would hear each other's nodes, so a second session with
    the same exported ID is refused, not silently shared.
    """
    global _domain_lock
    try:
        domain_id = int(text)
    except ValueError:
        domain_id = -1
    if domain_id not in VALID_DOMAIN_IDS:
        raise pytest.UsageError(f'ROS_DOMAIN_ID={text!r}: ROS 2 accepts an integer from 0 to '
                                '232; unset it to let the session claim a free one')
    lock = _lock(domain_id)
    if lock is None:
        raise pytest.UsageError(f'ROS_DOMAIN_ID={domain_id} (exported) is in use by another '
                                'rw_ros test session; export another, or unset it to let each '
                                'session claim a free one')
    _domain_lock = lock
    return domain_id


def pytest_configure(config: pytest.Config) -> None:
    """Set the ROS environment before any test module imports rclpy; subprocesses inherit it.

    An exported ROS_DOMAIN_ID is used as it is; without one the session claims a free ID in
    1-101, so that parallel sessions (and the machine's other ROS processes, in domain 0) do not
    hear each other.
    """
    global _domain_source
    exported = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if exported:
        _domain_source = 'from the environment'
        os.environ['ROS_DOMAIN_ID'] = str(_exported_domain_id(exported))
    else:
        _domain_source = 'claimed'
        os.environ['ROS_DOMAIN_ID'] = str(_claim_domain_id())
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; conflicts with the line above
    # The ROS 2 wheels install share/ under the venv prefix; ament_index_python needs it listed.
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix, *prefixes])


def pytest_unconfigure(config: pytest.Config) -> None:
    """Release the session's domain lock (closing the file ends the lock)."""
    global _domain_lock
    if _domain_lock is not None:
        _domain_lock.close()
        _domain_lock = None


def pytest_report_header(config: pytest.Config) -> str:
    """Show the ROS environment of the session in pytest's header."""
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} ({_domain_source}) "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
        f'python={sys.prefix}'
    )


@pytest.fixture(autouse=True)
def numpy_errors_raise() -> Iterator[None]:
    """Make numpy's floating-point warnings errors in every test (in this process).

    Division by zero, overflow and invalid operations raise FloatingPointError; underflow stays
    ignored as numpy's default, since a result rounding to zero is not a fault.
    """
    with np.errstate(divide='raise', over='raise', invalid='raise', under='ignore'):
        yield


# Source-tree entries that are not part of the package (environments, build output, caches).
_NOT_PACKAGE = ('.git', '.venv*', 'build', 'install', 'log', 'out', 'dist', '*.egg-info',
                '__pycache__', '.pytest_cache', '.ruff_cache')


def copy_package(destination: Path) -> Path:
    """Copy the package's source tree to ``destination`` (created) and return it."""
    shutil.copytree(REPO_ROOT, destination, ignore=shutil.ignore_patterns(*_NOT_PACKAGE))
    return destination


@pytest.fixture(scope='session')
def package_copy() -> Callable[[Path], Path]:
    """Return :func:`copy_package`, to build the package away from the shared source tree."""
    return copy_package


@pytest.fixture(scope='session')
def repo_root() -> Path:
    """Return the root of the source tree."""
    return REPO_ROOT
