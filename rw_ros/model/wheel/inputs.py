"""The wheel's inputs as typed events, and timed schedules of them (scenario timelines).

One set of input events (a command, a bus voltage, a parameter change, a fault cleared, latched
faults cleared, a reset, the body's acceleration) is applied to a `Wheel` by `apply_input`, the one
place that turns an input into a call on the core. wheel_node queues the events it receives,
`rw-ros simulate` turns a profile and a scenario into a `Schedule`, and both play a scenario file
the same way: each entry at the first physics step at or after its time (model time since start
or reset). `check_inputs` validates a whole timeline on a scratch wheel before anything runs, so
a bad value is refused before the first row or cycle, by the same rules as at run time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rw_ros.model.bounds import MAX_DURATION_S
from rw_ros.model.wheel import MODES, Wheel
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig
from rw_ros.params.errors import ParameterError
from rw_ros.params.input_files import read_text

_STEP_TOLERANCE = 1e-9  # relative slack when a time is compared with a step boundary


class ScheduleError(ValueError):
    """A timeline that cannot run: out of order, unknown parameter, bad value; one line."""


@dataclass(frozen=True)
class CommandInput:
    """A command: `mode` (idle, torque, current, speed, pwm) and its value (N·m, A, rad/s, -)."""

    mode: str
    value: float = 0.0


@dataclass(frozen=True)
class BusVoltageInput:
    """A bus voltage message, V."""

    voltage_v: float


@dataclass(frozen=True)
class ParameterInput:
    """Run-time parameter changes, applied atomically: (dotted name, value) pairs."""

    changes: tuple[tuple[str, Any], ...]

    @classmethod
    def of(cls, changes: Mapping[str, Any]) -> ParameterInput:
        """From a mapping of dotted names to values."""
        return cls(tuple(changes.items()))

    @classmethod
    def between(cls, before: WheelConfig, after: WheelConfig) -> ParameterInput:
        """The changes that turn config `before` into `after`."""
        old, new = WHEEL.to_flat(before), WHEEL.to_flat(after)
        return cls(tuple((k, v) for k, v in new.items() if old[k] != v))


@dataclass(frozen=True)
class FaultClearInput:
    """A fault `fault.NAME` set back to its healthy default; refused if it is not set."""

    name: str


@dataclass(frozen=True)
class ClearFaultsInput:
    """Clear the latched faults (the overspeed latch), as the `~/clear_faults` service does."""


@dataclass(frozen=True)
class ResetInput:
    """Back to the initial state (speed, angle, current, counters, latch, mode idle)."""


@dataclass(frozen=True)
class BodyAccelInput:
    """The body's angular acceleration, rad/s², body frame."""

    vector: tuple[float, float, float]


Input = (CommandInput | BusVoltageInput | ParameterInput | FaultClearInput | ClearFaultsInput
         | ResetInput | BodyAccelInput)


@dataclass(frozen=True)
class Refusal:
    """An input the wheel refused: what kind (`torque`, `bus_voltage`, `parameter`, ...), why."""

    what: str
    reason: str


@dataclass(frozen=True)
class Timed:
    """One input at `time_s` (s of model time since start or reset)."""

    time_s: float
    input: Input


def fault_default(name: str) -> Any:
    """The healthy value of fault parameter `fault.NAME` (KeyError for an unknown fault)."""
    return WHEEL.specs[f'fault.{name}'].default


def apply_input(wheel: Wheel, item: Input) -> Refusal | None:
    """Apply one input to the wheel now (between steps); return why it was refused, or None."""
    if isinstance(item, CommandInput):
        result = wheel.set_command(item.mode, item.value)
        if result.accepted or result.lost:
            return None
        return Refusal(item.mode, result.reason)
    if isinstance(item, BusVoltageInput):
        if wheel.set_bus_voltage(item.voltage_v):
            return None
        return Refusal('bus_voltage', f'{item.voltage_v!r} (a finite value >= 0.0 V)')
    if isinstance(item, BodyAccelInput):
        if wheel.set_body_acceleration(item.vector):
            return None
        return Refusal('accel', f'{item.vector!r} (finite rad/s², body frame)')
    if isinstance(item, (ParameterInput, FaultClearInput)):
        return _apply_parameters(wheel, item)
    if isinstance(item, ClearFaultsInput):
        wheel.clear_faults()
        return None
    if isinstance(item, ResetInput):
        wheel.reset()
        return None
    raise TypeError(f'not a wheel input: {item!r}')


def _apply_parameters(wheel: Wheel, item: ParameterInput | FaultClearInput) -> Refusal | None:
    if isinstance(item, FaultClearInput):
        name = f'fault.{item.name}'
        healthy = fault_default(item.name)
        if WHEEL.to_flat(wheel.config)[name] == healthy:
            return Refusal('fault', f'{name} cleared, but it is not set (it is {healthy!r})')
        changes: Mapping[str, Any] = {name: healthy}
    else:
        changes = dict(item.changes)
    try:
        wheel.update_config(WHEEL.replace(wheel.config, changes))
    except ParameterError as err:
        return Refusal('parameter', str(err))
    return None


def input_step(time_s: float, physics_rate_hz: float) -> int:
    """The physics step an input at time_s takes effect at: the first at or after it."""
    x = time_s * physics_rate_hz
    return max(0, math.ceil(x - _STEP_TOLERANCE * max(1.0, abs(x))))


class Schedule:
    """Timed inputs by physics step, taken interval by interval (`take`), rewound on a reset."""

    def __init__(self, timed: Sequence[Timed], physics_rate_hz: float) -> None:
        steps = [(input_step(t.time_s, physics_rate_hz), t) for t in timed]
        steps.sort(key=lambda pair: pair[0])  # stable: at one step, in the order given
        self._steps = [(step, t.input) for step, t in steps]
        self._timed = [t for _, t in steps]
        self._next = 0

    @property
    def timed(self) -> list[Timed]:
        """The inputs in the order they are applied."""
        return list(self._timed)

    def __len__(self) -> int:
        return len(self._steps)

    def rewind(self) -> None:
        """Play again from model time 0 (after a reset)."""
        self._next = 0

    def take(self, first_step: int, n_steps: int) -> list[tuple[int, Input]]:
        """The inputs due before step first_step + n_steps, as (offset from first_step, input).

        Inputs whose step has passed (offset < 0) come at offset 0.
        """
        out = []
        end = first_step + n_steps
        while self._next < len(self._steps) and self._steps[self._next][0] < end:
            step, item = self._steps[self._next]
            out.append((max(0, step - first_step), item))
            self._next += 1
        return out


def check_inputs(config: WheelConfig, timed: Sequence[Timed], source: str = 'inputs') -> None:
    """Validate a whole timeline before it runs: each input applied in time order to a scratch
    wheel (no stepping), so the core's own rules refuse it; raises ScheduleError, one line."""
    for i, t in enumerate(timed):  # before Schedule turns the times into step numbers
        if not (math.isfinite(t.time_s) and 0.0 <= t.time_s <= MAX_DURATION_S):
            raise ScheduleError(f'{source}: entry {i}: time {t.time_s!r} s: expected a time in '
                                f'[0, {MAX_DURATION_S:g}] s (the longest run)')
    scratch = Wheel(config)
    for i, t in enumerate(Schedule(timed, config.physics_rate).timed):
        refusal = apply_input(scratch, t.input)
        if refusal is not None:
            raise ScheduleError(f'{source}: entry {i} (time {t.time_s!r} s): {refusal.reason}')


# ---------------------------------------------------------------------------------- scenarios
_ENTRY_KINDS = ('parameter', 'fault', 'command')


def load_scenario(path: str | Path, config: WheelConfig) -> list[Timed]:
    """Read and validate a scenario file (a YAML list of {time, parameter|fault|command, value}).

    Times strictly increasing (s); `fault: NAME` is `parameter: fault.NAME`, and with `clear:
    true` instead of a value sets it back to healthy (refused if not set). Raises ScheduleError.
    """
    source = f'scenario {str(path)!r}'
    text = read_text(path, 'scenario', ScheduleError)  # refuses a FIFO, a device, a directory
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ScheduleError(f'{source}: not YAML: {" ".join(str(exc).split())}') from None
    timed = parse_scenario(doc, source)
    check_inputs(config, timed, source)
    return timed


def parse_scenario(doc: Any, source: str = 'scenario') -> list[Timed]:
    """The timed inputs of a parsed scenario document (order and names checked, not values)."""
    if not isinstance(doc, list) or not doc:
        raise ScheduleError(f'{source}: expected a non-empty YAML list of entries like '
                            '{time: 120.0, parameter: fault.friction_factor, value: 3.0}')
    out: list[Timed] = []
    last = -math.inf
    for i, entry in enumerate(doc):
        where = f'{source}: entry {i}'
        if not isinstance(entry, Mapping):
            raise ScheduleError(f'{where}: {entry!r}: expected a mapping with time and one of '
                                f'{", ".join(_ENTRY_KINDS)}')
        t = entry.get('time')
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) \
                or not 0.0 <= t <= MAX_DURATION_S:
            raise ScheduleError(f'{where}: time {t!r}: expected a number of seconds in [0, '
                                f'{MAX_DURATION_S:g}] (the longest run)')
        if t <= last:
            raise ScheduleError(f'{where}: time {t!r} s after {last!r} s: expected strictly '
                                'increasing times')
        last = float(t)
        out.append(Timed(float(t), _entry_input(entry, f'{where} (time {t!r} s)')))
    return out


def _entry_input(entry: Mapping[str, Any], where: str) -> Input:
    kinds = [k for k in _ENTRY_KINDS if k in entry]
    extra = set(entry) - {'time', 'value', 'clear', *_ENTRY_KINDS}
    if len(kinds) != 1 or extra:
        raise ScheduleError(f'{where}: keys {sorted(map(str, entry))}: expected time, one of '
                            f'{", ".join(_ENTRY_KINDS)}, and value (or clear: true for a fault)')
    kind = kinds[0]
    name = entry[kind]
    if kind == 'command':
        if name not in MODES:
            raise ScheduleError(f'{where}: command {name!r}: expected one of {", ".join(MODES)}')
        value = entry.get('value', 0.0)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ScheduleError(f'{where}: command value {value!r}: expected a number')
        return CommandInput(name, float(value))
    if kind == 'fault':
        if not isinstance(name, str) or f'fault.{name}' not in WHEEL.specs:
            known = ', '.join(n[len('fault.'):] for n in WHEEL.specs if n.startswith('fault.'))
            raise ScheduleError(f'{where}: fault {name!r}: unknown; the faults are {known}')
        if entry.get('clear') is True and 'value' not in entry:
            return FaultClearInput(name)
        name = f'fault.{name}'
    if 'value' not in entry:
        raise ScheduleError(f'{where}: {kind} {name!r} has no value')
    try:
        value = WHEEL.check_value(name, entry['value'])
    except ParameterError as err:
        raise ScheduleError(f'{where}: {err}') from None
    return ParameterInput(((name, list(value) if isinstance(value, tuple) else value),))
