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
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rw_ros.model.wheel.drive import (
    L_CURRENT,
    L_EMF,
    L_SPEED,
    L_TORQUE,
    Limits,
    bus_in_force,
    consistent_sweep,
    derated_constants,
    quantised_command,
    speed_loop_current,
    swept_mean_sin,
)
from rw_ros.model.wheel.fast_path import _NOISE_BLOCK, FastPath
from rw_ros.model.wheel.friction import (
    degraded_friction,
    slip_friction_nm,
    stick_friction_nm,
    stribeck_band_rad_s,
)
from rw_ros.model.wheel.harmonics import HarmonicJitter
from rw_ros.model.wheel.imbalance import (
    V3,
    Vector,
    add_cross,
    add_plane_terms,
    imbalance_momentum,
    imbalance_wrench,
    normalised,
    plane_vector,
    radial_basis,
    rotate_plane,
)
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.model.wheel.segments import Step, run_step
from rw_ros.model.wheel.sensor import SpeedSensor
from rw_ros.model.wheel.thermal import BearingThermal
from rw_ros.params.errors import ParameterError

MODES = ('idle', 'torque', 'current', 'speed')
LIMIT_NAMES = ('current', 'emf', 'torque', 'speed')
INJECTED_FAULTS = ('bearing_degradation', 'seized', 'motor_derating', 'bus_undervoltage',
                   'command_loss', 'overspeed_latch', 'tachometer_frozen', 'tachometer_bias',
                   'tachometer_noise')
"""Names of the injected faults (parameters `fault.*`) in `Output.faults`, while active."""

_TWO_PI = 2.0 * math.pi
# Commands (N·m, A, rad/s) and bus voltages beyond this magnitude are refused as corrupt: no wheel
# comes near them, and with a limit disabled they would overflow the state to inf.
IMPLAUSIBLE = 1e9

_LIMIT_BITS = (L_CURRENT, L_EMF, L_TORQUE, L_SPEED)
# the names of the limits active, by their OR-ed bits
_LIMIT_SETS = tuple(tuple(n for n, bit in zip(LIMIT_NAMES, _LIMIT_BITS, strict=True) if f & bit)
                    for f in range(16))
_array = np.array


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [−π, π), rad."""
    w = (angle_rad + math.pi) % _TWO_PI - math.pi
    return w - _TWO_PI if w >= math.pi else w


def stream_seed(seed: int, namespace: str) -> np.random.SeedSequence:
    """The noise stream of one wheel, from (seed, node namespace); stable across runs."""
    ns_key = int.from_bytes(hashlib.sha256(namespace.encode('utf-8')).digest()[:8], 'little')
    return np.random.SeedSequence([seed, ns_key])


def sensor_seed(seed: int, namespace: str) -> np.random.SeedSequence:
    """The tachometer's noise stream: a child of the wheel's, so the torque noise is unchanged."""
    return np.random.SeedSequence(stream_seed(seed, namespace).entropy, spawn_key=(1,))


@dataclass(frozen=True)
class CommandResult:
    """What became of a command: accepted or not, the value applied and whether it was clipped."""

    accepted: bool
    applied: float
    clipped: bool
    reason: str = ''
    lost: bool = False  # dropped by fault.command_loss, as if never sent


@dataclass(frozen=True)
class Output:
    """The wheel at the end of an interval (instantaneous) and over it (averages), SI, body frame.

    Vectors are numpy arrays of shape (3,) in the spacecraft body frame.
    """

    time_s: float
    speed_rad_s: float
    angle_rad: float  # wrapped to [−π, π)
    motor_torque_nm: float  # τ_m incl. ripple, cogging and noise
    friction_torque_nm: float
    current_a: float
    bus_voltage_v: float
    bus_power_w: float  # with motor.regenerative applied (≥ quiescent power when not)
    bus_power_regen_w: float  # electrical input power, negative when braking regenerates
    momentum_body: Vector  # I ω â, N·m·s
    reaction_torque_body: Vector  # −ΔH / interval, N·m (zero for the initial state)
    imbalance_force_body: Vector  # instantaneous, N
    imbalance_torque_body: Vector  # instantaneous, dynamic imbalance plus r × F, N·m
    wrench_force_body: Vector  # impulse / interval of every force on the body, N
    wrench_torque_body: Vector  # impulse / interval of every torque on the body, N·m
    mode: str
    command: float  # the command value applied (after clipping), its mode's unit
    command_clipped: bool
    limits: tuple[str, ...]  # limits active during the interval
    faults: tuple[str, ...]
    rejected_commands: int
    clipped_commands: int
    motor_work_j: float  # ∫ τ_m ω dt since start or reset
    friction_work_j: float  # ∫ τ_f ω dt since start or reset
    kinetic_energy_j: float  # ½ I ω²
    measured_speed_rad_s: float = 0.0  # the tachometer's reading (= speed with the sensor off)
    measured_angle_rad: float = 0.0  # the tachometer's angle, wrapped (= angle with it off)
    temperature_c: float = 20.0  # bearing temperature, °C (thermal.*; off: the reference one)


def _start_step(st: Step, h: float, w0: float, i0: float, flags: int) -> None:
    """Put the step's state at its start: the whole step h (s) left from ω0, i0, no sums."""
    st.t_rem = h
    st.w = w0
    st.dth = st.w2 = st.motor_work = st.friction_work = 0.0
    st.s0 = 1.0
    st.i = i0
    st.flags = flags


class Wheel(FastPath):
    """A reaction wheel of one of the seed paper's three models, stepped at `physics_rate`."""

    def __init__(self, config: WheelConfig, namespace: str = '/') -> None:
        self._namespace = namespace
        self._bus_voltage_v = config.motor.bus_voltage
        self._alpha = 0.0
        self._accel_body = (0.0, 0.0, 0.0)
        self._fast_key: tuple | None = None  # the fast path's constants and what they are for
        self._fast_const: tuple | None = None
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
        if getattr(self, '_sensor', None) is None:
            self._sensor = SpeedSensor(c.sensor, fault, sensor_seed(c.random_seed,
                                                                    self._namespace))
        else:
            self._sensor.configure(c.sensor, fault)
        self._angle_terms = (m.ripple, m.ripple_harmonic, m.cogging, m.cogging_harmonic)
        if getattr(self, '_thermal', None) is None:
            self._thermal = BearingThermal(c.thermal)
            self._jitter = HarmonicJitter(c.imbalance.harmonics)
        else:
            self._thermal.configure(c.thermal)
            self._jitter.configure(c.imbalance.harmonics)
        self._thermal_on = c.thermal.enable  # plain bools: the step tests them every time
        self._jitter_on = c.imbalance.enable and self._jitter.active
        if not self._jitter_on:
            self._jitter.clear()  # nothing gathered while off reaches a later wrench
        st = self._st = getattr(self, '_st', None) or Step()
        st.h = self._dt
        st.inertia = c.wheel.inertia
        st.wmax = c.wheel.max_speed
        st.has_friction = self._has_friction
        st.has_motor = self._has_motor
        fr = c.friction
        st.tc, self._b_ref, st.ts = (degraded_friction(fr.coulomb, fr.viscous, fr.breakaway_nm,
                                                       fault.friction_factor)
                                     if self._has_friction else (0.0, 0.0, 0.0))
        self._set_viscous()
        st.ws = fr.stribeck_speed if self._has_friction else 1.0
        st.band = stribeck_band_rad_s(st.tc, st.ts, st.ws)
        st.tau_d = c.motor.driver_time_constant
        st.lam = 1.0 / st.tau_d if st.tau_d > 0.0 else 0.0
        self._update_limits()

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
        self._k = 0
        self._w = c.wheel.initial_speed
        self._w_before = self._w
        self._th = c.wheel.initial_angle
        self._i = 0.0
        self._integ = 0.0
        self._mode = 'idle'
        self._cmd = self._cmd_drive = 0.0
        self._cmd_clipped = False
        self._last_cmd_time = 0.0
        self._timed_out = False
        self._rejected = 0
        self._clipped = 0
        self._latched = False
        self._sensor.reset(self._th, self._w)
        self._thermal.reset()
        self._set_viscous()
        self._jitter.clear()
        self._motor_work = 0.0
        self._friction_work = 0.0
        self._rng = np.random.default_rng(stream_seed(c.random_seed, self._namespace))
        self._noise: list[float] = []
        self._noise_pos = 0
        self._last_momentum = self._full_momentum(self._w, self._th)  # (coupling full)
        self._tau_m_now = self._cogging(self._th) if self._has_motor else 0.0
        self._tau_f_now = self._friction_at(self._w, self._tau_m_now)
        self._i_now = 0.0

    @property
    def time_s(self) -> float:
        """Model time since start or reset, s."""
        return self._k / self._config.physics_rate

    @property
    def speed_rad_s(self) -> float:
        """Wheel speed relative to the body, rad/s."""
        return self._w

    @property
    def angle_unwrapped_rad(self) -> float:
        """Wheel angle, not wrapped, rad."""
        return self._th

    @property
    def mode(self) -> str:
        """Drive mode: idle, torque, current or speed."""
        return self._mode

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
        return self._k

    @property
    def latched(self) -> bool:
        """Whether the overspeed latch has tripped (cleared only by `clear_faults` or reset)."""
        return self._latched

    def clear_faults(self) -> tuple[str, ...]:
        """Clear the latched faults (the overspeed latch); return the names cleared."""
        cleared = ('overspeed_latch',) if self._latched else ()
        self._latched = False
        return cleared

    def active_faults(self) -> tuple[str, ...]:
        """Names of the faults active now: injected (`fault.*`), latched, command timeout."""
        f = self._config.fault
        names = []
        if self._timed_out:
            names.append('command_timeout')
        for name, active in zip(INJECTED_FAULTS[:6], (
                f.friction_factor != 1.0, f.seized, f.torque_constant_factor != 1.0,
                f.bus_voltage >= 0.0, f.command_loss, self._latched), strict=True):
            if active:
                names.append(name)
        if f.tachometer != 'none':
            names.append(f'tachometer_{f.tachometer}')
        return tuple(names)

    # ----------------------------------------------------------------- inputs
    def set_command(self, mode: str, value: float) -> CommandResult:
        """Select a mode and its command (N·m, A or rad/s); effective at the next physics step.

        Under `fault.command_loss` the command is lost (not applied, not counted: the link is
        cut); while the overspeed latch is tripped it is refused and counted.
        """
        if self._config.fault.command_loss:
            return CommandResult(False, 0.0, False, 'lost: fault.command_loss is set', lost=True)
        if self._latched:
            self._rejected += 1
            return CommandResult(False, 0.0, False, f'{mode} command {value!r}: the overspeed '
                                 'latch has tripped; call ~/clear_faults')
        if mode not in MODES:
            self._rejected += 1
            return CommandResult(False, 0.0, False, f'unknown mode {mode!r}')
        if mode != 'idle' and not math.isfinite(value):
            self._rejected += 1
            return CommandResult(False, 0.0, False, f'non-finite {mode} command {value!r}')
        if mode != 'idle' and abs(value) > IMPLAUSIBLE:
            self._rejected += 1
            return CommandResult(False, 0.0, False, f'{mode} command {value!r}: beyond '
                                 f'{IMPLAUSIBLE:g} in magnitude, refused as corrupt')
        if mode in ('current', 'speed') and not self._has_motor:
            self._rejected += 1
            return CommandResult(False, 0.0, False, f'{mode} commands need the motor of the '
                                 f'proposed model (model is {self._config.model!r})')
        limit = {'torque': self._config.wheel.max_torque,
                 'current': self._config.motor.max_current,
                 'speed': self._config.wheel.max_speed}.get(mode, 0.0)
        applied = 0.0 if mode == 'idle' else float(value)
        clipped = limit > 0.0 and abs(applied) > limit
        if clipped:
            applied = math.copysign(limit, applied)
            self._clipped += 1
        resolution = self._config.motor.command_resolution
        applied = quantised_command(applied, resolution, limit)
        if mode == 'speed' and self._mode != 'speed':
            self._integ = 0.0
        self._mode = mode
        self._cmd = applied
        # A current command is reported clipped to motor.max_current (the current never exceeds
        # it), but the drive takes it as commanded: the overspeed limiter reduces the command
        # and the current limit clamps after it (doc/model.md §4, steps 2 and 4).
        self._cmd_drive = (quantised_command(float(value), resolution) if mode == 'current'
                           else applied)
        self._cmd_clipped = clipped
        self._last_cmd_time = self.time_s
        self._timed_out = False
        return CommandResult(True, applied, clipped)

    def set_bus_voltage(self, voltage_v: float) -> bool:
        """Set the bus voltage, V; a non-finite, negative or absurd value is refused, counted."""
        if not math.isfinite(voltage_v) or not 0.0 <= voltage_v <= IMPLAUSIBLE:
            self._rejected += 1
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
            self._rejected += 1
            return False
        if not (abs(x) <= IMPLAUSIBLE and abs(y) <= IMPLAUSIBLE and abs(z) <= IMPLAUSIBLE):
            self._rejected += 1  # also NaN
            return False
        self._accel_body = (x, y, z)
        ax = self._frame[2]
        self._alpha = x * ax[0] + y * ax[1] + z * ax[2]
        return True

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

    @property
    def body_acceleration_body(self) -> Vector:
        """The body's angular acceleration in force (body frame), rad/s²."""
        return np.array(self._accel_body)

    def _next_noise(self) -> float:
        if self._noise_pos >= len(self._noise):
            self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
            self._noise_pos = 0
        x = self._noise[self._noise_pos]
        self._noise_pos += 1
        return x

    # ----------------------------------------------------------------- stepping
    def advance(self, n_steps: int,
                inputs: Sequence[tuple[int, Callable[[], object]]] = ()) -> Output:
        """Integrate n physics steps (n ≥ 1) and return the state and the interval's averages.

        `inputs` are (step index, action) pairs sorted by index: an action (a `set_command`, a
        `set_bus_voltage`) runs just before the step of its index, 0 to n − 1, so that the
        averages still cover the whole interval; index n runs after the output is taken.
        """
        w_start = self._w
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
        h = self._dt
        timeout = self._config.command_timeout
        if (timeout > 0.0 and self._mode != 'idle'
                and self.time_s - self._last_cmd_time >= timeout - 1e-12):
            self._mode = 'idle'
            self._cmd = self._cmd_drive = 0.0
            self._cmd_clipped = False
            self._timed_out = True
        if self._seized:
            return self._seized_step()
        st = self._st
        w0 = self._w
        th0 = self._th
        st.alpha = self._alpha
        idle = self._mode == 'idle'
        st.idle = idle
        if self._has_motor:
            i_c, flags = self._command_current()
            i0 = 0.0 if idle else self._i  # idle switches the driver off at once
            noise = self._noise_sigma * self._next_noise()
            st.i_c, st.lim = i_c, self._limits_now

            def swept_by(swept: float) -> float:  # the step with the angle terms over `swept`
                st.kt, cog = self._angle_drive(th0, swept)
                st.add = cog + noise
                _start_step(st, h, w0, i0, flags)
                run_step(st)
                return st.dth

            # Ripple and cogging: their mean over the angle the step then actually sweeps (a
            # fixed point, from the prediction of the speed and its last change), so that
            # their work over the step is exactly the potential's change (doc/model.md §11).
            consistent_sweep(swept_by, h * (1.5 * w0 - 0.5 * self._w_before),
                             bool(self._angle_terms[0] or self._angle_terms[2]))
        else:
            i0 = 0.0
            st.i_c = 0.0
            st.add = self._cmd if self._mode == 'torque' else 0.0
            _start_step(st, h, w0, 0.0, 0)
            run_step(st)
        if self._thermal_on:
            copper = self._winding_heat(i0, st.i) if self._has_motor else 0.0
            self._thermal.step(st.friction_work + copper, h)
            self._set_viscous()  # b is held over a step at its start temperature
        if self._latch_speed and abs(st.w) > self._latch_speed:
            self._trip_latch()
        self._w_before = w0
        self._k += 1
        self._w = st.w
        self._th = th0 + st.dth
        self._i = st.i  # the limits clamp the driver state itself: nothing winds up
        self._tau_m_now = st.tau_m
        self._tau_f_now = st.tau_f
        self._i_now = st.i
        self._motor_work += st.motor_work
        self._friction_work += st.friction_work
        # Mean radial direction over the step: ∫û dθ / Δθ = sinc(Δθ/2) û(θ_mid).
        half = 0.5 * st.dth
        sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
        th_mid = th0 + half
        self._step_w2 = st.w2
        self._step_c = sinc * math.cos(th_mid)
        self._step_s = sinc * math.sin(th_mid)
        if self._jitter_on:
            self._jitter.add_step(st.w2, th_mid, half)
        return st.flags

    def _angle_drive(self, th0: float, swept: float) -> tuple[float, float]:
        """(K_t with ripple N·m/A, cogging N·m): their means over `swept` rad from `th0`."""
        ripple, ripple_n, cogging, cogging_n = self._angle_terms
        kt = self._kt * (1.0 + ripple * swept_mean_sin(ripple_n, th0, swept)) if ripple \
            else self._kt
        return kt, cogging * swept_mean_sin(cogging_n, th0, swept) if cogging else 0.0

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
        w0 = self._w
        stop_heat = 0.5 * self._config.wheel.inertia * w0 * w0
        self._friction_work += stop_heat
        self._thermal.step(stop_heat, self._dt)  # the bearing takes the kinetic energy
        self._set_viscous()
        self._w = self._w_before = 0.0
        self._i = self._i_now = self._tau_m_now = self._tau_f_now = 0.0
        self._k += 1
        self._step_w2 = self._step_c = self._step_s = 0.0
        return 0

    def _trip_latch(self) -> None:
        """The overspeed latch trips: the drive goes idle and stays so until cleared."""
        self._latched = True
        self._mode = 'idle'
        self._cmd = self._cmd_drive = 0.0
        self._cmd_clipped = False

    def _command_current(self) -> tuple[float, int]:
        """The step's command current (torque limit, speed loop), A, and limit bits."""
        mode = self._mode
        if mode == 'idle':
            return 0.0, 0
        c = self._config
        m = c.motor
        kt = m.torque_constant
        i_torque_max = c.wheel.max_torque / kt if c.wheel.max_torque > 0.0 else math.inf
        if mode == 'torque':
            i_c = self._cmd / kt
        elif mode == 'current':
            i_c = self._cmd_drive  # not clipped to motor.max_current: the limits clamp it
        else:
            w = self._w
            err = self._cmd - w
            limit = i_torque_max
            if m.max_current > 0.0:
                limit = min(limit, m.max_current)
            # What the bridge can drive against the back-EMF in the direction the loop asks.
            if self._ke > 0.0 and err * w > 0.0:
                limit = min(limit, max(0.0, (self.bus_voltage_v - self._ke * abs(w))
                                       / m.resistance))
            i_c, self._integ = speed_loop_current(err, self._integ, self._dt, c.speed_control.kp,
                                                  c.speed_control.ki, limit)
        if abs(i_c) > i_torque_max:
            return math.copysign(i_torque_max, i_c), L_TORQUE
        return i_c, 0

    # ----------------------------------------------------------------- outputs
    def _power(self, i: float, w: float) -> tuple[float, float]:
        if not self._has_motor:
            return 0.0, 0.0
        m = self._config.motor
        p = m.quiescent_power + i * i * m.resistance + self._ke * i * w
        return (p if m.regenerative else max(p, m.quiescent_power)), p

    def _full_momentum(self, w: float, th: float) -> V3:
        """I ω â plus the imbalance's off-axis momentum (imbalance.coupling full), N·m·s."""
        im = self._config.imbalance
        e1, e2, ax, pos = self._frame
        hw = self._config.wheel.inertia * w
        if not im.enable:
            return (hw * ax[0], hw * ax[1], hw * ax[2])
        h = imbalance_momentum(w, th, im.static, im.dynamic, im.static_phase, im.dynamic_phase,
                               e1, e2, pos)
        if self._jitter_on:
            h = add_plane_terms((0.0, 0.0, 0.0), h, self._jitter.momentum(w, th), 1.0, e1, e2,
                                pos)[1]
        return (hw * ax[0] + h[0], hw * ax[1] + h[1], hw * ax[2] + h[2])

    def initial_output(self) -> Output:
        """The state at the current instant with zero interval averages (telemetry cycle 0)."""
        return self._output(0.0, self._w, 0.0, 0.0, 0)

    def _output(self, length_s: float, w_start: float, jf_c: float, jf_s: float,
                flags: int) -> Output:
        c = self._config
        im = c.imbalance
        inertia = c.wheel.inertia
        w, th = self._w, self._th
        active = im.enable  # in every model: the imbalance is the flywheel's, not the motor's
        us = im.static if active else 0.0
        ud = im.dynamic if active else 0.0
        e1, e2, ax, pos = self._frame
        force, torque = imbalance_wrench(w, th, us, ud, im.static_phase, im.dynamic_phase,
                                         e1, e2, pos)
        jitter = self._jitter_on
        if jitter:
            force, torque = add_plane_terms(force, torque, self._jitter.now(w, th), 1.0, e1, e2,
                                            pos)
        hw = inertia * w
        momentum = (hw * ax[0], hw * ax[1], hw * ax[2])
        if length_s > 0.0:
            r = -inertia * (w - w_start) / length_s
            reaction = (r * ax[0], r * ax[1], r * ax[2])
            fc, fs = rotate_plane(jf_c, jf_s, im.static_phase)
            tc, ts = rotate_plane(jf_c, jf_s, im.dynamic_phase)
            wrench_force = plane_vector(us / length_s, fc, fs, e1, e2)
            t_avg = plane_vector(ud / length_s, tc, ts, e1, e2)
            wrench_torque = add_cross((reaction[0] + t_avg[0], reaction[1] + t_avg[1],
                                       reaction[2] + t_avg[2]), pos, wrench_force)
            if jitter:
                wrench_force, wrench_torque = add_plane_terms(
                    wrench_force, wrench_torque, self._jitter.take_impulse(), 1.0 / length_s,
                    e1, e2, pos)
        else:
            reaction = wrench_force = wrench_torque = (0.0, 0.0, 0.0)
        if im.coupling == 'full':  # the imbalance exchanges momentum with the body (§5)
            momentum = self._full_momentum(w, th)
            if length_s > 0.0:
                last = self._last_momentum
                reaction = wrench_torque = ((last[0] - momentum[0]) / length_s,
                                            (last[1] - momentum[1]) / length_s,
                                            (last[2] - momentum[2]) / length_s)
            self._last_momentum = momentum
        p, p_raw = self._power(self._i_now, w)
        measured_w, measured_th = (self._sensor.sample(th, w, length_s) if length_s > 0.0
                                   else self._sensor.now(th, w))
        return Output(
            time_s=self.time_s, speed_rad_s=w, angle_rad=wrap_angle(th),
            motor_torque_nm=self._tau_m_now, friction_torque_nm=self._tau_f_now,
            current_a=self._i_now, bus_voltage_v=self.bus_voltage_v if self._has_motor else 0.0,
            bus_power_w=p, bus_power_regen_w=p_raw, momentum_body=_array(momentum),
            reaction_torque_body=_array(reaction), imbalance_force_body=_array(force),
            imbalance_torque_body=_array(torque), wrench_force_body=_array(wrench_force),
            wrench_torque_body=_array(wrench_torque), mode=self._mode, command=self._cmd,
            command_clipped=self._cmd_clipped, limits=_LIMIT_SETS[flags & 15],
            faults=self.active_faults(),
            rejected_commands=self._rejected, clipped_commands=self._clipped,
            motor_work_j=self._motor_work, friction_work_j=self._friction_work,
            kinetic_energy_j=0.5 * inertia * w * w, measured_speed_rad_s=measured_w,
            measured_angle_rad=wrap_angle(measured_th),
            temperature_c=self._thermal.temperature_c)
