"""The ``rw-ros`` command line: simulate, plot and demo (simulate and plot are placeholders)."""

from __future__ import annotations

import argparse
import importlib.util
import sys
from collections.abc import Sequence

from rw_ros import __version__
from rw_ros.resources import share_location

ABOUT = (
    'rw_ros simulates a satellite reaction wheel for ROS 2: the ideal, near-ideal and proposed '
    'wheel models as a node that takes torque, current or speed commands and publishes wheel '
    'telemetry and the wrench it exerts on the spacecraft, with a spacecraft attitude node, an '
    'attitude controller and this ROS-free command line.'
)

# (module, what it is), in the order the project builds them; `demo` reports which exist.
COMPONENTS = (
    ('rw_ros.model', 'physics core (numpy/scipy, no ROS)'),
    ('rw_ros.nodes.wheel_node', 'wheel_node'),
    ('rw_ros.nodes.spacecraft_node', 'spacecraft_node'),
    ('rw_ros.nodes.attitude_controller_node', 'attitude_controller_node'),
)

NOT_IMPLEMENTED = 2
"""Exit status of a subcommand that is not implemented yet (as for a usage error)."""


def _module_exists(name: str) -> bool:
    """Return whether module ``name`` can be found, without importing it."""
    try:
        return importlib.util.find_spec(name) is not None
    except ModuleNotFoundError:  # a parent package is missing
        return False


def _not_implemented(args: argparse.Namespace) -> int:
    print(f'rw-ros {args.command}: not yet implemented', file=sys.stderr)
    return NOT_IMPLEMENTED


def _demo(args: argparse.Namespace) -> int:
    print(f'rw_ros {__version__}')
    print()
    print(ABOUT)
    print()
    print('How far it is:')
    for module, what in COMPONENTS:
        mark = 'x' if _module_exists(module) else ' '
        print(f'  [{mark}] {what}')
    print('  [ ] rw-ros simulate, rw-ros plot')
    location = share_location()
    configs = sorted(p.relative_to(location.path).as_posix()
                     for p in (location.path / 'config').glob('**/*.yaml'))
    print(f'  config files ({location.origin}: {location.path}): {", ".join(configs) or "none"}')
    return 0


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``rw-ros``."""
    parser = argparse.ArgumentParser(
        prog='rw-ros',
        description='Simulated satellite reaction wheel: command line without ROS.',
    )
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    commands = parser.add_subparsers(dest='command', metavar='COMMAND')
    simulate = commands.add_parser(
        'simulate', help='run the wheel model from a parameter file and write a CSV (not yet)'
    )
    simulate.set_defaults(handler=_not_implemented)
    plot = commands.add_parser('plot', help='plot a bag or CSV of wheel telemetry (not yet)')
    plot.set_defaults(handler=_not_implemented)
    demo = commands.add_parser('demo', help='show what rw_ros is and how far it is')
    demo.set_defaults(handler=_demo)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rw-ros`` with ``argv`` (default ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if args.command is None:
        parser.print_help(sys.stderr)
        return 2
    if unknown and args.handler is not _not_implemented:
        parser.error(f'unrecognized arguments: {" ".join(unknown)}')
    return args.handler(args)


if __name__ == '__main__':
    sys.exit(main())
