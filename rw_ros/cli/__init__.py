"""The ``rw-ros`` command line (doc/interface.md): one module per verb, dispatched from here.

Offline, without ROS: `simulate`, `loop`, `campaign` (on Dask), `plot`, `demo`. Through ROS:
`record`, `launch`, `view`. Over a serial line or a pty: `nsp`.
Each verb's module (rw_ros/cli/<verb>.py) has `add_parser(commands)`, which declares its
arguments, and `run(args)`, which returns the exit status; rw_ros/cli/common.py holds what they
share.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from rw_ros import __version__
from rw_ros.cli import campaign, demo, launch, loop, nsp, plot, record, simulate, view
from rw_ros.cli.common import INTERRUPTED, USAGE_ERROR, command_name
from rw_ros.cli.demo import DEMO_PROFILE, LOOP_DEMO_DURATION_S
from rw_ros.cli.loop import LOOP_SETTLE_DEG
from rw_ros.nodes import stopping

__all__ = ['DEMO_PROFILE', 'INTERRUPTED', 'LOOP_DEMO_DURATION_S', 'LOOP_SETTLE_DEG',
           'USAGE_ERROR', 'build_parser', 'command_name', 'main']

# As the program: SIGINT and SIGTERM are recorded from here on, never a traceback (see main).
stopping.install_if_cli_program()

VERBS = (simulate, loop, campaign, plot, record, launch, view, demo, nsp)
"""The verbs' modules, in the order `rw-ros --help` lists them."""

STOPS_BY_ITSELF = ('record', 'launch', 'view')
"""Commands that end on SIGINT/SIGTERM as a node does: they close what they have, exit 0."""


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``rw-ros``."""
    parser = argparse.ArgumentParser(
        prog='rw-ros',
        description='Simulated satellite reaction wheel: simulate, loop, plot and demo run '
        'offline without ROS; record, launch and view (marked "(ROS)") run through ROS 2; nsp '
        'talks the NRWA-T6 protocol over a serial line or a wheel_node\'s pty.',
    )
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    commands = parser.add_subparsers(dest='command', metavar='COMMAND')
    for verb in VERBS:
        verb.add_parser(commands)
    parser.set_defaults(subcommands=commands.choices)  # name -> subparser, for its errors
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rw-ros`` with ``argv`` (default ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    try:
        args, unknown = parser.parse_known_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return USAGE_ERROR
        if unknown:  # reported by the verb's parser: `rw-ros simulate: error: ...`
            args.subcommands[args.command].error(
                f'unrecognized arguments: {" ".join(unknown)}')
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else USAGE_ERROR
    return _run_command(args)


def _run_command(args: argparse.Namespace) -> int:
    """Run the chosen command. As the program (stop handlers installed at import), `record` and
    `launch` see a signal as a request to stop, one that came before they started included;
    every other command is interrupted by the first signal, exit status 130, no traceback."""
    if not stopping.installed() or args.command in STOPS_BY_ITSELF:
        try:
            return args.handler(args)
        finally:
            stopping.ignore_from_now()  # the interpreter's finalization is not to be killed
    try:
        try:
            stopping.interrupt_from_now()
            return args.handler(args)
        finally:
            stopping.record_only()  # a signal after the command is done only recorded
    except KeyboardInterrupt:
        print(f'rw-ros {args.command}: interrupted', file=sys.stderr)
        return INTERRUPTED
    except Exception:
        # A KeyboardInterrupt raised inside a C extension's import (numpy's, of datetime) comes
        # out as that import's ImportError: after a stop signal, still an interruption.
        if not stopping.requested():
            raise
        print(f'rw-ros {args.command}: interrupted', file=sys.stderr)
        return INTERRUPTED
    finally:
        stopping.ignore_from_now()  # the interpreter's finalization is not to be killed
