"""`rw-ros demo`: what rw_ros is, then the closed-loop slew offline and live (or the seed case)."""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import Any

from rw_ros import __version__
from rw_ros.cli.common import error, print_by_hand
from rw_ros.cli.loop import LOOP_SETTLE_DEG
from rw_ros.cli.simulate import run_simulation
from rw_ros.interface.names import DEFAULT_WHEEL_FQN
from rw_ros.resources import config_path, share_location

ABOUT = (
    'rw_ros simulates a satellite reaction wheel for ROS 2: the ideal, near-ideal and proposed '
    'wheel models as a node that takes torque, current or speed commands and publishes wheel '
    'telemetry and the wrench it exerts on the spacecraft, with a spacecraft attitude node, an '
    'attitude controller, and a command line that runs them offline without ROS (simulate, '
    'loop, plot) or live through ROS (launch, record).'
)

# The seed test case through a spin-up, a coast and a reversal (torque mode).
DEMO_CONFIG = 'seed_2015.yaml'
DEMO_PROFILE = ((0.0, 0.08), (60.0, 0.0), (90.0, -0.08))
"""(time s, motor torque command N·m): spin up, coast (zero torque), reverse."""
DEMO_DURATION_S = 210.0

LOOP_DEMO_CONFIG = 'closed_loop.yaml'
LOOP_DEMO_DURATION_S = 90.0


def add_parser(commands: Any) -> None:
    """Add `demo` to the subparsers `commands`."""
    demo = commands.add_parser(
        'demo', help='show what rw_ros is, and run the closed-loop slew offline and live',
        description='Print what rw_ros is and its config files, then run the 90° slew of '
        f'config/{LOOP_DEMO_CONFIG} offline (rw-ros loop) and live through the nodes on a paced '
        '/clock, and write a CSV and a plot of each. With --seed: simulate the seed test case '
        f'(config/{DEMO_CONFIG}) through a spin-up, a coast and a reversal instead.',
    )
    demo.add_argument('--seed', action='store_true',
                      help="the seed paper's Fig. 4 case instead of the closed loop")
    demo.add_argument('--offline', action='store_true',
                      help='the closed loop offline only, without the nodes')
    demo.add_argument('--out-dir', default='out/demo', metavar='DIR',
                      help='where the CSV and the plot go (default: out/demo)')
    demo.add_argument('--no-simulation', action='store_true',
                      help='only print what rw_ros is and its config files')
    demo.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """`rw-ros demo` with parsed arguments; the exit status."""
    print(f'rw_ros {__version__}')
    print()
    print(ABOUT)
    print()
    location = share_location()
    config = location.path / 'config'
    names = sorted(p.relative_to(config).as_posix() for p in config.glob('**/*.yaml'))
    print(f'{len(names)} config files in {config} (found by {location.origin}):')
    for name in names:
        print(f'    {name}')
    if args.no_simulation:
        return 0
    if args.seed:
        return _demo_simulation(Path(args.out_dir))
    return _demo_closed_loop(Path(args.out_dir), live=not args.offline)


def _demo_simulation(out_dir: Path) -> int:
    """Run the seed test case through spin-up, coast and reversal; write CSV, profile and PNG."""
    from rw_ros.model.tables import load_config
    from rw_ros.offline.simulate import Profile
    from rw_ros.params.errors import ParameterError, ParamsFileError
    from rw_ros.plots.plot import plot_csv

    try:
        params = config_path(DEMO_CONFIG)
        config = load_config(params)
    except (FileNotFoundError, ParameterError, ParamsFileError) as exc:
        return error('demo', exc)
    times, values = zip(*DEMO_PROFILE, strict=True)
    profile = Profile('torque', times, values)
    profile_csv = out_dir / 'seed_2015_profile.csv'
    csv_path = out_dir / 'seed_2015.csv'
    png_path = out_dir / 'seed_2015.png'
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        profile_csv.write_text('time,value\n' + ''.join(f'{t!r},{v!r}\n' for t, v in DEMO_PROFILE),
                               encoding='utf-8')
        rows = run_simulation(config, profile, DEMO_DURATION_S, None, None, DEFAULT_WHEEL_FQN,
                              csv_path)
        plot_csv(csv_path, png_path, title='rw_ros: seed 2015 test case, spin-up, coast, '
                 'reversal (cf. Fig. 4 of the seed paper)')
    except OSError as exc:
        return error('demo', f'cannot write {exc.filename!r}: {exc.strerror}')
    print()
    print(f'Seed test case ({params}): {DEMO_DURATION_S:g} s, motor torque '
          + ', '.join(f'{v:g} N·m from {t:g} s' for t, v in DEMO_PROFILE))
    print(f'  {rows} rows: {csv_path}')
    print(f'  plot:    {png_path}')
    print_by_hand([f'simulate --params-file {params} --duration {DEMO_DURATION_S:g} '
                   f'--profile {profile_csv} --out {csv_path}',
                   f'plot {csv_path} --out {png_path}'])
    return 0


def _loop_report(label: str, columns: object) -> tuple[float, float]:
    """Print and return (settle time s, final error deg) of a loop run's columns by name."""
    from rw_ros.interface.closed_loop import ERROR_COLUMN, TIME_COLUMN
    from rw_ros.offline.loop import settle_time_s

    error_deg = columns[ERROR_COLUMN]  # type: ignore[index]
    settle = settle_time_s(columns[TIME_COLUMN], error_deg, LOOP_SETTLE_DEG)  # type: ignore[index]
    when = (f'settled below {LOOP_SETTLE_DEG:g}° from {settle:.2f} s' if math.isfinite(settle)
            else f'not settled below {LOOP_SETTLE_DEG:g}°')
    print(f'  {label}: {when}, final error {error_deg[-1]:.3g}°')
    return settle, float(error_deg[-1])


def _offline(params: Path, out_dir: Path) -> None:
    """The slew offline (rw-ros loop): loop_offline.csv and .png, and what they show."""
    from rw_ros.live.demo import DEMO_RATE_HZ
    from rw_ros.offline.loop import run_loop, write_csv
    from rw_ros.plots.loop import by_name, plot_loop

    duration = LOOP_DEMO_DURATION_S
    start = time.perf_counter()
    columns, rows = run_loop(params, duration)
    offline_s = time.perf_counter() - start
    write_csv(columns, rows, out_dir / 'loop_offline.csv')
    plot_loop(columns, rows, out_dir / 'loop_offline.png',
              title=f'rw_ros: 90° slew, four wheels, offline (rw-ros loop, '
              f'{DEMO_RATE_HZ:g} Hz telemetry)')
    print()
    print(f'Closed loop: a 90° slew about (1, 1, 1)/√3 with four wheels, {duration:g} s, '
          f'telemetry at {DEMO_RATE_HZ:g} Hz')
    print(f'  offline ({offline_s:.1f} s): {out_dir / "loop_offline.csv"}, loop_offline.png')
    _loop_report('offline', by_name(columns, rows))


def _live(params: Path, out_dir: Path) -> None:
    """The slew live through the nodes, recorded: loop_live/ (bag), .csv and .png."""
    import numpy as np

    from rw_ros.live.demo import run_live
    from rw_ros.offline.loop import write_csv
    from rw_ros.plots.loop import loop_figure
    from rw_ros.plots.plot import save_figure

    duration = LOOP_DEMO_DURATION_S
    bag = out_dir / 'loop_live'
    start = time.perf_counter()
    live_columns = run_live(params, duration, bag, out_dir / 'logs')
    live_s = time.perf_counter() - start
    write_csv(tuple(live_columns), np.column_stack(list(live_columns.values())),
              out_dir / 'loop_live.csv')
    save_figure(loop_figure(live_columns, 'rw_ros: 90° slew, four wheels, live (six '
                            'processes on a paced /clock, from the bag)'),
                out_dir / 'loop_live.png')
    print(f'  live ({live_s:.1f} s, {duration / live_s:.1f}× real time), recorded by '
          f'rw-ros record: {bag}/, loop_live.csv, loop_live.png')
    _loop_report('live', live_columns)


def _demo_closed_loop(out_dir: Path, live: bool = True) -> int:
    """The 90° slew of config/closed_loop.yaml offline (a CSV) and live (a bag); a PNG each."""
    from rw_ros.files.bags import BagError
    from rw_ros.interface.telemetry import TelemetryError
    from rw_ros.live.demo import demo_params
    from rw_ros.offline.loop import LoopError
    from rw_ros.params.errors import ParameterError, ParamsFileError

    try:
        params = demo_params(config_path(LOOP_DEMO_CONFIG), out_dir / 'closed_loop_demo.yaml')
        _offline(params, out_dir)
        if live:
            _live(params, out_dir)
    except (FileNotFoundError, ParameterError, ParamsFileError, LoopError) as exc:
        return error('demo', exc)
    except (RuntimeError, BagError, TelemetryError) as exc:
        return error('demo', f'live run: {exc}')
    except OSError as exc:
        return error('demo', f'cannot write {exc.filename!r}: {exc.strerror}')
    plotted = out_dir / ('loop_live' if live else 'loop_offline.csv')
    print_by_hand([f'loop --params-file {params} --duration {LOOP_DEMO_DURATION_S:g} '
                   '--out loop.csv',
                   f'launch --params-file {params} --record BAG   (the clock holds until '
                   'clock.speed is 0.0)',
                   f'plot {plotted} --out loop.png   (a bag or a loop CSV: the same figure)',
                   'demo --seed   (the seed paper\'s Fig. 4 case)'])
    return 0
