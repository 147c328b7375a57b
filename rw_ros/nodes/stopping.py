"""SIGINT and SIGTERM as a request to stop, never an exception: for every node's main.

Standard library only, so that a node module can install it before its heavy imports (rclpy takes
a few tenths of a second to import): a signal at any moment from then on is recorded, and the
node's main loop stops cleanly at its next look. Nothing here raises KeyboardInterrupt, so a
signal can no longer interrupt rclpy in the middle of a wait set or a `take_message`, and a
second signal while stopping is just recorded again.
"""

from __future__ import annotations

import faulthandler
import os
import signal
import sys
import threading
import time
from pathlib import Path
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
TEARDOWN_LIMIT_S = 5.0
"""Longest a node may take from a stop request to its exit before the watchdog ends it, s."""
NODE_PROGRAMS = ('wheel_node', 'spacecraft_node', 'attitude_controller_node')
"""The node programs (script names, and module names under rw_ros.nodes)."""

# Plain objects only: the handler runs between two bytecodes of the main thread, which may be
# holding any lock at that moment (an Event's among them), so it takes none.
_received: list[int] = []
_asked: list[bool] = []
_installed = False


def _handler(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)


def install() -> None:
    """Turn SIGINT and SIGTERM into a stop request from now on (main thread only; idempotent)."""
    global _installed
    if _installed or threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    _installed = True


def running_a_node_program() -> bool:
    """Whether this process runs a node as its program: its script, or `python -m` its module."""
    if sys.argv and Path(sys.argv[0]).stem in NODE_PROGRAMS and sys.argv[0] != '-m':
        return True
    argv = list(getattr(sys, 'orig_argv', ()))
    return any(a == '-m' and b in {f'rw_ros.nodes.{n}' for n in NODE_PROGRAMS}
               for a, b in zip(argv, argv[1:], strict=False))


def install_if_node_program() -> None:
    """Install now if this process runs a node program (rw_ros.nodes does, when imported)."""
    if running_a_node_program():
        install()


def installed() -> bool:
    """Whether the stop handlers are in place."""
    return _installed


def requested() -> bool:
    """Whether SIGINT or SIGTERM has arrived since install (or `request` was called)."""
    return bool(_received or _asked)


def request() -> None:
    """Ask for a stop as a signal would (for a node that must end on its own)."""
    _asked.append(True)


def wait(timeout_s: float, poll_s: float = 0.02) -> bool:
    """Wait up to timeout_s for a stop request; whether one came."""
    deadline = time.monotonic() + timeout_s
    while not requested() and time.monotonic() < deadline:
        time.sleep(poll_s)
    return requested()


def received() -> tuple[int, ...]:
    """The signals received so far, in order."""
    return tuple(_received)


def start_watchdog(limit_s: float = TEARDOWN_LIMIT_S, poll_s: float = 0.1) -> threading.Thread:
    """Bound the time from a stop request to the exit: after limit_s (s) print every thread's
    stack to stderr and end the process with status 0.

    A node's own teardown takes a few tenths of a second; once, in CI, a wheel_node under load
    did not exit within 15 s of SIGTERM (its launch killed it) and left no trace. The stacks say
    where such a teardown hangs; the process still ends as it was asked to.
    """
    def watch() -> None:
        while not requested():
            time.sleep(poll_s)
        time.sleep(limit_s)
        os.write(2, f'[WARN] teardown took over {limit_s:g} s after the stop request: '
                    'ending the process; every thread\'s stack follows\n'.encode())
        faulthandler.dump_traceback(file=sys.stderr, all_threads=True)
        os._exit(0)

    thread = threading.Thread(target=watch, name='stop_watchdog', daemon=True)
    thread.start()
    return thread
