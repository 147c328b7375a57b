"""`rw-ros view` (ROS): a Foxglove WebSocket server relaying the live rw_ros topics."""

from __future__ import annotations

import argparse
from typing import Any

from rw_ros.cli.common import error


def add_parser(commands: Any) -> None:
    """Add `view` to the subparsers `commands`."""
    from rw_ros.live.view import BACKLOG, DEFAULT_HOST, DEFAULT_PORT

    view = commands.add_parser(
        'view', help='(ROS) serve the live topics to Foxglove over its WebSocket protocol',
        description='Run a Foxglove WebSocket server (ws://HOST:PORT) that relays every topic '
        'of the wheel, spacecraft and controller nodes it discovers as ROS 2 messages (CDR, '
        'ros2msg schemas), and a transform tree /tf (inertial -> body -> each wheel). A topic '
        'is subscribed to only while a client watches it; a slow client loses its oldest '
        'messages, never the nodes\' pace. SIGINT or SIGTERM stops it.',
    )
    view.add_argument('bag', nargs='?', metavar='BAG',
                      help='serve this recorded bag instead of the live topics (paused at its '
                      'start; the client plays, pauses, seeks and sets the speed)')
    view.add_argument('--port', type=int, default=DEFAULT_PORT, metavar='PORT',
                      help=f'the TCP port to listen on (default {DEFAULT_PORT}; 0: any free)')
    view.add_argument('--host', default=DEFAULT_HOST, metavar='HOST',
                      help=f'the address to listen on (default {DEFAULT_HOST}; 0.0.0.0: every '
                      'interface)')
    view.add_argument('--backlog', type=int, default=BACKLOG, metavar='N',
                      help=f'messages queued per client before its oldest are dropped '
                      f'(default {BACKLOG})')
    view.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """`rw-ros view` with parsed arguments; the exit status."""
    if not 0 <= args.port <= 65535:
        return error('view', f'--port {args.port}: expected 0 to 65535')
    if args.backlog < 1:
        return error('view', f'--backlog {args.backlog}: expected at least 1 message')
    if args.bag is not None:
        from rw_ros.live.view_bag import serve_bag

        return serve_bag(args.bag, args.host, args.port, args.backlog)
    from rw_ros.live.view import serve

    return serve(args.host, args.port, args.backlog)
