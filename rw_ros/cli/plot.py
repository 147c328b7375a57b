"""`rw-ros plot`: the seed paper's Fig. 4 layout of a CSV or a bag, and the closed loop's."""

from __future__ import annotations

import argparse
from typing import Any

from rw_ros.cli.common import error


def add_parser(commands: Any) -> None:
    """Add `plot` to the subparsers `commands`."""
    plot = commands.add_parser(
        'plot', help='plot a CSV or a bag of wheel telemetry (the seed paper\'s Fig. 4 layout)',
        description='Draw wheel speed, angular momentum, reaction torque and the imbalance '
        'force and torque against time, from a CSV of rw-ros simulate or a bag (rw-ros record, '
        'ros2 bag record, rw-ros simulate --out DIR): a figure per wheel, and the closed loop '
        '(attitude error, rates, wheel speeds and torques) when the bag holds imu.',
    )
    plot.add_argument('input', metavar='BAG_OR_CSV',
                      help='CSV written by rw-ros simulate, or a rosbag2 directory')
    plot.add_argument('--out', required=True, metavar='FILE.png',
                      help='output PNG (several wheels: FILE_<wheel>.png; FILE_loop.png)')
    plot.add_argument('--title', help='figure title (default: the input file name)')
    plot.add_argument('--wheel', metavar='/NS', help='only this wheel of a bag (e.g. /rw2)')
    plot.add_argument('--spectrum', action='store_true',
                      help='also Welch amplitude spectra of imbalance and wrench, and a '
                      'waterfall for a speed sweep (FILE[_<wheel>]_spectrum.png)')
    plot.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """`rw-ros plot` with parsed arguments; the exit status."""
    from rw_ros.plots.plot import PlotError, plot_input

    try:
        pngs = plot_input(args.input, args.out, title=args.title, wheel=args.wheel,
                          spectrum=args.spectrum)
    except PlotError as exc:
        return error('plot', exc)
    except OSError as exc:
        return error('plot', f'cannot write {exc.filename!r}: {exc.strerror}')
    for png in pngs:
        print(f'wrote {png}')
    return 0
