"""The closed loop offline, in one process and without ROS (`rw-ros loop`, doc/interface.md).

One params file describes the spacecraft: a `/rwN/wheel_node` section per wheel (or shared ones),
`/spacecraft_node` and `/attitude_controller_node`. The loop runs the same core classes as the
live nodes, with their timing:

- every wheel advances one telemetry cycle (`physics_rate / publish_rate` physics steps) and
  reports its `wrench` and `momentum` stamped at the cycle's end, `round(k·1e9/publish_rate)` ns;
- the spacecraft integrates that period from them (doc/model.md §9) and publishes `imu` at its
  `publish_rate`;
- the controller ticks at `control_rate` on the latest `imu` sample, with the wheels' latest
  momentum and speeds; its commands reach the wheels at their next physics step, the first of
  the next cycle;
- body coupling (doc/model.md §9, issue 9): each wheel integrates `I (Ω̇ + â·ω̇) = τ_m − τ_f`
  with the body's angular acceleration held over the cycle. The wheels step before the body,
  so the cycle's ω̇ is predicted: the last two cycles' mean ω̇ extrapolated, plus the deficit,
  what the body's rate has changed by so far minus what the wheels have been fed
  (`BodyCoupling`). The acceleration the wheels have integrated then equals the body's rate
  change up to the last cycle's prediction error, and total momentum is conserved whatever
  the prediction, since the spacecraft integrates H = J ω + h.

Everything is deterministic: the same file gives the same rows, bit for bit.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from rw_ros.interface import names
from rw_ros.interface.closed_loop import error_angle_deg, loop_column_names
from rw_ros.model.attitude import CONTROLLER, AttitudeController, ControllerConfig, ControlOutput
from rw_ros.model.spacecraft import SPACECRAFT, BodyState, Spacecraft, SpacecraftConfig
from rw_ros.model.tables import read_node_params
from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.inputs import Input, apply_input
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig
from rw_ros.params.errors import ParameterError

SPACECRAFT_NODE = names.fqn('/', names.SPACECRAFT_NODE)
CONTROLLER_NODE = names.fqn('/', names.CONTROLLER_NODE)


Recorder = Callable[[int, str, object], None]
"""`record(stamp_ns, what, value)` of `ClosedLoop.run`: what the live nodes would publish."""


class LoopError(ValueError):
    """A params file whose sections do not make one closed loop (rates, wheel lists)."""


@dataclass(frozen=True)
class LoopSetup:
    """The validated configs of every node of one closed loop."""

    spacecraft: SpacecraftConfig
    controller: ControllerConfig
    wheels: dict[str, WheelConfig]  # namespace -> config, in the spacecraft's order


@dataclass(frozen=True)
class WheelEvent:
    """An input (a fault, say) for one wheel at `time_s` (s of model time) of a closed loop.

    `ClosedLoop` applies it between two wheel cycles, before the first cycle that starts at or
    after `time_s` (the loop's wheels advance a whole cycle at a time; a wheel_node applies its
    scenario at the physics step instead).
    """

    time_s: float
    namespace: str
    input: Input


def wheel_node_name(namespace: str) -> str:
    """Fully qualified name of a wheel's node (`/rw1` -> `/rw1/wheel_node`)."""
    return names.fqn(namespace, names.WHEEL_NODE)


def load_loop(path: str | Path) -> LoopSetup:
    """Read and validate every node's section of a closed-loop params file, each by its table."""
    source = str(path)

    def read(table: Any, node_fqn: str) -> Any:  # another node's keys of `/**:` left to it
        return table.from_flat(read_node_params(path, node_fqn, table), source)

    sc = read(SPACECRAFT, SPACECRAFT_NODE)
    ctl = read(CONTROLLER, CONTROLLER_NODE)
    if sorted(ctl.wheels) != sorted(sc.wheels):
        raise ParameterError('wheels', list(ctl.wheels), 'the same wheels as spacecraft_node '
                             f'({list(sc.wheels)}), for the offline loop', source)
    wheels = {ns: read(WHEEL, wheel_node_name(ns)) for ns in sc.wheels}
    rates = {c.publish_rate for c in wheels.values()}
    if len(rates) != 1:
        raise LoopError(f'{source}: the wheels publish at different rates {sorted(rates)} Hz; '
                        'the offline loop needs one publish_rate for every wheel')
    wheel_rate = rates.pop()
    _check_divides(source, 'spacecraft_node publish_rate', sc.publish_rate, 'the wheels\' '
                   'publish_rate', wheel_rate)
    _check_divides(source, 'attitude_controller_node control_rate', ctl.control_rate,
                   'spacecraft_node publish_rate', sc.publish_rate)
    return LoopSetup(sc, ctl, wheels)


def _check_divides(source: str, what: str, rate: float, of: str, of_rate: float) -> None:
    ratio = of_rate / rate
    if round(ratio) < 1 or abs(ratio - round(ratio)) > 1e-9 * ratio:
        raise LoopError(f'{source}: {what} = {rate!r} Hz must divide {of} = {of_rate!r} Hz '
                        '(the offline loop samples on the wheels\' cycles)')


def settle_time_s(times_s: NDArray[np.float64], error_deg: NDArray[np.float64],
                  threshold_deg: float) -> float:
    """First time after which the error stays below the threshold, s (inf if it never does)."""
    above = np.nonzero(error_deg >= threshold_deg)[0]
    if len(above) == 0:
        return float(times_s[0])
    if above[-1] == len(times_s) - 1:
        return math.inf
    return float(times_s[above[-1] + 1])


class BodyCoupling:
    """The body's angular acceleration fed to the wheels each cycle, and what it missed (SI).

    Before a cycle the wheels get `next_accel()`: the mean ω̇ of the last two cycles extrapolated
    linearly to this one, plus the deficit ∫(ω̇_body − α_fed) dt over the cycles so far, spread
    over one cycle. After the body has integrated the cycle, `account` books its mean ω̇. The
    deficit is then the acceleration integral the wheels have not yet seen, only the last
    cycle's prediction error times the cycle (nothing accumulates); its largest magnitude
    (rad/s, body frame) is kept as the coupling's error bound.
    """

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self._last = (0.0, 0.0, 0.0)  # mean ω̇ of the last cycle, rad/s², body frame
        self._before = (0.0, 0.0, 0.0)  # and of the cycle before it
        self._fed = (0.0, 0.0, 0.0)
        self.deficit_rad_s = (0.0, 0.0, 0.0)
        self.max_deficit_rad_s = 0.0

    def next_accel(self) -> tuple[float, float, float]:
        """The acceleration to hold over the next cycle, rad/s², body frame."""
        a, b, d, t = self._last, self._before, self.deficit_rad_s, self.period_s
        self._fed = (2.0 * a[0] - b[0] + d[0] / t, 2.0 * a[1] - b[1] + d[1] / t,
                     2.0 * a[2] - b[2] + d[2] / t)
        return self._fed

    def account(self, accel_rad_s2: tuple[float, float, float], dt_s: float) -> None:
        """Book the body's mean ω̇ over the cycle just integrated (length dt_s, s)."""
        f, d, t = self._fed, self.deficit_rad_s, self.period_s
        self.deficit_rad_s = d = (d[0] + accel_rad_s2[0] * dt_s - f[0] * t,
                                  d[1] + accel_rad_s2[1] * dt_s - f[1] * t,
                                  d[2] + accel_rad_s2[2] * dt_s - f[2] * t)
        self.max_deficit_rad_s = max(self.max_deficit_rad_s,
                                     math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]))
        self._before, self._last = self._last, accel_rad_s2


class ClosedLoop:
    """N wheels, the spacecraft and the controller, stepped with the live nodes' timing.

    A wheel is coupled to the body (`I â·ω̇`) when its section names a `body_accel_topic`, as the
    live wheel_node then follows the spacecraft's `accel`: one file, the same physics live and
    offline. `body_coupling=False` puts every wheel on a fixed base. `events` (`WheelEvent`)
    are applied to their wheels as the run reaches them; one a wheel refuses is a LoopError.
    """

    def __init__(self, setup: LoopSetup, body_coupling: bool = True,
                 events: Sequence[WheelEvent] = ()) -> None:
        self.setup = setup
        self.names = tuple(setup.spacecraft.wheels)
        self.wheels = [Wheel(setup.wheels[ns], ns) for ns in self.names]
        self.spacecraft = Spacecraft(setup.spacecraft)
        self.controller = AttitudeController(setup.controller)
        # the controller lists its wheels in its own order
        self._ctl_order = [self.names.index(ns) for ns in setup.controller.wheels]
        first = setup.wheels[self.names[0]]
        self._rate_hz = first.publish_rate
        self._imu_every = round(first.publish_rate / setup.spacecraft.publish_rate)
        self._control_every = self._imu_every * round(setup.spacecraft.publish_rate
                                                      / setup.controller.control_rate)
        self.commands = np.zeros(len(self.names))  # per wheel, spacecraft order
        self.mode = setup.controller.command_mode
        self._target: tuple[object, list[float]] = (None, [])
        self._coupled = [w for ns, w in zip(self.names, self.wheels, strict=True)
                         if body_coupling and setup.wheels[ns].body_accel_topic]
        self.coupling = BodyCoupling(first.steps_per_publish / first.physics_rate) \
            if self._coupled else None
        for event in events:
            if event.namespace not in self.names:
                raise LoopError(f'an event for wheel {event.namespace!r}, not one of the '
                                f'loop\'s wheels {list(self.names)}')
        self.events = sorted(events, key=lambda e: e.time_s)

    @property
    def columns(self) -> tuple[str, ...]:
        """CSV columns (`rw_ros.interface.closed_loop`): the body's, then per wheel."""
        return loop_column_names(self.names)

    def stamp_s(self, k: int) -> float:
        """Stamp of wheel cycle k, s: whole nanoseconds, as wheel_node stamps it."""
        return round(k * 1e9 / self._rate_hz) * 1e-9

    def run(self, duration_s: float, rate_hz: float | None = None,
            record: Recorder | None = None) -> Iterator[list[float]]:
        """Yield one row (values in `columns` order) every 1/rate s from time 0 to duration.

        `rate_hz` (default: spacecraft publish_rate) must divide the wheels' publish rate.
        `record(stamp_ns, what, value)`, if given, sees what the live nodes publish, as they
        stamp it: every cycle `'wheels'` (the outputs, spacecraft order), at the spacecraft's
        publish rate `'body'` (its `BodyState`), at each tick `'control'` (the `ControlOutput`
        and the commands sent, spacecraft order).
        """
        every = self._row_every(rate_hz)
        cycles = round(duration_s * self._rate_hz)
        outputs = [w.initial_output() for w in self.wheels]
        body = self._feed(0, outputs)
        control = self._control(body, outputs)
        if record is not None:
            self._record(record, 0, outputs, body, control)
        yield self._row(body, control, outputs)
        coupling = self.coupling
        steps = [(w.advance, w.config.steps_per_publish) for w in self.wheels]
        events = list(self.events)
        for k in range(1, cycles + 1):
            if events:
                self._apply_due(events, self.stamp_s(k - 1))
            if coupling is not None:
                accel = coupling.next_accel()
                for w in self._coupled:
                    w.set_body_acceleration(accel)
            outputs = [advance(n) for advance, n in steps]
            t0 = body.time_s
            body = self._feed(k, outputs)
            if coupling is not None:
                coupling.account(tuple(body.accel_body_rad_s2.tolist()), body.time_s - t0)
            tick = k % self._control_every == 0
            if tick:
                control = self._control(body, outputs)
            if record is not None:
                self._record(record, k, outputs, body, control if tick else None)
            if k % every == 0:
                yield self._row(body, control, outputs)

    def _apply_due(self, events: list[WheelEvent], start_s: float) -> None:
        """Apply (and drop) the events due at a cycle that starts at start_s, s."""
        while events and events[0].time_s <= start_s + 1e-9:
            event = events.pop(0)
            refusal = apply_input(self.wheels[self.names.index(event.namespace)], event.input)
            if refusal is not None:
                raise LoopError(f'wheel {event.namespace} refused {event.input} at '
                                f'{start_s:g} s: {refusal.reason}')

    def _record(self, record: Recorder, k: int, outputs: list[Output], body: BodyState,
                control: ControlOutput | None) -> None:
        stamp_ns = round(k * 1e9 / self._rate_hz)
        record(stamp_ns, 'wheels', outputs)
        if k % self._imu_every == 0:
            record(stamp_ns, 'body', body)
        if control is not None:
            record(stamp_ns, 'control', (control, self.commands.tolist()))

    def _row_every(self, rate_hz: float | None) -> int:
        rate = self.setup.spacecraft.publish_rate if rate_hz is None else rate_hz
        ratio = self._rate_hz / rate if rate > 0.0 else 0.0
        if not (math.isfinite(ratio) and round(ratio) >= 1
                and abs(ratio - round(ratio)) <= 1e-9 * ratio):
            raise LoopError(f'--rate {rate!r} Hz must divide the wheels\' publish_rate '
                            f'{self._rate_hz!r} Hz')
        return round(ratio)

    def _feed(self, k: int, outputs: list[Output]) -> BodyState:
        """Give the spacecraft every wheel's wrench and momentum of cycle k; integrate to it."""
        t = self.stamp_s(k)
        sc = self.spacecraft
        for ns, out in zip(self.names, outputs, strict=True):
            sc.wheel_telemetry(ns, t, out.wrench_torque_body, out.momentum_body)
        return sc.advance(t) if k > 0 else sc.state()

    def _control(self, body: BodyState, outputs: list[Output]) -> ControlOutput:
        """One controller tick on the imu sample `body`; commands go to the wheels."""
        speeds = [outputs[i].speed_rad_s for i in self._ctl_order]
        control = self.controller.tick(body.time_s, body.attitude_xyzw, body.rate_body_rad_s,
                                       body.wheel_momentum_body, speeds)
        for j, i in enumerate(self._ctl_order):
            self.commands[i] = control.commands[j]
            self.wheels[i].set_command(self.mode, float(control.commands[j]))
        return control

    def _target_xyzw(self) -> list[float]:
        target = self.controller.target
        if target is not self._target[0]:
            self._target = (target, target.as_quat().tolist())
        return self._target[1]

    def _row(self, body: BodyState, control: ControlOutput, outputs: list[Output]) -> list[float]:
        """One row in `columns` order (rw_ros.interface.closed_loop.BODY_COLUMNS, then per
        wheel WHEEL_COLUMNS)."""
        q = body.attitude_xyzw.tolist()
        row = [body.time_s, *q, *body.rate_body_rad_s.tolist(),
               error_angle_deg(self._target_xyzw(), q), *control.sigma_br.tolist(),
               *control.control_torque_body.tolist(), *body.momentum_inertial.tolist()]
        for i, out in enumerate(outputs):
            row += [out.speed_rad_s, float(self.commands[i]), out.motor_torque_nm]
        return row


def coupling_note(setup: LoopSetup, body_coupling: bool = True) -> str | None:
    """A line when the controller's coupled_wheels disagrees with how the wheels run; else None.

    Coupled wheels make the body answer a motor torque with J − Σ I â âᵀ; a controller that
    assumes the other leaves a slow tail of error for its integral to remove (doc/closed_loop.md).
    """
    coupled = body_coupling and any(c.body_accel_topic for c in setup.wheels.values())
    if coupled == setup.controller.coupled_wheels:
        return None
    if coupled:
        return ('the wheels follow the body (body_accel_topic) but the controller has '
                'coupled_wheels false: its feed-forward assumes J, the body answers with '
                'J − Σ I â âᵀ; set coupled_wheels: true (and wheel_inertias)')
    return ('the controller has coupled_wheels true but the wheels run on a fixed base (no '
            'body_accel_topic, or --fixed-base): its feed-forward assumes J − Σ I â âᵀ')

def setup_of(path: str | Path | LoopSetup) -> LoopSetup:
    """A params file's loop (`load_loop`), or the given one as it is."""
    return path if isinstance(path, LoopSetup) else load_loop(path)


def run_loop(path: str | Path | LoopSetup, duration_s: float, rate_hz: float | None = None,
             progress: Callable[[int, int], None] | None = None, body_coupling: bool = True,
             events: Sequence[WheelEvent] = (), stream: IO[str] | None = None
             ) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """Run the closed loop of a params file (or a loaded one); (columns, rows as an array
    (n_rows, n_columns)).

    `progress(done_ms, total_ms)` is called on every row with the simulated time. `stream`, if
    given, gets the CSV (`write_csv`'s bytes) row by row as the rows are computed, so that a
    reader that closes it (`--out - | head`) ends the run at once (BrokenPipeError).
    """
    loop = ClosedLoop(setup_of(path), body_coupling, events)
    if stream is not None:
        _write_header(stream, loop.columns)
    rows = []
    total_ms = round(duration_s * 1e3)
    for row in loop.run(duration_s, rate_hz):
        rows.append(row)
        if stream is not None:
            stream.write(_csv_line(row))
        if progress is not None:
            progress(round(row[0] * 1e3), total_ms)
    return loop.columns, np.array(rows, dtype=np.float64)


def _write_header(f: IO[str], columns: tuple[str, ...]) -> None:
    """The CSV header line of `columns` on f."""
    csv.writer(f, lineterminator='\n').writerow(columns)


def _csv_line(row: Sequence[float]) -> str:
    """One row's CSV line: each value as a float's repr, exact on reading back. (Joined here:
    a float's repr never holds what the csv module quotes, so this is its very line, without
    its per-cell work.)"""
    return ','.join([repr(float(v)) for v in row]) + '\n'


def write_csv(columns: tuple[str, ...], rows: NDArray[np.float64],
              path: str | Path | IO[str]) -> int:
    """Write the rows under `columns` (floats as repr, exact on reading back); row count."""
    if isinstance(path, (str, Path)):
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open('w', newline='', encoding='utf-8') as f:
            return write_csv(columns, rows, f)
    _write_header(path, columns)
    for row in rows.tolist():
        path.write(_csv_line(row))
    return len(rows)
