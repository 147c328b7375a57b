"""`rw-ros launch` (ROS): the closed loop's nodes as processes, as the launch file starts them."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from rw_ros.cli.common import error, positive_float
from rw_ros.live.view import DEFAULT_PORT


def add_parser(commands: Any) -> None:
    """Add `launch` to the subparsers `commands`."""
    launch = commands.add_parser(
        'launch', help='(ROS) start the closed loop\'s nodes as processes, as the launch file '
        'does',
        description='Start one wheel_node per namespace of the spacecraft section\'s wheels '
        'list, spacecraft_node and attitude_controller_node, each as its own process with '
        '--ros-args -r __ns:=NS --params-file FILE (and use_sim_time when clock.publish); stop '
        'them all on SIGINT or SIGTERM or after --duration. Exit status 1 if any node failed.',
    )
    # --params-file as for `loop`, `simulate` and a ROS node; the positional FILE of earlier
    # versions still works
    launch.add_argument('--params-file', dest='params_file', metavar='FILE',
                        help='closed-loop params file (e.g. config/closed_loop.yaml)')
    launch.add_argument('file', nargs='?', metavar='FILE', help=argparse.SUPPRESS)
    launch.add_argument('--duration', type=positive_float, metavar='S',
                        help='stop every node after S wall-clock seconds (default: run until '
                        'SIGINT or SIGTERM)')
    launch.add_argument('--record', metavar='DIR',
                        help='also record the topics to a bag in DIR (rw-ros record)')
    launch.add_argument('--view', action='store_true',
                        help='also serve the topics to Foxglove (rw-ros view) beside the nodes')
    launch.add_argument('--view-port', type=int, default=DEFAULT_PORT, metavar='PORT',
                        help=f'the port of --view (default {DEFAULT_PORT})')
    launch.add_argument('--no-controller', action='store_true',
                        help='leave attitude_controller_node out: flight software publishes the '
                        'wheel commands instead')
    launch.set_defaults(handler=run)


def params_file(args: argparse.Namespace) -> str | None:
    """The params file of --params-file FILE or of the positional FILE; None if neither or two."""
    given = {f for f in (args.params_file, args.file) if f is not None}
    return given.pop() if len(given) == 1 else None


def run(args: argparse.Namespace) -> int:
    """`rw-ros launch` with parsed arguments; the exit status."""
    from rw_ros.live import launch_runner

    path = params_file(args)
    if path is None:
        both = args.file is not None and args.params_file is not None
        return error('launch', 'two params files: give one, --params-file FILE' if both
                     else 'the argument --params-file FILE is required')
    try:
        nodes = launch_runner.plan(path, controller=not args.no_controller)
    except launch_runner.LaunchError as exc:
        return error('launch', exc)
    if not 0 <= args.view_port <= 65535:
        return error('launch', f'--view-port {args.view_port}: expected 0 to 65535')
    from rw_ros.live.view import VIEW_LABEL, view_command

    extra = [(VIEW_LABEL, view_command(args.view_port))] if args.view else []
    if args.record is None or not nodes:
        return launch_runner.run(launch_runner.Launch(nodes, extra), duration_s=args.duration)
    # --record: the recorder first, the clock held until it has subscribed to every topic
    from rw_ros.live.staged_start import StagedStart

    speed, mode = launch_runner.loop_settings(nodes[0].params_file)
    staged = StagedStart(nodes, Path(args.record), speed, mode, extra=extra)
    return launch_runner.run(staged, duration_s=args.duration)
