"""What every verb of `rw-ros` shares: exit statuses, argument types, errors, how to type it."""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rw_ros.model.bounds import MAX_DURATION_S  # the longest run, as profiles and scenarios

USAGE_ERROR = 2
"""Exit status of a bad argument, parameter file, profile or input (as argparse's)."""
INTERRUPTED = 130
"""Exit status of an offline run ended by SIGINT or SIGTERM (128 + SIGINT, as a shell gives)."""



def finite_float(text: str) -> float:
    """Parse a finite float argument (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r}: expected a finite number')
    return value


def duration(text: str) -> float:
    """Parse a simulated duration, s: finite and at most MAX_DURATION_S (argparse type)."""
    value = finite_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f'{text!r}: at most {MAX_DURATION_S:g} s')
    return value


def positive_float(text: str) -> float:
    """Parse a finite float > 0 (argparse type)."""
    value = finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a number > 0')
    return value


def error(command: str, message: object) -> int:
    """Print `rw-ros COMMAND: error: MESSAGE` to stderr; the usage-error exit status."""
    print(f'rw-ros {command}: error: {message}', file=sys.stderr)
    return USAGE_ERROR


def quiet_stdout() -> None:
    """Point stdout at /dev/null, so that Python's exit flush does not report a broken pipe."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def command_name(argv0: str | None = None) -> str:
    """How to type this program here: `rw-ros` when PATH finds this very script, else its path
    (`.venv/bin/rw-ros` before `source .venv/bin/activate`), else `python -m rw_ros.cli`."""
    argv0 = sys.argv[0] if argv0 is None else argv0
    script = Path(argv0)
    on_path = shutil.which('rw-ros')
    if script.name != 'rw-ros' or not script.is_file():
        return f'{Path(sys.executable).name} -m rw_ros.cli'
    if on_path is not None and Path(on_path).resolve() == script.resolve():
        return 'rw-ros'
    try:
        return os.path.relpath(script)
    except ValueError:  # another drive
        return str(script)


def print_by_hand(commands: Sequence[str], note: str = '') -> None:
    """Print `rw-ros` commands as they can be typed here (see `command_name`)."""
    prog = command_name()
    print('  the same by hand:')
    for command in commands:
        print(f'    {prog} {command}')
    if note:
        print(f'  {note}')
    venv = Path(prog).parent.parent
    if prog != 'rw-ros' and (venv / 'pyvenv.cfg').is_file():
        print(f'  (or `source {venv}/bin/activate` first, then type `rw-ros ...`)')


def progress_bar(label: str = 'simulating') -> Any:
    """An offline run's progress bar (`ProgressBar`), which also ends the run, by
    KeyboardInterrupt, at the first row after a stop request.

    The signal handler raises KeyboardInterrupt outside imports (`stopping`), but a library's
    bare `except:` can still swallow it: a `rw-ros loop` SIGINTed about 0.5 s after its handler
    was in place (its heavy imports under way, beside a CPU hog) ran its 3000 s to the end,
    status 0, 1 time in 16, before the handler put its interrupt off during imports. The request
    itself is kept (`stopping.requested`), and every row looks at it.
    """
    from rw_ros.nodes import stopping
    from rw_ros.offline.simulate import ProgressBar

    class StopAwareBar(ProgressBar):
        def __call__(self, done: int, total: int) -> None:
            if stopping.requested():
                raise KeyboardInterrupt
            super().__call__(done, total)

    return StopAwareBar(label=label)
