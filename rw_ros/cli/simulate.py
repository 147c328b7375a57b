"""`rw-ros simulate`: the wheel model of one params file, without ROS, to a CSV or a bag."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rw_ros.cli.common import (
    INTERRUPTED,
    duration,
    error,
    finite_float,
    progress_bar,
    quiet_stdout,
)
from rw_ros.interface.names import COMMAND_MODES, DEFAULT_WHEEL_FQN

if TYPE_CHECKING:  # imported when used, so that `rw-ros --help` starts fast
    from rw_ros.model.wheel.parameters import WheelConfig
    from rw_ros.offline.simulate import Command, Profile

MODES = COMMAND_MODES
"""The command modes a constant (--torque, --current, --speed) or a profile drives."""


def add_parser(commands: Any) -> None:
    """Add `simulate` to the subparsers `commands`."""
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
    simulate.add_argument('--node', default=DEFAULT_WHEEL_FQN, metavar='/NS/NAME',
                          help='node whose sections apply, matched as ROS does '
                          '(default: /wheel_node)')
    simulate.add_argument('--duration', type=duration, metavar='S',
                          help='simulated time, s (with --replay: default the recorded length)')
    simulate.add_argument('--mode', choices=MODES,
                          help='mode the profile drives (default torque); implied by --torque, '
                          '--current, --speed')
    _add_inputs(simulate)
    simulate.add_argument('--bus-voltage', type=finite_float, metavar='V',
                          help='bus voltage (default: motor.bus_voltage)')
    simulate.add_argument('--rate', type=finite_float, metavar='HZ',
                          help='output rate, must divide physics_rate (default: publish_rate)')
    simulate.add_argument('--out', required=True, metavar='FILE.csv|DIR',
                          help="output CSV ('-' for stdout), or a new directory: a rosbag2 "
                          '(MCAP) bag of the topics and stamps wheel_node would publish')
    simulate.add_argument('--plot', metavar='FILE.png',
                          help='also draw the Fig. 4 plot of the run')
    simulate.set_defaults(handler=run)


def _add_inputs(simulate: argparse.ArgumentParser) -> None:
    """The run's inputs: one constant command, a profile, idle or a replay; and a scenario."""
    command = simulate.add_mutually_exclusive_group()
    command.add_argument('--torque', type=finite_float, metavar='N·m',
                         help='constant motor torque command')
    command.add_argument('--current', type=finite_float, metavar='A',
                         help='constant motor current command (proposed model)')
    command.add_argument('--speed', type=finite_float, metavar='RAD_S',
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


def run_simulation(config: WheelConfig, profile: Profile | None, duration_s: float,
                   rate_hz: float | None, bus_voltage_v: float | None, node_fqn: str,
                   out: str | Path) -> int:
    """Simulate and write the CSV (``-`` for stdout), with a progress bar; return the rows."""
    from rw_ros.offline.simulate import simulate, write_csv

    rows = simulate(config, profile, duration_s, rate_hz=rate_hz, bus_voltage_v=bus_voltage_v,
                    node_fqn=node_fqn, progress=(bar := progress_bar()))
    try:
        return write_csv(rows, sys.stdout if str(out) == '-' else out)
    finally:
        bar.close()


def _implied_mode(args: argparse.Namespace) -> str | None:
    """The mode a constant command (--torque, --current, --speed) sets, if one is given."""
    return next((m for m in MODES if getattr(args, m) is not None), None)


def _simulate_inputs(args: argparse.Namespace, config: WheelConfig,
                     node_fqn: str) -> tuple[list[Command], float, bool]:
    """The run's timed inputs, its duration (s) and whether refusals end it (not for replays)."""
    from rw_ros.offline.simulate import Profile, read_profile, replay_inputs

    if args.replay is not None:
        commands, recorded_s = replay_inputs(args.replay, node_fqn)
        return commands, args.duration if args.duration is not None else recorded_s, False
    implied = _implied_mode(args)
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
        output_cells,
        simulate_outputs,
        write_bag,
        write_csv,
    )

    commands, duration_s, strict = _simulate_inputs(args, config, node_fqn)
    if args.bus_voltage is not None:
        commands = [c for c in commands if c.kind != 'bus_voltage']
    scenario = load_scenario(args.scenario, config) if args.scenario is not None else ()
    outputs = simulate_outputs(config, commands, duration_s, args.rate, args.bus_voltage,
                               node_fqn, progress=(bar := progress_bar()), strict=strict,
                               scenario=scenario)
    try:
        if not is_csv_target(args.out):
            cycles = write_bag(outputs, args.out, config, node_fqn, commands, args.rate)
            return f'{args.out} (bag, {cycles} cycles)'
        rows = (output_cells(t, out) for t, out in outputs)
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


def _usage_problem(args: argparse.Namespace) -> str | None:
    """What is wrong with the combination of arguments, or None."""
    from rw_ros.files.paths import is_csv_target

    implied = _implied_mode(args)
    if implied is not None and args.mode is not None and args.mode != implied:
        return f'--{implied} sets mode {implied}, but --mode is {args.mode}'
    sources = (*MODES, 'profile', 'replay')
    if not args.idle and args.scenario is None and all(getattr(args, a) is None for a in sources):
        return ('one of the arguments --torque --current --speed --profile --idle --replay '
                '--scenario is required')
    if args.duration is None and args.replay is None:
        return '--duration S is needed (only --replay takes the bag\'s)'
    if args.plot is not None and args.out == '-':
        return '--plot needs --out FILE.csv or DIR, not standard output'
    if not is_csv_target(args.out) and Path(args.out).exists():
        return (f'{args.out!r} exists already; a bag is written into a new directory (or give '
                'FILE.csv)')
    return None


def run(args: argparse.Namespace) -> int:
    """`rw-ros simulate` with parsed arguments; the exit status."""
    from rw_ros.files.bags import BagError
    from rw_ros.model.tables import load_config
    from rw_ros.model.wheel.inputs import ScheduleError
    from rw_ros.offline.simulate import SimulationError
    from rw_ros.params.errors import ParameterError, ParamsFileError

    problem = _usage_problem(args)
    if problem is not None:
        return error('simulate', problem)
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
        quiet_stdout()
        return 0
    except (ParameterError, ParamsFileError, SimulationError, ScheduleError, BagError) as exc:
        return error('simulate', exc)
    except OSError as exc:
        return error('simulate', f'cannot write {exc.filename!r}: {exc.strerror}')
    except KeyboardInterrupt:
        print('rw-ros simulate: interrupted', file=sys.stderr)
        return INTERRUPTED
    return 0
