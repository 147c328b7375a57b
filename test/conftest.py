"""Test scaffolding: a ROS domain of its own per session, numpy warnings as errors, helpers."""

from __future__ import annotations

import os
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from rw_ros.domain import DOMAIN_IDS, claim_domain_id, lock_domain_id, release_domain_id

REPO_ROOT = Path(__file__).resolve().parent.parent


# The IDs ROS 2 accepts at all (the DDS port formula leaves the port range above 232).
VALID_DOMAIN_IDS = range(0, 233)
_domain_source = 'claimed'  # or 'from the environment'


def _exported_domain_id(text: str) -> int:
    """The ROS_DOMAIN_ID the user exported, locked for this session; a usage error if unusable.

    An exported ID is the user's choice (a domain kept free for tests, say), so the session runs
    in it. Two sessions in one domain would hear each other's nodes, so a second session with
    the same exported ID is refused, not silently shared.
    """
    try:
        domain_id = int(text)
    except ValueError:
        domain_id = -1
    if domain_id not in VALID_DOMAIN_IDS:
        raise pytest.UsageError(f'ROS_DOMAIN_ID={text!r}: ROS 2 accepts an integer from 0 to '
                                '232; unset it to let the session claim a free one')
    if not lock_domain_id(domain_id):
        raise pytest.UsageError(f'ROS_DOMAIN_ID={domain_id} (exported) is in use by another '
                                'rw_ros test session; export another, or unset it to let each '
                                'session claim a free one')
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
        domain_id = _exported_domain_id(exported)
    else:
        _domain_source = 'claimed'
        domain_id = claim_domain_id()
        if domain_id is None:
            raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is held by a test session')
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; conflicts with the line above
    # The ROS 2 wheels install share/ under the venv prefix; ament_index_python needs it listed.
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix, *prefixes])


def pytest_unconfigure(config: pytest.Config) -> None:
    """Release the session's domain lock."""
    release_domain_id()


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
