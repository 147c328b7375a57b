"""One reaction wheel: the seed paper's ideal, near-ideal and proposed models (doc/model.md §2–§5).

`Wheel.advance(n)` integrates n physics steps and returns the interval's `Output`. Per step the
drive's electronics act once (the command current, one noise draw, ripple and cogging as their
mean over the angle the step sweeps) and the body's angular acceleration is held; the rotor
equation is then solved segment by segment by `rw_ros.model.wheel.segments`, which lists its
regimes and events in one place: closed forms where the equation is affine in ω or has the driver's
exponential current, Dormand–Prince sub-steps where nothing closed fits (the Stribeck band, the
overspeed limiter through a lagging driver). At zero speed the stiction rule decides between
sticking (friction cancels the drive exactly) and slipping. The bearing temperature
(`rw_ros.model.wheel.thermal`) takes each step's heat and sets the next step's viscous drag; the
harmonic jitter (`rw_ros.model.wheel.harmonics`) is gathered over each step's swept angle.

The wheel's parts: `commands` (modes, what a command is refused for, the command current),
`state` (the rotor's state, the noise stream), `fast_path` (steps taken without the regime walk,
a collaborator over the same state), `output` (`Output`, the momentum and wrench it reports).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np

from rw_ros.model.wheel.commands import (
    IMPLAUSIBLE,
    INJECTED_FAULTS,
    MODES,
    CommandResult,
    CommandState,
    active_faults,
)
from rw_ros.model.wheel.drive import (
    Limits,
    angle_drive,
    bus_in_force,
    consistent_sweep,
    derated_constants,
)
from rw_ros.model.wheel.fast_path import FastPath
from rw_ros.model.wheel.friction import (
    degraded_friction,
    slip_friction_nm,
    stick_friction_nm,
    stribeck_band_rad_s,
)
from rw_ros.model.wheel.harmonics import HarmonicJitter
from rw_ros.model.wheel.imbalance import Vector, normalised, radial_basis
from rw_ros.model.wheel.output import (
    LIMIT_NAMES,
    LIMIT_SETS,
    Output,
    full_momentum,
    interval_wrench,
    make_output,
    wrap_angle,
)
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.model.wheel.segments import Step, run_step
from rw_ros.model.wheel.sensor import SpeedSensor
from rw_ros.model.wheel.state import NoiseStream, RotorState, sensor_seed, stream_seed
from rw_ros.model.wheel.thermal import BearingThermal
from rw_ros.params.errors import ParameterError

__all__ = ['IMPLAUSIBLE', 'INJECTED_FAULTS', 'LIMIT_NAMES', 'MODES', 'CommandResult', 'Output',
           'Wheel', 'sensor_seed', 'stream_seed', 'wrap_angle']

_array = np.array


def _start_step(st: Step, h: float, w0: float, i0: float, flags: int) -> None:
    """Put the step's state at its start: the whole step h (s) left from ω0, i0, no sums."""
    st.t_rem = h
    st.w = w0
    st.dth = st.w2 = st.motor_work = st.friction_work = 0.0
    st.s0 = 1.0
    st.i = i0
    st.flags = flags


class Wheel:
    """A reaction wheel of one of the seed paper's three models, stepped at `physics_rate`."""

    def __init__(self, config: WheelConfig, namespace: str = '/') -> None:
        self._namespace = namespace
        self._bus_voltage_v = config.motor.bus_voltage
        self._accel_body = (0.0, 0.0, 0.0)
        self._rs = RotorState()
        self._cs = CommandState()
        self._noise = NoiseStream(stream_seed(config.random_seed, namespace))
        self._st = Step()
        self._sensor = SpeedSensor(config.sensor, config.fault,
                                   sensor_seed(config.random_seed, namespace))
        self._thermal = BearingThermal(config.thermal)
        self._jitter = HarmonicJitter(config.imbalance.harmonics)
        self._fast = FastPath(self._rs, self._noise, self._cs, self._st, self._command_current)
        # the fast path's entry (an attribute: a test or benchmark replaces it to switch it off)
        self._fast_steps: Callable[[int, list], int] = self._fast.steps
        self._faults_key: tuple | None = None
        self._faults: tuple[str, ...] = ()
        self._apply_config(config)
        self.reset()

    # ----------------------------------------------------------------- configuration
    @property
    def config(self) -> WheelConfig:
        """The validated configuration in force."""
        return self._config

    def _apply_config(self, c: WheelConfig) -> None:
        self._config = c
        self._dt = 1.0 / c.physics_rate
        self._has_friction = c.model != 'ideal'
        self._has_motor = c.model == 'proposed'
        self._axis = normalised(c.wheel.axis)
        self._e1, self._e2 = radial_basis(self._axis)
        self._position = np.asarray(c.wheel.position, dtype=np.float64)
        self._frame = tuple(tuple(float(x) for x in v)  # plain floats for `_output`
                            for v in (self._e1, self._e2, self._axis, self._position))
        self._noise_sigma = c.motor.torque_noise * math.sqrt(c.physics_rate / 2.0)
        m = c.motor
        fault = c.fault
        self._kt, self._ke = derated_constants(m.torque_constant, m.back_emf_constant,
                                               fault.torque_constant_factor)
        self._seized = fault.seized
        self._latch_speed = fault.overspeed_latch_speed
        self._sensor.configure(c.sensor, fault)
        self._angle_terms = (m.ripple, m.ripple_harmonic, m.cogging, m.cogging_harmonic)
        self._thermal.configure(c.thermal)
        self._jitter.configure(c.imbalance.harmonics)
        self._thermal_on = c.thermal.enable  # plain bools: the step tests them every time
        self._jitter_on = c.imbalance.enable and self._jitter.active
        if not self._jitter_on:
            self._jitter.clear()  # nothing gathered while off reaches a later wrench
        self._configure_step(c)
        self._update_limits()

    def _configure_step(self, c: WheelConfig) -> None:
        """The rotor's constants, as the regime walk (and the fast path) hold them."""
        st = self._st
        st.h = self._dt
        st.inertia = c.wheel.inertia
        st.wmax = c.wheel.max_speed
        st.has_friction = self._has_friction
        st.has_motor = self._has_motor
        fr = c.friction
        st.tc, self._b_ref, st.ts = (degraded_friction(fr.coulomb, fr.viscous, fr.breakaway_nm,
                                                       c.fault.friction_factor)
                                     if self._has_friction else (0.0, 0.0, 0.0))
        self._set_viscous()
        st.ws = fr.stribeck_speed if self._has_friction else 1.0
        st.band = stribeck_band_rad_s(st.tc, st.ts, st.ws)
        st.tau_d = c.motor.driver_time_constant
        st.lam = 1.0 / st.tau_d if st.tau_d > 0.0 else 0.0

    def _set_viscous(self) -> None:
        """b at the bearing temperature now: b_ref (degraded) times b(T)/b_ref (§3)."""
        self._st.b = self._b_ref * self._thermal.factor

    def _update_limits(self) -> None:
        m = self._config.motor
        self._limits_now = Limits(
            m.max_current if m.max_current > 0.0 else math.inf, self.bus_voltage_v,
            self._ke, m.resistance,
            m.speed_limit if m.speed_limit > 0.0 and m.speed_limit_gain > 0.0 else math.inf,
            m.speed_limit_gain)
        self._fast.configure(self._config, self._limits_now, self._kt, self._noise_sigma,
                             self._angle_terms, bool(self._seized or self._latch_speed
                                                     or self._jitter_on or self._thermal_on))

    def update_config(self, config: WheelConfig) -> None:
        """Change parameters between steps, keeping the state (validated by the caller)."""
        old = self._config
        for name in ('model', 'physics_rate', 'random_seed'):
            if getattr(config, name) != getattr(old, name):
                raise ParameterError(name, getattr(config, name), 'read-only while running')
        self._apply_config(config)
        if config.motor.bus_voltage != old.motor.bus_voltage:
            self._bus_voltage_v = config.motor.bus_voltage
        self._update_limits()
        self.set_body_acceleration(self._accel_body)

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to the initial state: speed, angle, current, counters, idle, noise stream."""
        c = self._config
        rs = self._rs
        rs.k = 0
        rs.w = rs.w_before = c.wheel.initial_speed
        rs.th = c.wheel.initial_angle
        rs.i = 0.0
        self._cs.reset()
        self._sensor.reset(rs.th, rs.w)
        self._thermal.reset()
        self._set_viscous()
        self._jitter.clear()
        rs.motor_work = 0.0
        rs.friction_work = 0.0
        self._noise.reset(stream_seed(c.random_seed, self._namespace))
        self._last_momentum = full_momentum(c, self._frame, self._jitter_or_none(), rs.w,
                                            rs.th)  # (coupling full)
        rs.tau_m_now = self._cogging(rs.th) if self._has_motor else 0.0
        rs.tau_f_now = self._friction_at(rs.w, rs.tau_m_now)
        rs.i_now = 0.0

    def _jitter_or_none(self) -> HarmonicJitter | None:
        """The harmonic jitter while it is on, else None."""
        return self._jitter if self._jitter_on else None

    @property
    def time_s(self) -> float:
        """Model time since start or reset, s."""
        return self._rs.k / self._config.physics_rate

    @property
    def speed_rad_s(self) -> float:
        """Wheel speed relative to the body, rad/s."""
        return self._rs.w

    @property
    def angle_unwrapped_rad(self) -> float:
        """Wheel angle, not wrapped, rad."""
        return self._rs.th

    @property
    def mode(self) -> str:
        """Drive mode: idle, torque, current, speed or pwm."""
        return self._cs.mode

    @property
    def bus_voltage_v(self) -> float:
        """Bus voltage in force, V (a bus-undervoltage fault takes precedence)."""
        return bus_in_force(self._bus_voltage_v, self._config.fault.bus_voltage)

    @property
    def thermal(self) -> BearingThermal:
        """The bearing's lumped temperature model (read it; the wheel steps it)."""
        return self._thermal

    @property
    def step_index(self) -> int:
        """Physics steps since start or reset."""
        return self._rs.k

    @property
    def latched(self) -> bool:
        """Whether the overspeed latch has tripped (cleared only by `clear_faults` or reset)."""
        return self._cs.latched

    def clear_faults(self) -> tuple[str, ...]:
        """Clear the latched faults (the overspeed latch); return the names cleared."""
        cleared = ('overspeed_latch',) if self._cs.latched else ()
        self._cs.latched = False
        return cleared

    def active_faults(self) -> tuple[str, ...]:
        """Names of the faults active now: injected (`fault.*`), latched, command timeout."""
        key = (self._config, self._cs.timed_out, self._cs.latched)
        if key != self._faults_key:  # the same names until one of these changes (each output)
            self._faults_key, self._faults = key, active_faults(*key)
        return self._faults

    # ----------------------------------------------------------------- inputs
    def set_command(self, mode: str, value: float) -> CommandResult:
        """Select a mode and its command (N·m, A or rad/s); effective at the next physics step.

        Under `fault.command_loss` the command is lost (not applied, not counted: the link is
        cut); while the overspeed latch is tripped it is refused and counted.
        """
        return self._cs.accept(self._config, mode, value, self.time_s)

    def set_bus_voltage(self, voltage_v: float) -> bool:
        """Set the bus voltage, V; a non-finite, negative or absurd value is refused, counted."""
        if not math.isfinite(voltage_v) or not 0.0 <= voltage_v <= IMPLAUSIBLE:
            self._cs.rejected += 1
            return False
        self._bus_voltage_v = float(voltage_v)
        self._update_limits()
        return True

    def set_body_acceleration(self, accel_body_rad_s2: Sequence[float] | Vector) -> bool:
        """Set the body's angular acceleration (3-vector, body frame, rad/s²), held until changed.

        The wheel then integrates I (ω̇ + â·ω̇_body) = τ_m − τ_f for its speed relative to the
        body; zero (the default) is a fixed base. A non-finite or absurd vector is refused.
        """
        try:
            if isinstance(accel_body_rad_s2, np.ndarray):
                accel_body_rad_s2 = accel_body_rad_s2.tolist()
            x, y, z = accel_body_rad_s2  # plain floats: the offline loop feeds it every cycle
            x, y, z = float(x), float(y), float(z)
        except (TypeError, ValueError):
            self._cs.rejected += 1
            return False
        if not (abs(x) <= IMPLAUSIBLE and abs(y) <= IMPLAUSIBLE and abs(z) <= IMPLAUSIBLE):
            self._cs.rejected += 1  # also NaN
            return False
        self._accel_body = (x, y, z)
        ax = self._frame[2]
        self._rs.alpha = x * ax[0] + y * ax[1] + z * ax[2]
        return True

    @property
    def body_acceleration_body(self) -> Vector:
        """The body's angular acceleration in force (body frame), rad/s²."""
        return np.array(self._accel_body)

    # ----------------------------------------------------------------- physics helpers
    def _cogging(self, th: float) -> float:
        m = self._config.motor
        return m.cogging * math.sin(m.cogging_harmonic * th) if m.cogging else 0.0

    def _friction_at(self, w: float, drive_nm: float) -> float:
        if not self._has_friction:
            return 0.0
        st = self._st
        if w == 0.0:
            return stick_friction_nm(drive_nm, st.ts)
        return slip_friction_nm(w, st.tc, st.b, st.ts, st.ws)

    def _command_current(self) -> tuple[float, int]:
        """The step's command current (torque limit, speed loop), A, and limit bits."""
        return self._cs.command_current(self._config, self._rs.w, self._ke, self.bus_voltage_v,
                                        self._dt)

    # ----------------------------------------------------------------- stepping
    def advance(self, n_steps: int,
                inputs: Sequence[tuple[int, Callable[[], object]]] = ()) -> Output:
        """Integrate n physics steps (n ≥ 1) and return the state and the interval's averages.

        `inputs` are (step index, action) pairs sorted by index: an action (a `set_command`, a
        `set_bus_voltage`) runs just before the step of its index, 0 to n − 1, so that the
        averages still cover the whole interval; index n runs after the output is taken.
        """
        w_start = self._rs.w
        jf = [0.0, 0.0, 0]  # ∫ ω² û dt in (e1, e2) coordinates, limit flags
        j = 0
        n_inputs = len(inputs)
        step = 0
        while step < n_steps:
            while j < n_inputs and inputs[j][0] <= step:
                inputs[j][1]()
                j += 1
            stop = min(inputs[j][0], n_steps) if j < n_inputs else n_steps
            step += self._fast_steps(stop - step, jf)  # as many steps as the fast path takes
            if step < stop:
                jf[2] |= self._step_once()
                w2i = self._step_w2
                jf[0] += w2i * self._step_c
                jf[1] += w2i * self._step_s
                step += 1
        out = self._output(n_steps * self._dt, w_start, jf[0], jf[1], jf[2])
        for _, action in inputs[j:]:
            action()
        return out

    def _step_once(self) -> int:
        """One physics step; leaves ∫ω² dt and the mean radial direction in self._step_*."""
        cs = self._cs
        timeout = self._config.command_timeout
        if (timeout > 0.0 and cs.mode != 'idle'
                and self.time_s - cs.last_cmd_time >= timeout - 1e-12):
            cs.go_idle()
            cs.timed_out = True
        if self._seized:
            return self._seized_step()
        st = self._st
        rs = self._rs
        w0 = rs.w
        th0 = rs.th
        st.alpha = rs.alpha
        i0 = self._drive_step(st, rs, w0, th0)
        if self._thermal_on:
            copper = self._winding_heat(i0, st.i) if self._has_motor else 0.0
            self._thermal.step(st.friction_work + copper, self._dt)
            self._set_viscous()  # b is held over a step at its start temperature
        if self._latch_speed and abs(st.w) > self._latch_speed:
            self._trip_latch()
        self._book_step(st, rs, w0, th0)
        return st.flags

    def _drive_step(self, st: Step, rs: RotorState, w0: float, th0: float) -> float:
        """Solve the step's rotor equation into `st` from ω0, θ0; the current at its start, A."""
        h = self._dt
        idle = self._cs.mode == 'idle'
        st.idle = idle
        if not self._has_motor:
            st.i_c = 0.0
            st.add = self._cs.cmd if self._cs.mode == 'torque' else 0.0
            _start_step(st, h, w0, 0.0, 0)
            run_step(st)
            return 0.0
        i_c, flags = self._command_current()
        i0 = 0.0 if idle else rs.i  # idle switches the driver off at once
        noise = self._noise_sigma * self._noise.next()
        st.i_c, st.lim = i_c, self._limits_now
        kt, terms = self._kt, self._angle_terms

        def swept_by(swept: float) -> float:  # the step with the angle terms over `swept`
            st.kt, cog = angle_drive(kt, terms, th0, swept)
            st.add = cog + noise
            _start_step(st, h, w0, i0, flags)
            run_step(st)
            return st.dth

        # Ripple and cogging: their mean over the angle the step then actually sweeps (a fixed
        # point, from the prediction of the speed and its last change), so that their work
        # over the step is exactly the potential's change (doc/model.md §11).
        consistent_sweep(swept_by, h * (1.5 * w0 - 0.5 * rs.w_before),
                         bool(terms[0] or terms[2]))
        return i0

    def _book_step(self, st: Step, rs: RotorState, w0: float, th0: float) -> None:
        """Take the solved step into the state; leave ∫ω² dt and the mean radial direction."""
        rs.w_before = w0
        rs.k += 1
        rs.w = st.w
        rs.th = th0 + st.dth
        rs.i = st.i  # the limits clamp the driver state itself: nothing winds up
        rs.tau_m_now = st.tau_m
        rs.tau_f_now = st.tau_f
        rs.i_now = st.i
        rs.motor_work += st.motor_work
        rs.friction_work += st.friction_work
        # Mean radial direction over the step: ∫û dθ / Δθ = sinc(Δθ/2) û(θ_mid).
        half = 0.5 * st.dth
        sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
        th_mid = th0 + half
        self._step_w2 = st.w2
        self._step_c = sinc * math.cos(th_mid)
        self._step_s = sinc * math.sin(th_mid)
        if self._jitter_on:
            self._jitter.add_step(st.w2, th_mid, half)

    def _winding_heat(self, i_start: float, i_end: float) -> float:
        """I²R heat of one step, J: at the step's current (the end one) when the driver settles
        at once, else by the trapezoid of the lagging current's ends."""
        r_h = self._config.motor.resistance * self._dt
        if self._st.lam == 0.0:
            return i_end * i_end * r_h
        return 0.5 * (i_start * i_start + i_end * i_end) * r_h

    def _seized_step(self) -> int:
        """A step of a seized rotor: stopped at its start (the bearing takes the kinetic energy,
        the body the momentum, −ΔH = I ω â), then locked to the body: no exchange torque."""
        rs = self._rs
        w0 = rs.w
        stop_heat = 0.5 * self._config.wheel.inertia * w0 * w0
        rs.friction_work += stop_heat
        self._thermal.step(stop_heat, self._dt)  # the bearing takes the kinetic energy
        self._set_viscous()
        rs.w = rs.w_before = 0.0
        rs.i = rs.i_now = rs.tau_m_now = rs.tau_f_now = 0.0
        rs.k += 1
        self._step_w2 = self._step_c = self._step_s = 0.0
        return 0

    def _trip_latch(self) -> None:
        """The overspeed latch trips: the drive goes idle and stays so until cleared."""
        self._cs.latched = True
        self._cs.go_idle()

    # ----------------------------------------------------------------- outputs
    def _power(self, i: float, w: float) -> tuple[float, float]:
        """(bus power with motor.regenerative applied, electrical input power), W."""
        if not self._has_motor:
            return 0.0, 0.0
        m = self._config.motor
        p = m.quiescent_power + i * i * m.resistance + self._ke * i * w
        return (p if m.regenerative else max(p, m.quiescent_power)), p

    def initial_output(self) -> Output:
        """The state at the current instant with zero interval averages (telemetry cycle 0)."""
        return self._output(0.0, self._rs.w, 0.0, 0.0, 0)

    def _output(self, length_s: float, w_start: float, jf_c: float, jf_s: float,
                flags: int) -> Output:
        """The `Output` at the end of an interval of `length_s` s from its sums."""
        c = self._config
        rs, cs = self._rs, self._cs
        w, th = rs.w, rs.th
        force, torque, momentum, reaction, wrench_force, wrench_torque = interval_wrench(
            c, self._frame, self._jitter_or_none(), w, th, w_start, length_s, jf_c, jf_s,
            self._last_momentum)
        if c.imbalance.coupling == 'full':
            self._last_momentum = momentum
        p, p_raw = self._power(rs.i_now, w)
        measured_w, measured_th = (self._sensor.sample(th, w, length_s) if length_s > 0.0
                                   else self._sensor.now(th, w))
        return make_output(
            self.time_s, w, wrap_angle(th), rs.tau_m_now, rs.tau_f_now, rs.i_now,
            self.bus_voltage_v if self._has_motor else 0.0, p, p_raw, _array(momentum),
            _array(reaction), _array(force), _array(torque), _array(wrench_force),
            _array(wrench_torque), cs.mode, cs.cmd, cs.cmd_clipped, LIMIT_SETS[flags & 15],
            self.active_faults(), cs.rejected, cs.clipped, rs.motor_work, rs.friction_work,
            0.5 * c.wheel.inertia * w * w, measured_w, wrap_angle(measured_th),
            self._thermal.temperature_c)
