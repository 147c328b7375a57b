"""The ``rw-ros`` command line: simulate, loop, plot, record and demo (doc/interface.md)."""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from rw_ros import __version__
from rw_ros.nodes import stopping
from rw_ros.resources import config_path, share_location

# As the program: SIGINT and SIGTERM are recorded from here on, never a traceback (see main).
stopping.install_if_cli_program()

if TYPE_CHECKING:  # imported when used, so that `rw-ros --help` starts fast
    from rw_ros.model.wheel.parameters import WheelConfig
    from rw_ros.offline.simulate import Command, Profile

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


USAGE_ERROR = 2
"""Exit status of a bad argument, parameter file, profile or input (as argparse's)."""

# The demo: the seed test case through a spin-up, a coast and a reversal (torque mode).
DEMO_CONFIG = 'seed_2015.yaml'
DEMO_PROFILE = ((0.0, 0.08), (60.0, 0.0), (90.0, -0.08))
"""(time s, motor torque command N·m): spin up, coast (zero torque), reverse."""
DEMO_DURATION_S = 210.0


def _finite_float(text: str) -> float:
    """Parse a finite float argument (argparse type)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not a number') from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f'{text!r}: expected a finite number')
    return value


MAX_DURATION_S = 1e6
"""Longest simulated time `simulate` and `loop` accept, s (11.6 days)."""


def _duration(text: str) -> float:
    """Parse a simulated duration: finite and at most MAX_DURATION_S (argparse type)."""
    value = _finite_float(text)
    if value > MAX_DURATION_S:
        raise argparse.ArgumentTypeError(f'{text!r}: at most {MAX_DURATION_S:g} s')
    return value


def _positive_float(text: str) -> float:
    """Parse a finite float > 0 (argparse type)."""
    value = _finite_float(text)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f'{text!r}: expected a number > 0')
    return value


def _error(command: str, message: object) -> int:
    print(f'rw-ros {command}: error: {message}', file=sys.stderr)
    return USAGE_ERROR


def _run_simulation(config: WheelConfig, profile: Profile | None, duration_s: float,
                    rate_hz: float | None, bus_voltage_v: float | None, node_fqn: str,
                    out: str | Path) -> int:
    """Simulate and write the CSV (``-`` for stdout), with a progress bar; return the rows."""
    from rw_ros.offline.simulate import ProgressBar, simulate, write_csv

    rows = simulate(config, profile, duration_s, rate_hz=rate_hz, bus_voltage_v=bus_voltage_v,
                    node_fqn=node_fqn, progress=(bar := ProgressBar()))
    try:
        return write_csv(rows, sys.stdout if str(out) == '-' else out)
    finally:
        bar.close()


def _simulate_inputs(args: argparse.Namespace, config: WheelConfig,
                     node_fqn: str) -> tuple[list[Command], float, bool]:
    """The run's timed inputs, its duration (s) and whether refusals end it (not for replays)."""
    from rw_ros.offline.simulate import Profile, read_profile, replay_inputs

    if args.replay is not None:
        commands, recorded_s = replay_inputs(args.replay, node_fqn)
        return commands, args.duration if args.duration is not None else recorded_s, False
    implied = next((m for m in ('torque', 'current', 'speed') if getattr(args, m) is not None),
                   None)
    if args.profile is not None:
        profile = read_profile(args.profile, args.mode or 'torque')
    elif implied is not None:
        profile = Profile.constant(implied, getattr(args, implied))
    else:
        profile = None  # --idle
    if profile is not None and profile.mode == 'speed':
        from rw_ros.model.wheel.speed_loop import speed_loop_warning
        warning = speed_loop_warning(config)
        if warning is not None:
            print(f'rw-ros simulate: warning: {warning}', file=sys.stderr)
    return profile.commands() if profile is not None else [], args.duration, True


def _simulate_to(args: argparse.Namespace, config: WheelConfig, node_fqn: str) -> str:
    """Run the simulation into the CSV or bag of ``--out``; return what was written."""
    from rw_ros.files.paths import is_csv_target
    from rw_ros.model.wheel.inputs import load_scenario
    from rw_ros.offline.simulate import (
        ProgressBar,
        output_row,
        simulate_outputs,
        write_bag,
        write_csv,
    )

    commands, duration_s, strict = _simulate_inputs(args, config, node_fqn)
    if args.bus_voltage is not None:
        commands = [c for c in commands if c.kind != 'bus_voltage']
    scenario = load_scenario(args.scenario, config) if args.scenario is not None else ()
    outputs = simulate_outputs(config, commands, duration_s, args.rate, args.bus_voltage,
                               node_fqn, progress=(bar := ProgressBar()), strict=strict,
                               scenario=scenario)
    try:
        if not is_csv_target(args.out):
            cycles = write_bag(outputs, args.out, config, node_fqn, commands, args.rate)
            return f'{args.out} (bag, {cycles} cycles)'
        rows = (output_row(t, out) for t, out in outputs)
        if args.out == '-':
            write_csv(rows, sys.stdout)
            return ''
        return f'{args.out} ({_write_csv_whole(rows, Path(args.out))} rows)'
    finally:
        bar.close()


def _write_csv_whole(rows: object, path: Path) -> int:
    """Write the CSV beside its place and move it there: no half-written file on an error."""
    from rw_ros.offline.simulate import write_csv

    tmp = path.with_name(f'.{path.name}.partial')
    try:
        count = write_csv(rows, tmp)  # type: ignore[arg-type]
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)
    return count


def _simulate(args: argparse.Namespace) -> int:
    from rw_ros.files.bags import BagError
    from rw_ros.files.paths import is_csv_target
    from rw_ros.model.wheel.inputs import ScheduleError
    from rw_ros.offline.simulate import SimulationError
    from rw_ros.params.errors import ParameterError, ParamsFileError
    from rw_ros.params.loader import load_config

    implied = next((m for m in ('torque', 'current', 'speed') if getattr(args, m) is not None),
                   None)
    if implied is not None and args.mode is not None and args.mode != implied:
        return _error('simulate', f'--{implied} sets mode {implied}, but --mode is {args.mode}')
    sources = ('torque', 'current', 'speed', 'profile', 'replay')
    if not args.idle and args.scenario is None and all(getattr(args, a) is None for a in sources):
        return _error('simulate', 'one of the arguments --torque --current --speed --profile '
                      '--idle --replay --scenario is required')
    if args.duration is None and args.replay is None:
        return _error('simulate', '--duration S is needed (only --replay takes the bag\'s)')
    if args.plot is not None and args.out == '-':
        return _error('simulate', '--plot needs --out FILE.csv or DIR, not standard output')
    if not is_csv_target(args.out) and Path(args.out).exists():
        return _error('simulate', f'{args.out!r} exists already; a bag is written into a new '
                      'directory (or give FILE.csv)')
    node_fqn = args.node if args.node.startswith('/') else '/' + args.node
    try:
        config = load_config(args.params_file, node_fqn)
        from rw_ros.model.wheel.sampling import sampling_warning
        warning = sampling_warning(config)
        if warning is not None:
            print(f'rw-ros simulate: warning: {warning}', file=sys.stderr)
        written = _simulate_to(args, config, node_fqn)
        if written:
            print(f'wrote {written}')
        if args.plot is not None:
            from rw_ros.plots.plot import plot_input
            for png in plot_input(args.out, args.plot):
                print(f'wrote {png}')
    except BrokenPipeError:  # `rw-ros simulate --out - | head`: the reader has had enough
        _quiet_stdout()
        return 0
    except (ParameterError, ParamsFileError, SimulationError, ScheduleError, BagError) as exc:
        return _error('simulate', exc)
    except OSError as exc:
        return _error('simulate', f'cannot write {exc.filename!r}: {exc.strerror}')
    except KeyboardInterrupt:
        print('rw-ros simulate: interrupted', file=sys.stderr)
        return 130
    return 0


LOOP_SETTLE_DEG = 0.01
"""Error below which `rw-ros loop` reports the closed loop settled, degrees."""


def _loop(args: argparse.Namespace) -> int:
    import time

    from rw_ros.files.bags import BagError
    from rw_ros.files.paths import is_csv_target
    from rw_ros.offline.loop import (
        LoopError,
        coupling_note,
        load_loop,
        run_loop,
        settle_time_s,
        write_csv,
    )
    from rw_ros.offline.simulate import MAX_ROWS, ProgressBar
    from rw_ros.params.errors import ParameterError, ParamsFileError

    out = args.out
    bag = out is not None and not is_csv_target(out)
    if bag and Path(out).exists():
        return _error('loop', f'--out {out!r} exists already: a bag is written into a new '
                      'directory (or pass --out FILE.csv)')
    if args.duration <= 0.0:
        return _error('loop', f'--duration {args.duration!r}: expected a positive time, s')
    start = time.perf_counter()
    try:
        setup = load_loop(args.params_file)
        cycles = args.duration * max(c.publish_rate for c in setup.wheels.values())
        if cycles > MAX_ROWS:
            return _error('loop', f'--duration {args.duration:g} s is {cycles:.0f} wheel cycles, '
                          f'over the limit of {MAX_ROWS}: split the run')
        note = coupling_note(setup, not args.fixed_base)
        if note is not None:
            print(f'rw-ros loop: note: {note}', file=sys.stderr)
        bar = ProgressBar(label='closed loop')
        try:
            if bag:
                from rw_ros.files.loop_bag import write_loop_bag
                columns, rows, count = write_loop_bag(args.params_file, args.duration, out,
                                                      args.rate, bar, not args.fixed_base)
            else:
                columns, rows = run_loop(args.params_file, args.duration, args.rate, bar,
                                         not args.fixed_base)
        finally:
            bar.close()
        if out is not None and not bag:
            write_csv(columns, rows, sys.stdout if out == '-' else out)
        if args.plot is not None:
            from rw_ros.plots.loop import plot_loop
            png = plot_loop(columns, rows, args.plot,
                            title=f'rw_ros closed loop: {Path(args.params_file).name}')
    except BrokenPipeError:  # `rw-ros loop --out - | head`: the reader has had enough
        _quiet_stdout()
        return 0
    except (ParameterError, ParamsFileError, LoopError, BagError) as exc:
        return _error('loop', exc)
    except OSError as exc:
        return _error('loop', f'cannot write {exc.filename!r}: {exc.strerror}')
    except KeyboardInterrupt:
        print('rw-ros loop: interrupted', file=sys.stderr)
        return 130
    wall = time.perf_counter() - start
    error = rows[:, columns.index('error_deg')]
    settle = settle_time_s(rows[:, 0], error, LOOP_SETTLE_DEG)
    report = sys.stderr if out == '-' else sys.stdout
    if bag:
        print(f'wrote {out} ({count} messages; rw-ros plot {out} --out FILE.png draws it)',
              file=report)
    elif out not in (None, '-'):
        print(f'wrote {out} ({len(rows)} rows)', file=report)
    if args.plot is not None:
        print(f'wrote {png}', file=report)
    print(f'closed loop, {args.duration:g} s simulated in {wall:.2f} s '
          f'({args.duration / wall:.0f}× real time)', file=report)
    print(f'  final error {error[-1]:.3g}° ; settled below {LOOP_SETTLE_DEG:g}° '
          + (f'from {settle:.2f} s' if math.isfinite(settle) else 'never'), file=report)
    return 0


def _quiet_stdout() -> None:
    """Point stdout at /dev/null, so that Python's exit flush does not report a broken pipe."""
    import os

    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


def _plot(args: argparse.Namespace) -> int:
    from rw_ros.plots.plot import PlotError, plot_input

    try:
        pngs = plot_input(args.input, args.out, title=args.title, wheel=args.wheel,
                          spectrum=args.spectrum)
    except PlotError as exc:
        return _error('plot', exc)
    except OSError as exc:
        return _error('plot', f'cannot write {exc.filename!r}: {exc.strerror}')
    for png in pngs:
        print(f'wrote {png}')
    return 0


def _record(args: argparse.Namespace) -> int:
    from rw_ros.files.record import main as record_main

    return record_main(args)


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
def _launch(args: argparse.Namespace) -> int:
    from rw_ros.live import launch_runner

    try:
        nodes = launch_runner.plan(args.file, controller=not args.no_controller)
    except launch_runner.LaunchError as exc:
        return _error('launch', exc)
    # --record: the recorder first, the clock held until it has subscribed to every topic
    record = Path(args.record) if args.record is not None else None
    return launch_runner.run(nodes, duration_s=args.duration, record=record)


def _print_by_hand(commands: Sequence[str], note: str = '') -> None:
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


def _demo_simulation(out_dir: Path) -> int:
    """Run the seed test case through spin-up, coast and reversal; write CSV, profile and PNG."""
    from rw_ros.offline.simulate import Profile
    from rw_ros.params.errors import ParameterError, ParamsFileError
    from rw_ros.params.loader import load_config
    from rw_ros.plots.plot import plot_csv

    try:
        params = config_path(DEMO_CONFIG)
        config = load_config(params)
    except (FileNotFoundError, ParameterError, ParamsFileError) as exc:
        return _error('demo', exc)
    times, values = zip(*DEMO_PROFILE, strict=True)
    profile = Profile('torque', times, values)
    profile_csv = out_dir / 'seed_2015_profile.csv'
    csv_path = out_dir / 'seed_2015.csv'
    png_path = out_dir / 'seed_2015.png'
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        profile_csv.write_text('time,value\n' + ''.join(f'{t!r},{v!r}\n' for t, v in DEMO_PROFILE),
                               encoding='utf-8')
        rows = _run_simulation(config, profile, DEMO_DURATION_S, None, None, '/wheel_node',
                               csv_path)
        plot_csv(csv_path, png_path, title='rw_ros: seed 2015 test case, spin-up, coast, '
                 'reversal (cf. Fig. 4 of the seed paper)')
    except OSError as exc:
        return _error('demo', f'cannot write {exc.filename!r}: {exc.strerror}')
    print()
    print(f'Seed test case ({params}): {DEMO_DURATION_S:g} s, motor torque '
          + ', '.join(f'{v:g} N·m from {t:g} s' for t, v in DEMO_PROFILE))
    print(f'  {rows} rows: {csv_path}')
    print(f'  plot:    {png_path}')
    _print_by_hand([f'simulate --params-file {params} --duration {DEMO_DURATION_S:g} '
                    f'--profile {profile_csv} --out {csv_path}',
                    f'plot {csv_path} --out {png_path}'])
    return 0


LOOP_DEMO_CONFIG = 'closed_loop.yaml'
LOOP_DEMO_DURATION_S = 90.0


def _loop_report(label: str, columns: object) -> tuple[float, float]:
    """Print and return (settle time s, final error deg) of a loop run's columns by name."""
    from rw_ros.offline.loop import settle_time_s

    error = columns['error_deg']  # type: ignore[index]
    settle = settle_time_s(columns['time'], error, LOOP_SETTLE_DEG)  # type: ignore[index]
    when = (f'settled below {LOOP_SETTLE_DEG:g}° from {settle:.2f} s' if math.isfinite(settle)
            else f'not settled below {LOOP_SETTLE_DEG:g}°')
    print(f'  {label}: {when}, final error {error[-1]:.3g}°')
    return settle, float(error[-1])


def _demo_closed_loop(out_dir: Path, live: bool = True) -> int:
    """The 90° slew of config/closed_loop.yaml offline (a CSV) and live (a bag); a PNG each."""
    import time

    import numpy as np

    from rw_ros.files.bags import BagError
    from rw_ros.interface.telemetry import TelemetryError
    from rw_ros.live.demo import DEMO_RATE_HZ, demo_params, run_live
    from rw_ros.offline.loop import LoopError, run_loop, write_csv
    from rw_ros.params.errors import ParameterError, ParamsFileError
    from rw_ros.plots.loop import by_name, loop_figure, plot_loop
    from rw_ros.plots.plot import save_figure

    duration = LOOP_DEMO_DURATION_S
    try:
        source = config_path(LOOP_DEMO_CONFIG)
        params = demo_params(source, out_dir / 'closed_loop_demo.yaml')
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
        if live:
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
    except (FileNotFoundError, ParameterError, ParamsFileError, LoopError) as exc:
        return _error('demo', exc)
    except (RuntimeError, BagError, TelemetryError) as exc:
        return _error('demo', f'live run: {exc}')
    except OSError as exc:
        return _error('demo', f'cannot write {exc.filename!r}: {exc.strerror}')
    plotted = out_dir / ('loop_live' if live else 'loop_offline.csv')
    _print_by_hand([f'loop --params-file {params} --duration {duration:g} --out loop.csv',
                    f'launch {params} --record BAG   (the clock holds until clock.speed is 0.0)',
                    f'plot {plotted} --out loop.png   (a bag or a loop CSV: the same figure)',
                    'demo --seed   (the seed paper\'s Fig. 4 case)'])
    return 0


def _demo(args: argparse.Namespace) -> int:
    print(f'rw_ros {__version__}')
    print()
    print(ABOUT)
    print()
    print('How far it is:')
    for module, what in COMPONENTS:
        mark = 'x' if _module_exists(module) else ' '
        print(f'  [{mark}] {what}')
    print('  [x] rw-ros simulate, rw-ros plot')
    location = share_location()
    config = location.path / 'config'
    names = sorted(p.relative_to(config).as_posix() for p in config.glob('**/*.yaml'))
    print(f'  {len(names)} config files in {config} (found by {location.origin}):')
    for name in names:
        print(f'      {name}')
    if args.no_simulation:
        return 0
    if args.seed:
        return _demo_simulation(Path(args.out_dir))
    return _demo_closed_loop(Path(args.out_dir), live=not args.offline)


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``rw-ros``."""
    parser = argparse.ArgumentParser(
        prog='rw-ros',
        description='Simulated satellite reaction wheel: command line without ROS.',
    )
    parser.add_argument('--version', action='version', version=f'%(prog)s {__version__}')
    commands = parser.add_subparsers(dest='command', metavar='COMMAND')
    simulate = commands.add_parser(
        'simulate', help='run the wheel model from a parameter file and write a CSV or a bag',
        description='Run the wheel model without ROS and write one CSV row per output sample: '
        'the initial state at time 0, then one row every 1/rate s. Reaction torque and wrench '
        'are averages over the interval ending at the row; every other column is '
        'instantaneous. --out DIR writes a bag of the topics and stamps wheel_node would '
        'publish instead; --replay BAG reruns the commands a recorded wheel received.',
    )
    simulate.add_argument('--params-file', required=True, metavar='FILE',
                          help='ROS parameter YAML (e.g. config/seed_2015.yaml)')
    simulate.add_argument('--node', default='/wheel_node', metavar='/NS/NAME',
                          help='node whose sections apply, matched as ROS does '
                          '(default: /wheel_node)')
    simulate.add_argument('--duration', type=_duration, metavar='S',
                          help='simulated time, s (with --replay: default the recorded length)')
    simulate.add_argument('--mode', choices=('torque', 'current', 'speed'),
                          help='mode the profile drives (default torque); implied by --torque, '
                          '--current, --speed')
    command = simulate.add_mutually_exclusive_group()
    command.add_argument('--torque', type=_finite_float, metavar='N·m',
                         help='constant motor torque command')
    command.add_argument('--current', type=_finite_float, metavar='A',
                         help='constant motor current command (proposed model)')
    command.add_argument('--speed', type=_finite_float, metavar='RAD_S',
                         help='constant speed set-point (proposed model)')
    command.add_argument('--profile', metavar='CSV',
                         help='CSV with columns time (s), value: each value held from its time '
                         'until the next; idle before the first time')
    command.add_argument('--idle', action='store_true',
                         help='no command: the wheel coasts from wheel.initial_speed')
    command.add_argument('--replay', metavar='BAG',
                         help="rerun a recorded session: the commands of --node's wheel in BAG "
                         'at their receive times (deterministic)')
    simulate.add_argument('--scenario', metavar='YAML',
                          help='timeline of parameter changes, faults and commands, e.g. '
                          '[{time: 120.0, parameter: fault.friction_factor, value: 3.0}], played '
                          'as wheel_node plays its scenario_file (alone, the wheel starts idle)')
    simulate.add_argument('--bus-voltage', type=_finite_float, metavar='V',
                          help='bus voltage (default: motor.bus_voltage)')
    simulate.add_argument('--rate', type=_finite_float, metavar='HZ',
                          help='output rate, must divide physics_rate (default: publish_rate)')
    simulate.add_argument('--out', required=True, metavar='FILE.csv|DIR',
                          help="output CSV ('-' for stdout), or a new directory: a rosbag2 "
                          '(MCAP) bag of the topics and stamps wheel_node would publish')
    simulate.add_argument('--plot', metavar='FILE.png',
                          help='also draw the Fig. 4 plot of the run')
    simulate.set_defaults(handler=_simulate)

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
    loop.add_argument('--duration', required=True, type=_duration, metavar='S',
                      help='simulated time, s')
    loop.add_argument('--out', metavar='FILE.csv | DIR',
                      help="output CSV ('-' for stdout), or a new directory: a rosbag2 (MCAP) "
                      "bag of the topics and stamps the live nodes would publish")
    loop.add_argument('--plot', metavar='FILE.png',
                      help='also draw attitude error (log axis), body rates, wheel speeds and '
                      'wheel torques')
    loop.add_argument('--rate', type=_finite_float, metavar='HZ',
                      help="row rate, must divide the wheels' publish_rate (default: "
                      'spacecraft_node publish_rate)')
    loop.add_argument('--fixed-base', action='store_true',
                      help='wheels without the body\'s angular acceleration (as wheel_node '
                      'without body_accel_topic); default: coupled to the body')
    loop.set_defaults(handler=_loop)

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
    plot.set_defaults(handler=_plot)

    record = commands.add_parser(
        'record', help='record ROS topics into a rosbag2 (MCAP) without the ros2 command',
        description='Record the given topics, or every topic of the wheel, spacecraft and '
        'controller nodes it discovers (commands included), as serialized messages into a new '
        'rosbag2 directory with MCAP storage that ros2 bag info/play accept. SIGINT or SIGTERM '
        'closes the bag; one cut off by SIGKILL loses at most the last second (--repair).',
    )
    record.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record (default: those of the rw_ros nodes)')
    record.add_argument('--out', metavar='DIR', help='the bag directory to create')
    record.add_argument('--duration', type=_finite_float, metavar='S',
                        help='stop after S seconds of recording (wall clock)')
    record.add_argument('--use-sim-time', action='store_true',
                        help='receive times from /clock (as ros2 bag record --use-sim-time)')
    record.add_argument('--all', action='store_true',
                        help='every topic discovered, not only those of the rw_ros nodes')
    record.add_argument('--repair', metavar='DIR',
                        help='rewrite a bag cut off by SIGKILL from its complete chunks')
    record.set_defaults(handler=_record)

    launch = commands.add_parser(
        'launch', help='start the closed loop\'s nodes as processes, as the launch file does',
        description='Start one wheel_node per namespace of the spacecraft section\'s wheels '
        'list, spacecraft_node and attitude_controller_node, each as its own process with '
        '--ros-args -r __ns:=NS --params-file FILE (and use_sim_time when clock.publish); stop '
        'them all on SIGINT or SIGTERM or after --duration. Exit status 1 if any node failed.',
    )
    launch.add_argument('file', metavar='FILE', help='closed-loop params file '
                        '(e.g. config/closed_loop.yaml)')
    launch.add_argument('--duration', type=_positive_float, metavar='S',
                        help='stop every node after S wall-clock seconds (default: run until '
                        'SIGINT or SIGTERM)')
    launch.add_argument('--record', metavar='DIR',
                        help='also record the topics to a bag in DIR (rw-ros record)')
    launch.add_argument('--no-controller', action='store_true',
                        help='leave attitude_controller_node out: flight software publishes the '
                        'wheel commands instead')
    launch.set_defaults(handler=_launch)

    demo = commands.add_parser(
        'demo', help='show what rw_ros is, and run the closed-loop slew offline and live',
        description='Print what rw_ros is and how far it is, then run the 90° slew of '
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
                      help='only print what rw_ros is and how far it is')
    demo.set_defaults(handler=_demo)
    parser.set_defaults(subcommands=commands.choices)  # name -> subparser, for _command_available
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rw-ros`` with ``argv`` (default ``sys.argv[1:]``) and return the exit status."""
    parser = build_parser()
    try:
        args, unknown = parser.parse_known_args(argv)
        if args.command is None:
            parser.print_help(sys.stderr)
            return USAGE_ERROR
        if unknown and args.handler is not _not_implemented:
            parser.error(f'unrecognized arguments: {" ".join(unknown)}')
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return exc.code if isinstance(exc.code, int) else USAGE_ERROR
    return _run_command(args)


STOPS_BY_ITSELF = ('record', 'launch')
"""Commands that end on SIGINT/SIGTERM as a node does: they close what they have, exit 0."""
INTERRUPTED = 130
"""Exit status of an offline run ended by SIGINT or SIGTERM (128 + SIGINT, as a shell gives)."""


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


if __name__ == '__main__':
    sys.exit(main())
