"""SIGINT and SIGTERM as a request to stop, never an exception: for every node's main.

Standard library only, so that a node module can install it before its heavy imports (rclpy takes
a few tenths of a second to import): a signal at any moment from then on is recorded, and the
node's main loop stops cleanly at its next look. Nothing here raises KeyboardInterrupt, so a
signal can no longer interrupt rclpy in the middle of a wait set or a `take_message`, and a
second signal while stopping is just recorded again.

The one moment no handler of a process's own can cover is its start: from the exec to the first
import of rw_ros (the interpreter's start-up and its .pth files, among them the ROS wheels'
bootstrapper, which re-executes the interpreter once), a stop signal meets the disposition the
process inherited. From a script's `&` that is SIG_IGN: the signal is discarded and the node runs
on for good (issue 18: a wheel_node SIGINTed in its first seconds under load); from a terminal it
is Python's default, a KeyboardInterrupt traceback. A launcher closes that window with
`hold_in_child` (the child starts with the stop signals blocked, so the kernel keeps one pending)
and `install` unblocks them once the handlers are in place, so a held signal arrives then.
rw_ros's launchers (`rw-ros launch`, `make demo`) do that for every process they start.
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

from rw_ros.interface.names import NODE_MODULES, NODE_PROGRAMS

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
TEARDOWN_LIMIT_S = 5.0
"""Longest a node may take from a stop request to its exit before the watchdog ends it, s."""
CLI_PROGRAM = ('rw-ros', 'rw_ros.cli')
"""The command line's script name and module."""

# Plain objects only: the handler runs between two bytecodes of the main thread, which may be
# holding any lock at that moment (an Event's among them), so it takes none.
_received: list[int] = []
_asked: list[bool] = []
_installed = False


_exit_at_once: list[bool] = []


def _handler(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    if _exit_at_once:  # nothing started yet that a teardown would close: end now, status 0
        # os._exit, not SystemExit: the handler runs inside whatever import is under way, and
        # a bare `except:` there would swallow SystemExit (the process then ran on for seconds).
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        os._exit(0)


_interrupted: list[bool] = []
RETRY_S = 0.02
"""How soon an interruption put off by an import is tried again, s (SIGALRM)."""


def _importing(frame: FrameType | None) -> bool:
    """Whether the interrupted main thread is inside an import (importlib's frames on it)."""
    while frame is not None:
        if frame.f_code.co_filename.startswith('<frozen importlib'):
            return True
        frame = frame.f_back
    return False


def _interrupt_when_safe(frame: FrameType | None) -> None:
    """Raise KeyboardInterrupt once, outside any import; inside one, try again in RETRY_S.

    Raised inside an import it can be lost: importlib's module-lock weakref callback reports an
    exception as "ignored" (a traceback on stderr, the run goes on: issue 18, a `rw-ros simulate`
    SIGTERMed at 0.4 s), and an extension's import turns it into an ImportError. An interval
    timer, not a thread, does the retry: the handler may not take a lock (see above).
    """
    if _interrupted:  # later signals only recorded: they must not interrupt the unwinding
        return
    if _importing(frame):
        signal.setitimer(signal.ITIMER_REAL, RETRY_S)
        return
    _interrupted.append(True)
    raise KeyboardInterrupt


def _interrupting_handler(signum: int, frame: FrameType | None) -> None:
    _received.append(signum)
    _interrupt_when_safe(frame)


def _retry_handler(signum: int, frame: FrameType | None) -> None:
    _interrupt_when_safe(frame)


def install() -> None:
    """Turn SIGINT and SIGTERM into a stop request from now on (main thread only; idempotent).

    Then unblocks them: a signal a launcher held pending (`hold_in_child`) is delivered now.
    """
    global _installed
    if _installed or threading.current_thread() is not threading.main_thread():
        return
    for sig in STOP_SIGNALS:
        signal.signal(sig, _handler)
    _installed = True
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)


def hold_in_child() -> None:
    """A `preexec_fn`: the child starts with SIGINT and SIGTERM blocked, so that one sent before
    its `install` stays pending (the kernel keeps a blocked signal, even an ignored one) instead
    of meeting an inherited SIG_IGN or Python's KeyboardInterrupt."""
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


def ignore_from_now() -> None:
    """At the program's very end: SIGINT and SIGTERM ignored (if `install` ran; main thread).

    Python's finalization puts the default action back for every signal that has a Python
    handler, so a signal during it (a second Ctrl-C, launch_ros' SIGTERM) would kill the process
    (status -2 or -15) after its teardown went well; an ignored one is left ignored.
    """
    if _installed and threading.current_thread() is threading.main_thread():
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        for sig in STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)


def record_only() -> None:
    """Back from `interrupt_from_now` to recording the signals only (main thread only)."""
    if threading.current_thread() is threading.main_thread():
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, signal.SIG_DFL)
        for sig in STOP_SIGNALS:
            signal.signal(sig, _handler)


def interrupt_from_now() -> None:
    """For an offline run: the first SIGINT/SIGTERM raises KeyboardInterrupt (exit status 130),
    at once if one has already arrived; later ones are only recorded (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return
    signal.signal(signal.SIGALRM, _retry_handler)
    for sig in STOP_SIGNALS:
        signal.signal(sig, _interrupting_handler)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)
    if requested() and not _interrupted:
        _interrupted.append(True)
        raise KeyboardInterrupt


def running_a_node_program(cli: bool = False) -> bool:
    """Whether this process runs a node as its program: its script, or `python -m` its module
    (`cli`: whether it runs the `rw-ros` command line instead)."""
    scripts = (CLI_PROGRAM[0],) if cli else NODE_PROGRAMS
    modules = {CLI_PROGRAM[1]} if cli else set(NODE_MODULES.values())
    if sys.argv and Path(sys.argv[0]).stem in scripts and sys.argv[0] != '-m':
        return True
    argv = list(getattr(sys, 'orig_argv', ()))
    return any(a == '-m' and b in modules for a, b in zip(argv, argv[1:], strict=False))


def install_if_node_program() -> None:
    """Install now if this process runs a node program (rw_ros.nodes does, when imported).

    Until `now_running`, a stop request ends the process at once with status 0: under load the
    imports before ROS starts take seconds, and there is nothing to tear down yet.
    """
    if running_a_node_program():
        _exit_at_once.append(True)
        install()


def now_running() -> None:
    """From now on a stop request is only recorded, for the program's loop to see and tear down
    what it has started (`requested`); before, a node program exits at once."""
    _exit_at_once.clear()


def install_if_cli_program() -> None:
    """Install now if this process runs `rw-ros` (rw_ros.cli does, when imported)."""
    if running_a_node_program(cli=True):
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
