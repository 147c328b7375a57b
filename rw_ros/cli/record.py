"""`rw-ros record` (ROS): topics into a rosbag2 (MCAP) directory, without the ros2 command."""

from __future__ import annotations

import argparse
from typing import Any

from rw_ros.cli.common import finite_float


def add_parser(commands: Any) -> None:
    """Add `record` to the subparsers `commands`."""
    record = commands.add_parser(
        'record', help='(ROS) record ROS topics into a rosbag2 (MCAP) without the ros2 command',
        description='Record the given topics, or every topic of the wheel, spacecraft and '
        'controller nodes it discovers (commands included), as serialized messages into a new '
        'rosbag2 directory with MCAP storage that ros2 bag info/play accept. SIGINT or SIGTERM '
        'closes the bag; one cut off by SIGKILL loses at most the last second (--repair).',
    )
    record.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record (default: those of the rw_ros nodes)')
    # one of the two is needed: the usage shows it as `(--out DIR | --repair DIR)`
    target = record.add_mutually_exclusive_group(required=True)
    target.add_argument('--out', metavar='DIR', help='the bag directory to create')
    target.add_argument('--repair', metavar='DIR',
                        help='rewrite a bag cut off by SIGKILL from its complete chunks')
    record.add_argument('--duration', type=finite_float, metavar='S',
                        help='stop after S seconds of recording (wall clock)')
    record.add_argument('--use-sim-time', action='store_true',
                        help='receive times from /clock (as ros2 bag record --use-sim-time)')
    record.add_argument('--all', action='store_true',
                        help='every topic discovered, not only those of the rw_ros nodes')
    record.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """`rw-ros record` with parsed arguments; the exit status."""
    from rw_ros.files.record import main as record_main

    return record_main(args)
