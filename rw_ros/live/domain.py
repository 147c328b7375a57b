"""A ROS_DOMAIN_ID of its own for a test session or a demo, by a lock file per domain ID.

Two test sessions, or a test session and `rw-ros demo`, on one domain would hear each other's
topics (and `/clock`). Each takes an exclusive `flock` on one file per domain ID in a shared
folder, starting at an ID derived from its PID; the operating system releases the lock when the
process ends. The IDs stay below Linux's ephemeral port range and leave out 0, the default that
every other ROS process on the machine uses.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from pathlib import Path
from typing import IO

DOMAIN_IDS = range(1, 102)
"""The ROS_DOMAIN_IDs handed out (DDS ports below the ephemeral range, not the default 0)."""
LOCK_DIR = Path(tempfile.gettempdir(), 'rw_ros_test_domains')
"""One `<id>.lock` file per domain ID, shared by every rw_ros test session and demo."""

_held: IO[str] | None = None  # the lock of this process, open until it ends or releases


def claim_domain_id() -> int | None:
    """Lock and return a domain ID that no other rw_ros process holds (None if all are held).

    One per process: a second call returns the ID already held.
    """
    global _held
    if _held is not None:
        return int(Path(_held.name).stem)
    LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_IDS)
    for i in range(len(DOMAIN_IDS)):
        domain_id = DOMAIN_IDS[(start + i) % len(DOMAIN_IDS)]
        lock = open(LOCK_DIR / f'{domain_id}.lock', 'w')  # noqa: SIM115 - held open
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        _held = lock
        return domain_id
    return None


def lock_domain_id(domain_id: int) -> bool:
    """Lock a given domain ID (one the user exported) for this process; False if another rw_ros
    process holds it. Afterwards `claim_domain_id()` returns it."""
    global _held
    if _held is not None:
        return int(Path(_held.name).stem) == domain_id
    LOCK_DIR.mkdir(exist_ok=True)
    lock = open(LOCK_DIR / f'{domain_id}.lock', 'w')  # noqa: SIM115 - held open
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.close()
        return False
    _held = lock
    return True


def release_domain_id() -> None:
    """Give the domain ID back (closing the file ends the lock)."""
    global _held
    if _held is not None:
        _held.close()
        _held = None


def use_free_domain() -> int | None:
    """Keep ROS_DOMAIN_ID if set; else claim a free one and set it (local discovery only).

    Call before rclpy starts; child processes inherit the environment. None if every ID is held.
    """
    if 'ROS_DOMAIN_ID' in os.environ:
        return int(os.environ['ROS_DOMAIN_ID'])
    domain_id = claim_domain_id()
    if domain_id is not None:
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    return domain_id
