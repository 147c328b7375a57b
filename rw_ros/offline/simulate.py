"""The offline simulator behind ``rw-ros simulate``: the wheel model on a command profile, to CSV.

No ROS and no argparse here, so tests and benchmarks call it directly:

    config = load_config('config/seed_2015.yaml')
    rows = simulate(config, Profile.constant('torque', 0.05), duration_s=10.0)
    write_csv(rows, 'out/run.csv')

Semantics (doc/interface.md, "rw-ros command line"): the first row is the initial state at time 0,
then one row every ``1/rate_hz`` s; ``rate_hz`` (default ``publish_rate``) must divide
``physics_rate``. A profile holds each value from its time until the next; before its first time
the wheel is idle. A profile time that is not on a physics step takes effect at the first step at
or after it, as a command on the node takes effect at the next physics step. The reaction torque
of a row is ``−ΔH / T`` over the row's interval ``T`` (so a row split by a profile change is still
averaged over the whole interval); the wrench columns are impulse / ``T``; everything else is
instantaneous at the row's time.
"""

from __future__ import annotations

import csv
import io
import math
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from operator import attrgetter, itemgetter
from pathlib import Path
from typing import IO, Any

from rw_ros.interface.names import COMMAND_MODES, DEFAULT_WHEEL_FQN, command_topic
from rw_ros.interface.telemetry import BUS_VOLTAGE_TOPIC, COLUMNS, WHEEL_FIELDS
from rw_ros.model.bounds import MAX_DURATION_S
from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.inputs import (
    BusVoltageInput,
    CommandInput,
    Schedule,
    ScheduleError,
    Timed,
    apply_input,
    check_inputs,
)
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.params.input_files import read_text
from rw_ros.params.loader import namespace_of

"""Modes a command or a profile can drive (N·m, A, rad/s)."""


PROFILE_COLUMNS = ('time', 'value')

_STEP_TOLERANCE = 1e-9  # relative slack when a time is compared with a step or row boundary


class SimulationError(ValueError):
    """A simulation request that cannot run: bad rate, duration, profile or command."""


INPUT_KINDS = (*COMMAND_MODES, 'bus_voltage')
"""What a timed input can be: a command of a mode, or a bus voltage (V)."""


@dataclass(frozen=True)
class Command:
    """One timed input: at ``time_s`` (s since the start) a ``kind`` command of ``value``.

    ``kind`` is a mode (N·m, A, rad/s) or ``bus_voltage`` (V); it takes effect at the first
    physics step at or after its time, as on the node.
    """

    time_s: float
    kind: str
    value: float

    def timed(self) -> Timed:
        """The core's typed input of this command at its time."""
        item = (BusVoltageInput(self.value) if self.kind == 'bus_voltage'
                else CommandInput(self.kind, self.value))
        return Timed(self.time_s, item)


Row = dict[str, Any]
"""One output sample: column name -> float (str for mode, limits, faults; bool for clipped)."""


@dataclass(frozen=True)
class Profile:
    """A command profile: ``values[i]`` in ``mode`` held from ``times_s[i]`` until the next time.

    ``times_s`` is strictly increasing (s); before ``times_s[0]`` the wheel is idle. Units of the
    values: N·m (torque), A (current), rad/s (speed).
    """

    mode: str
    times_s: tuple[float, ...]
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        """Check the mode, lengths, finiteness and order."""
        if self.mode not in COMMAND_MODES:
            raise SimulationError(f'mode {self.mode!r}: expected one of '
                                  f'{", ".join(COMMAND_MODES)}')
        if len(self.times_s) != len(self.values) or not self.times_s:
            raise SimulationError('a profile needs at least one (time, value) pair, as many '
                                  f'times as values (got {len(self.times_s)} and '
                                  f'{len(self.values)})')
        for i, (t, v) in enumerate(zip(self.times_s, self.values, strict=False)):
            if not (math.isfinite(t) and math.isfinite(v)):
                raise SimulationError(f'profile entry {i}: time {t!r} s, value {v!r}: expected '
                                      'finite numbers')
            if abs(t) > MAX_DURATION_S:  # beyond, the time's physics step overflows
                raise SimulationError(f'profile entry {i}: time {t!r} s: expected a time in '
                                      f'[-{MAX_DURATION_S:g}, {MAX_DURATION_S:g}] s (the '
                                      'longest run)')
            if i and t <= self.times_s[i - 1]:
                raise SimulationError(f'profile entry {i}: time {t!r} s after '
                                      f'{self.times_s[i - 1]!r} s: expected strictly '
                                      'increasing times')

    @classmethod
    def constant(cls, mode: str, value: float) -> Profile:
        """A command held from time 0 for the whole run."""
        return cls(mode, (0.0,), (float(value),))

    def commands(self) -> list[Command]:
        """The profile as timed commands."""
        return [Command(t, self.mode, v) for t, v in zip(self.times_s, self.values, strict=True)]


def read_profile(path: str | Path, mode: str = 'torque') -> Profile:
    """Read a profile CSV with a header naming columns ``time`` (s) and ``value``; '#' comments."""
    path = Path(path)
    text = read_text(path, 'profile', SimulationError)  # refuses a FIFO, a device, a directory
    lines = [line for line in io.StringIO(text, newline='')
             if line.strip() and not line.lstrip().startswith('#')]
    reader = csv.reader(lines)
    header = [h.strip() for h in next(reader, [])]
    missing = [c for c in PROFILE_COLUMNS if c not in header]
    if missing:
        raise SimulationError(f'profile {str(path)!r}: header {",".join(header) or "(empty)"!r} '
                              f'lacks column(s) {", ".join(missing)}; expected a header with '
                              'columns time,value (time in s, value in N·m, A or rad/s by '
                              '--mode)')
    i_t, i_v = header.index('time'), header.index('value')
    times: list[float] = []
    values: list[float] = []
    for n, record in enumerate(reader, start=2):
        try:
            times.append(float(record[i_t]))
            values.append(float(record[i_v]))
        except (IndexError, ValueError):
            raise SimulationError(f'profile {str(path)!r}, data line {n}: {",".join(record)!r}: '
                                  'expected numbers in columns time and value') from None
    if not times:
        raise SimulationError(f'profile {str(path)!r}: no data rows after the header')
    try:
        return Profile(mode, tuple(times), tuple(values))
    except SimulationError as exc:
        raise SimulationError(f'profile {str(path)!r}: {exc}') from None


def steps_per_row(config: WheelConfig, rate_hz: float | None = None) -> int:
    """Physics steps per output row at ``rate_hz`` (default publish_rate); it must divide."""
    if rate_hz is None:
        return config.steps_per_publish
    if not (math.isfinite(rate_hz) and rate_hz > 0.0):
        raise SimulationError(f'output rate {rate_hz!r} Hz: expected a positive number')
    ratio = config.physics_rate / rate_hz
    n = round(ratio) if math.isfinite(ratio) else 0  # 1e-300 Hz: no whole number of steps
    if n < 1 or abs(ratio - n) > _STEP_TOLERANCE * ratio:
        divisors = [config.physics_rate / k for k in range(1, 11)
                    if float(config.physics_rate / k).is_integer()]
        raise SimulationError(f'output rate {rate_hz!r} Hz: expected a rate that divides '
                              f'physics_rate = {config.physics_rate!r} Hz exactly (e.g. '
                              f'{", ".join(f"{d:g}" for d in divisors[:5])} Hz)')
    return n


MAX_ROWS = 10_000_000
"""Most rows (or closed-loop cycles) one offline run computes: a few GB of CSV, an hour or so."""


def row_count(duration_s: float, rate_hz: float) -> int:
    """Rows after the initial one: the last row is the last multiple of 1/rate within duration;
    a run of more than MAX_ROWS rows is refused."""
    if not (math.isfinite(duration_s) and duration_s >= 0.0):
        raise SimulationError(f'duration {duration_s!r} s: expected a finite number >= 0')
    x = duration_s * rate_hz
    rows = math.floor(x + _STEP_TOLERANCE * max(1.0, x))
    if rows > MAX_ROWS:
        raise SimulationError(f'duration {duration_s:g} s at {rate_hz:g} Hz is {rows} rows, over '
                              f'the limit of {MAX_ROWS}: split the run or lower --rate')
    return rows


def check_request(config: WheelConfig, profile: Profile | None,
                  bus_voltage_v: float | None = None) -> None:
    """Refuse commands the model cannot take (current/speed without the motor), bad voltages."""
    if profile is not None and profile.mode in ('current', 'speed') and not config.has_motor:
        raise SimulationError(f'{profile.mode} commands need the motor of the proposed model '
                              f'(model is {config.model!r}); use torque, or model: proposed')
    if bus_voltage_v is not None and not (math.isfinite(bus_voltage_v) and bus_voltage_v >= 0.0):
        raise SimulationError(f'bus voltage {bus_voltage_v!r} V: expected a finite number >= 0')


def _cell_plan() -> tuple[Any, Any, Any, tuple[int, ...]]:
    """How `output_cells` gathers a row: (scalar getter, vector getter, the order of COLUMNS in
    [time, scalars, vectors' components], the positions of the ';'-joined list columns)."""
    fields = {f.column: f for f in WHEEL_FIELDS}
    scalars = [f.output for f in WHEEL_FIELDS if f.index is None]
    vectors = list(dict.fromkeys(f.output for f in WHEEL_FIELDS if f.index is not None))
    order = [0]
    for column in COLUMNS[1:]:
        f = fields[column]
        order.append(1 + scalars.index(f.output) if f.index is None else
                     1 + len(scalars) + 3 * vectors.index(f.output) + f.index)
    joined = tuple(i for i, c in enumerate(COLUMNS) if i and fields[c].kind == 'list')
    return attrgetter(*scalars), attrgetter(*vectors), itemgetter(*order), joined


_SCALARS, _VECTORS, _ORDER, _JOINED = _cell_plan()


def output_cells(time_s: float, out: Output) -> list[Any]:
    """One CSV row's values in `COLUMNS` order from the wheel's state at the row time and the row
    interval's averages: each field of `rw_ros.interface.telemetry.WHEEL_FIELDS` from its
    `Output` attribute (vector components as floats, lists joined by ';')."""
    # Gathered by C getters (one call for the scalars, one `tolist` per vector, one reorder)
    # rather than a Python step per column: the columns are a sixth of a row's formatting.
    values = [time_s, *_SCALARS(out)]
    for vector in _VECTORS(out):
        values += vector.tolist()
    cells = list(_ORDER(values))
    for i in _JOINED:
        cells[i] = ';'.join(cells[i])
    return cells


def output_row(time_s: float, out: Output) -> Row:
    """One CSV row (`COLUMNS` -> value) as `output_cells` gives it."""
    return dict(zip(COLUMNS, output_cells(time_s, out), strict=True))


def simulate(config: WheelConfig, profile: Profile | None, duration_s: float,
             rate_hz: float | None = None, bus_voltage_v: float | None = None,
             node_fqn: str = DEFAULT_WHEEL_FQN,
             progress: Callable[[int, int], None] | None = None,
             scenario: Sequence[Timed] = ()) -> Iterator[Row]:
    """Yield the rows of a run: time 0 (initial state), then every 1/rate_hz s to duration_s.

    ``profile`` None leaves the wheel idle (coasting on friction). ``bus_voltage_v`` (V) replaces
    ``motor.bus_voltage``. ``progress(rows_done, rows_total)`` is called after each row.
    ``scenario``: timed inputs (`rw_ros.model.wheel.inputs.load_scenario`) played with the profile.
    Raises SimulationError (before the first row) for a request that cannot run.
    """
    outputs = simulate_outputs(config, profile.commands() if profile is not None else [],
                               duration_s, rate_hz, bus_voltage_v, node_fqn, progress,
                               scenario=scenario)
    return (output_row(t, out) for t, out in outputs)


def simulate_outputs(config: WheelConfig, commands: Sequence[Command], duration_s: float,
                     rate_hz: float | None = None, bus_voltage_v: float | None = None,
                     node_fqn: str = DEFAULT_WHEEL_FQN,
                     progress: Callable[[int, int], None] | None = None,
                     strict: bool = True,
                     scenario: Sequence[Timed] = ()) -> Iterator[tuple[float, Output]]:
    """Yield (time s, Output) of a run driven by timed ``commands`` and a ``scenario``.

    The scenario's entries and the commands form one `Schedule` (at the same physics step, the
    scenario's first, as on the node). ``strict``: the whole schedule is validated before the
    first row and a refusal is a SimulationError; otherwise refusals are counted in the outputs'
    ``rejected_commands``, as the node does (a replayed session).
    """
    n_row = steps_per_row(config, rate_hz)
    rate = config.physics_rate / n_row if rate_hz is None else float(rate_hz)
    total_rows = row_count(duration_s, rate)
    for mode in {c.kind for c in commands} & {'current', 'speed'}:
        check_request(config, Profile.constant(mode, 0.0))
    check_request(config, None, bus_voltage_v)
    timed = [*scenario, *(c.timed() for c in commands)]
    if strict:
        try:
            check_inputs(config, timed, 'profile and scenario')
        except ScheduleError as exc:
            raise SimulationError(str(exc)) from None
    return _run(config, Schedule(timed, config.physics_rate), rate, n_row, total_rows,
                bus_voltage_v, node_fqn, progress)


def _run(config: WheelConfig, schedule: Schedule, rate_hz: float, n_row: int,
         total_rows: int, bus_voltage_v: float | None, node_fqn: str,
         progress: Callable[[int, int], None] | None) -> Iterator[tuple[float, Output]]:
    """The stepping loop of `simulate_outputs`, after its checks."""
    wheel = Wheel(config, namespace_of(node_fqn))
    if bus_voltage_v is not None:
        wheel.set_bus_voltage(bus_voltage_v)

    def action(item: object) -> Callable[[], None]:
        return lambda: apply_input(wheel, item)  # type: ignore[arg-type]

    yield 0.0, wheel.initial_output()
    for k in range(1, total_rows + 1):
        inputs = [(step, action(item)) for step, item in schedule.take((k - 1) * n_row, n_row)]
        out = wheel.advance(n_row, inputs)
        yield k / rate_hz, out
        if progress is not None:
            progress(k, total_rows)


def _cell(value: Any) -> Any:
    """A value whose `str` is its CSV text: floats round-trip exactly (repr, never -0.0),
    booleans as 0/1, None empty (as the csv module writes it)."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return repr(value + 0.0)  # -0.0 + 0.0 is 0.0: no "-0.0" in the file
    return '' if value is None else value


def write_csv(rows: Iterable[Row | list[Any]], path: str | Path | IO[str]) -> int:
    """Write rows (`Row`s, or `output_cells` lists in COLUMNS order) under the header COLUMNS to
    a path (folders created) or stream; row count."""
    if isinstance(path, (str, Path)):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open('w', newline='', encoding='utf-8') as f:
            return write_csv(rows, f)
    writer = csv.writer(path, lineterminator='\n')
    writer.writerow(COLUMNS)
    count = 0
    values = itemgetter(*COLUMNS)
    commas = len(COLUMNS) - 1
    write = path.write
    for row in rows:
        # A float as itself (+ 0.0): its str is its repr, what `_cell` and the csv module write,
        # without a Python call per cell. The row joined as it is (a third of `rw-ros simulate`'s
        # time was the csv module's per-cell work) is csv.writer's very line unless a cell holds
        # a comma, a quote or a line break (the only cells it quotes); such a row goes to it.
        cells = [v + 0.0 if type(v) is float else _cell(v)
                 for v in (values(row) if type(row) is dict else row)]
        line = ','.join(map(str, cells))
        if line.count(',') == commas and '"' not in line and '\n' not in line \
                and '\r' not in line:
            write(line + '\n')
        else:
            writer.writerow(cells)
        count += 1
    return count


class ProgressBar:
    """A one-line progress bar on a terminal stream; silent when the stream is not a TTY.

    It appears only once a run has taken ``delay_s`` seconds, so short runs print nothing.
    `note`, if set, ends the line (a campaign's runs done, failed and rate).
    """

    note = ''

    def __init__(self, stream: IO[str] | None = None, delay_s: float = 0.5,
                 width: int = 30, label: str = 'simulating') -> None:
        self._stream = stream if stream is not None else sys.stderr
        isatty = getattr(self._stream, 'isatty', None)
        self.enabled = bool(isatty and isatty())
        self._delay_s = delay_s
        self._width = width
        self._label = label
        self._start = time.monotonic()
        self._last_draw = -math.inf
        self._drawn = False

    def __call__(self, done: int, total: int) -> None:
        """Redraw at most ten times a second: fraction done, elapsed and remaining time."""
        if not self.enabled or total <= 0:
            return
        now = time.monotonic()
        elapsed = now - self._start
        if elapsed < self._delay_s or (now - self._last_draw < 0.1 and done < total):
            return
        self._last_draw = now
        frac = min(1.0, done / total)
        filled = round(frac * self._width)
        eta = elapsed * (1.0 - frac) / frac if frac > 0.0 else math.inf
        bar = '#' * filled + '-' * (self._width - filled)
        self._stream.write(f'\r{self._label} [{bar}] {100.0 * frac:5.1f}%  '
                           f'{elapsed:5.1f} s, {eta:5.1f} s left{self.note} ')
        self._stream.flush()
        self._drawn = True

    def close(self) -> None:
        """End the bar's line, if one was drawn."""
        if self._drawn:
            self._stream.write('\n')
            self._stream.flush()
            self._drawn = False


def _command_topic(prefix: str, kind: str) -> str:
    topic = BUS_VOLTAGE_TOPIC if kind == 'bus_voltage' else command_topic(kind)
    return f'{prefix}/{topic}'


def write_bag(outputs: Iterable[tuple[float, Output]], path: str | Path, config: WheelConfig,
              node_fqn: str = DEFAULT_WHEEL_FQN, commands: Sequence[Command] = (),
              rate_hz: float | None = None, start_ns: int = 0) -> int:
    """Write a run as wheel_node publishes it: a bag of its telemetry topics and commands.

    Messages are wheel_node's own (`TelemetryMessages`), stamped ``start_ns + round(k·1e9/rate)``
    and received at their stamps; each command is on its topic at its time. Returns the number
    of cycles; a failure removes the directory.
    """
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from rw_ros.files.bags import COMMAND_QOS, TELEMETRY_QOS, BagWriter, quiet_message_support
    from rw_ros.interface.names import hardware_id, status_name
    from rw_ros.interface.telemetry import FLOAT64, WHEEL_TELEMETRY
    from rw_ros.nodes.conversions import TelemetryMessages, cycle_offset_ns

    quiet_message_support()
    rate = config.physics_rate / steps_per_row(config, rate_hz)
    namespace = namespace_of(node_fqn)
    prefix = namespace.rstrip('/')
    builder = TelemetryMessages(config.frame_id, config.joint_name, status_name(node_fqn),
                                hardware_id(namespace))
    pending = sorted(commands, key=lambda c: c.time_s)
    cycles = 0
    with BagWriter(path) as bag:
        for topic, msgtype in WHEEL_TELEMETRY.items():
            bag.add_topic(f'{prefix}/{topic}', msgtype, [TELEMETRY_QOS])
        for kind in dict.fromkeys(c.kind for c in pending):
            bag.add_topic(_command_topic(prefix, kind), FLOAT64, [COMMAND_QOS])
        for k, (_, out) in enumerate(outputs):
            stamp = start_ns + cycle_offset_ns(k, rate)
            while pending and start_ns + round(pending[0].time_s * 1e9) <= stamp:
                c = pending.pop(0)
                bag.write(_command_topic(prefix, c.kind), max(0, start_ns + round(c.time_s * 1e9)),
                          serialize_message(Float64(data=float(c.value))))
            for topic, msg in builder.build(out, stamp).items():
                bag.write(f'{prefix}/{topic}', stamp, serialize_message(msg))
            cycles += 1
    return cycles


def replay_inputs(bag_path: str | Path, node_fqn: str) -> tuple[list[Command], float]:
    """The commands a recorded wheel received, at their receive times, and the run's length (s).

    Times are relative to the wheel's cycle 0, as the node's own clock sees them: the stamp of a
    recorded ``status`` minus its ``model_time_s`` (a recording may start after the wheel did),
    else the first ``joint_states``. Raises BagError for a bag without that wheel.
    """
    from rw_ros.files.bags import BagError, open_bag
    from rw_ros.interface.names import STATUS_TOPIC
    from rw_ros.interface.telemetry import JOINT_STATES_TOPIC, WHEEL_COMMANDS, commands, stamp_ns

    prefix = namespace_of(node_fqn).rstrip('/')
    status = f'{prefix}/{STATUS_TOPIC}'
    topics = [f'{prefix}/{JOINT_STATES_TOPIC}', status] + [f'{prefix}/{t}' for t in WHEEL_COMMANDS]
    bag = open_bag(bag_path, topics)
    stamps = [stamp_ns(m) for _, m in bag.messages.get(f'{prefix}/{JOINT_STATES_TOPIC}', [])]
    if not stamps:
        wheels = ', '.join(w or '/' for w in bag.wheels()) or 'none'
        raise BagError(f'{str(bag_path)!r} has no {prefix}/joint_states to replay (wheels in it: '
                       f'{wheels}; pick one with --node /NS/wheel_node)')
    t_start = cycle_zero_ns(bag.messages.get(status, []), stamps[0])
    inputs = [Command((t - t_start) * 1e-9, kind, value)
              for t, kind, value in commands(bag.messages, prefix)]
    return inputs, (stamps[-1] - t_start) * 1e-9


def cycle_zero_ns(status: Sequence[tuple[int, Any]], first_stamp_ns: int) -> int:
    """The stamp (ns) of a wheel's cycle 0: a status stamp minus its model time, else the first
    stamp recorded (a recording from the wheel's start)."""
    from rw_ros.interface.telemetry import stamp_ns

    for _, msg in status:
        for entry in msg.status[:1]:
            values = {kv.key: kv.value for kv in entry.values}
            if 'model_time_s' in values:
                return stamp_ns(msg) - round(float(values['model_time_s']) * 1e9)
    return first_stamp_ns
