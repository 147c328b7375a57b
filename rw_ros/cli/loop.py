"""`rw-ros loop`: the closed loop of one params file offline, in one process, to a CSV or bag."""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

from rw_ros.cli.common import (
    INTERRUPTED,
    duration,
    error,
    finite_float,
    progress_bar,
    quiet_stdout,
)

LOOP_SETTLE_DEG = 0.01
"""Error below which `rw-ros loop` reports the closed loop settled, degrees."""


def add_parser(commands: Any) -> None:
    """Add `loop` to the subparsers `commands`."""
    loop = commands.add_parser(
        'loop', help='run the closed loop (wheels, spacecraft, controller) offline, to a CSV '
        'or a bag',
        description='Run the closed loop of one params file in one process without ROS: one '
        'wheel per /rwN/wheel_node section, spacecraft_node and attitude_controller_node, on '
        'the core classes the nodes use, with their timing. Deterministic: the same file gives '
        'the same CSV. Prints the final error and the settle time.',
    )
    loop.add_argument('--params-file', required=True, metavar='FILE',
                      help='closed-loop params file (e.g. config/closed_loop.yaml)')
    loop.add_argument('--duration', required=True, type=duration, metavar='S',
                      help='simulated time, s')
    loop.add_argument('--out', metavar='FILE.csv | DIR',
                      help="output CSV ('-' for stdout), or a new directory: a rosbag2 (MCAP) "
                      "bag of the topics and stamps the live nodes would publish")
    loop.add_argument('--plot', metavar='FILE.png',
                      help='also draw attitude error (log axis), body rates, wheel speeds and '
                      'wheel torques')
    loop.add_argument('--rate', type=finite_float, metavar='HZ',
                      help="row rate, must divide the wheels' publish_rate (default: "
                      'spacecraft_node publish_rate)')
    loop.add_argument('--fixed-base', action='store_true',
                      help='wheels without the body\'s angular acceleration (as wheel_node '
                      'without body_accel_topic); default: coupled to the body')
    loop.set_defaults(handler=run)


def _is_bag(out: str | None) -> bool:
    """Whether `--out` names a bag directory (not a CSV, not stdout, not absent)."""
    from rw_ros.files.paths import is_csv_target

    return out is not None and not is_csv_target(out)


def _run(args: argparse.Namespace, bag: bool) -> tuple[Any, Any, int, Path | None]:
    """Run the loop into --out and --plot: (columns, rows, bag messages, PNG written)."""
    from rw_ros.offline.loop import LoopError, coupling_note, load_loop, run_loop, write_csv
    from rw_ros.offline.simulate import MAX_ROWS

    setup = load_loop(args.params_file)
    cycles = args.duration * max(c.publish_rate for c in setup.wheels.values())
    if cycles > MAX_ROWS:
        raise LoopError(f'--duration {args.duration:g} s is {cycles:.0f} wheel cycles, over the '
                        f'limit of {MAX_ROWS}: split the run')
    note = coupling_note(setup, not args.fixed_base)
    if note is not None:
        print(f'rw-ros loop: note: {note}', file=sys.stderr)
    bar, count, png = progress_bar(label='closed loop'), 0, None
    try:
        if bag:
            from rw_ros.offline.loop_bag import write_loop_bag
            columns, rows, count = write_loop_bag(args.params_file, args.duration, args.out,
                                                  args.rate, bar, not args.fixed_base)
        else:  # to stdout row by row: a reader that closes the pipe ends the run at once
            columns, rows = run_loop(args.params_file, args.duration, args.rate, bar,
                                     not args.fixed_base,
                                     stream=sys.stdout if args.out == '-' else None)
    finally:
        bar.close()
    if args.out not in (None, '-') and not bag:
        write_csv(columns, rows, args.out)
    if args.plot is not None:
        from rw_ros.plots.loop import plot_loop
        png = plot_loop(columns, rows, args.plot,
                        title=f'rw_ros closed loop: {Path(args.params_file).name}')
    return columns, rows, count, png


def run(args: argparse.Namespace) -> int:
    """`rw-ros loop` with parsed arguments; the exit status."""
    from rw_ros.files.bags import BagError
    from rw_ros.offline.loop import LoopError
    from rw_ros.params.errors import ParameterError, ParamsFileError

    out, bag = args.out, _is_bag(args.out)
    if bag and Path(out).exists():
        return error('loop', f'--out {out!r} exists already: a bag is written into a new '
                     'directory (or pass --out FILE.csv)')
    if args.duration <= 0.0:
        return error('loop', f'--duration {args.duration!r}: expected a positive time, s')
    start = time.perf_counter()
    try:
        columns, rows, count, png = _run(args, bag)
    except BrokenPipeError:  # `rw-ros loop --out - | head`: the reader has had enough
        quiet_stdout()
        return 0
    except (ParameterError, ParamsFileError, LoopError, BagError) as exc:
        return error('loop', exc)
    except OSError as exc:
        return error('loop', f'cannot write {exc.filename!r}: {exc.strerror}')
    except KeyboardInterrupt:
        print('rw-ros loop: interrupted', file=sys.stderr)
        return INTERRUPTED
    report = sys.stderr if out == '-' else sys.stdout
    if bag:
        print(f'wrote {out} ({count} messages; rw-ros plot {out} --out FILE.png draws it)',
              file=report)
    elif out not in (None, '-'):
        print(f'wrote {out} ({len(rows)} rows)', file=report)
    if png is not None:
        print(f'wrote {png}', file=report)
    _summary(args.duration, time.perf_counter() - start, columns, rows, report)
    return 0


def _summary(duration_s: float, wall_s: float, columns: Any, rows: Any, report: Any) -> None:
    """Print how fast the run was, its final error and when it settled."""
    from rw_ros.interface.closed_loop import ERROR_COLUMN
    from rw_ros.offline.loop import settle_time_s

    error_deg = rows[:, columns.index(ERROR_COLUMN)]
    settle = settle_time_s(rows[:, 0], error_deg, LOOP_SETTLE_DEG)
    print(f'closed loop, {duration_s:g} s simulated in {wall_s:.2f} s '
          f'({duration_s / wall_s:.0f}× real time)', file=report)
    print(f'  final error {error_deg[-1]:.3g}° ; settled below {LOOP_SETTLE_DEG:g}° '
          + (f'from {settle:.2f} s' if math.isfinite(settle) else 'never'), file=report)
