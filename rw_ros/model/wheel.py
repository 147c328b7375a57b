"""One reaction wheel: the seed paper's ideal, near-ideal and proposed models (MODEL.md §2–§5).

`Wheel.advance(n)` integrates n physics steps and returns the interval's `Output`. Inside a step
the motor torque is held (zero-order hold of the drive, ripple and cogging at the step's start
angle, one noise draw), and the rotor equation `I ω̇ = τ_m(ω) − τ_f(ω)` — affine in ω within a
friction sign region and a back-EMF regime — is solved in closed form. The step is split at
events (zero speed, `wheel.max_speed`, the back-EMF limit starting or ending), so piecewise-linear
and exponential cases match their closed forms to rounding, at any physics rate. At zero speed
the stiction rule decides between sticking (friction cancels the drive exactly) and slipping.

No general-purpose ODE solver fits: scipy's `solve_ivp` with events costs milliseconds per step
and cannot hold a wheel at exactly zero speed; the closed-form segments here are exact.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rw_ros.model.errors import ParameterError
from rw_ros.model.friction import slip_friction_nm, stick_friction_nm
from rw_ros.model.imbalance import (
    Vector,
    cross,
    imbalance_wrench,
    normalised,
    radial_basis,
    rotate_plane,
)
from rw_ros.model.parameters import WheelConfig

MODES = ('idle', 'torque', 'current', 'speed')
LIMIT_NAMES = ('current', 'emf', 'torque', 'speed')

_TWO_PI = 2.0 * math.pi
_NOISE_BLOCK = 4096
_MAX_SEGMENTS = 16
# Commands (N·m, A, rad/s) and bus voltages beyond this magnitude are refused as corrupt: no wheel
# comes near them, and with a limit disabled they would overflow the state to inf.
IMPLAUSIBLE = 1e9

# Limit flags, as bits, OR-ed over an interval.
_L_CURRENT, _L_EMF, _L_TORQUE, _L_SPEED = 1, 2, 4, 8
_LIMIT_BITS = (_L_CURRENT, _L_EMF, _L_TORQUE, _L_SPEED)


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [−π, π), rad."""
    w = (angle_rad + math.pi) % _TWO_PI - math.pi
    return w - _TWO_PI if w >= math.pi else w


def stream_seed(seed: int, namespace: str) -> np.random.SeedSequence:
    """The noise stream of one wheel, from (seed, node namespace); stable across runs."""
    ns_key = int.from_bytes(hashlib.sha256(namespace.encode('utf-8')).digest()[:8], 'little')
    return np.random.SeedSequence([seed, ns_key])


# Taylor coefficients in (−x) of φ1/t, φ2/t² and ψ/t³ (see _phi); 14 terms reach rounding at
# x = 0.2: φ1 = t Σ (−x)ⁿ/(n+1)!, φ2 = t² Σ (−x)ⁿ/(n+2)!, ψ = t³ Σ (2ⁿ⁺² − 2)(−x)ⁿ/((n+3)(n+2)!).
_C_PHI1 = tuple(1.0 / math.factorial(n + 1) for n in range(14))
_C_PHI2 = tuple(1.0 / math.factorial(n + 2) for n in range(14))
_C_PSI = tuple((2.0 ** (n + 2) - 2.0) / ((n + 3) * math.factorial(n + 2)) for n in range(14))


def _horner(coefficients: tuple[float, ...], y: float) -> float:
    """Σ cₙ yⁿ by Horner's rule."""
    acc = 0.0
    for c in reversed(coefficients):
        acc = acc * y + c
    return acc


def _phi(k: float, t: float) -> tuple[float, float, float]:
    """φ1 = ∫₀ᵗ e^(−kτ) dτ, φ2 = ∫₀ᵗ φ1 and ψ = ∫₀ᵗ φ1², stable for k → 0 (k ≥ 0 1/s, t s).

    With them ω(t) = ω0 + a0 φ1, θ(t) = θ0 + ω0 t + a0 φ2 and ∫ω² = ω0² t + 2 ω0 a0 φ2 + a0² ψ.
    Below x = kt = 0.2 the series avoid the cancellation of the closed forms.
    """
    x = k * t
    if x < 2e-4:  # the usual case (viscous drag only): four terms reach rounding
        phi1 = t * (1.0 - x * (1 / 2 - x * (1 / 6 - x / 24)))
        phi2 = t * t * (1 / 2 - x * (1 / 6 - x * (1 / 24 - x / 120)))
        psi = t * t * t * (1 / 3 - x * (1 / 4 - x * (7 / 60 - x / 24)))
    elif x < 0.2:
        phi1 = t * _horner(_C_PHI1, -x)
        phi2 = t * t * _horner(_C_PHI2, -x)
        psi = t * t * t * _horner(_C_PSI, -x)
    else:
        e1 = math.expm1(-x)  # e^(−x) − 1
        phi1 = -e1 / k
        phi2 = (t - phi1) / k
        # ∫φ1² = (t − 2 φ1 + (1 − e^(−2x)) / 2k) / k², with 1 − e^(−2x) = −e1 (2 + e1)
        psi = (t - 2.0 * phi1 - e1 * (2.0 + e1) / (2.0 * k)) / (k * k)
    return phi1, phi2, psi


def _time_to(k: float, a0: float, dw: float) -> float:
    """Time for ω = ω0 + a0 φ1(t) to change by dw (same sign as a0), s; inf if never reached."""
    q = dw / a0
    if q <= 0.0:
        return math.inf
    if k == 0.0:
        return q
    kq = k * q
    if kq >= 1.0:
        return math.inf
    return -math.log1p(-kq) / k


@dataclass(frozen=True)
class CommandResult:
    """What became of a command: accepted or not, the value applied and whether it was clipped."""

    accepted: bool
    applied: float
    clipped: bool
    reason: str = ''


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


class Wheel:
    """A reaction wheel of one of the seed paper's three models, stepped at `physics_rate`."""

    def __init__(self, config: WheelConfig, namespace: str = '/') -> None:
        self._namespace = namespace
        self._apply_config(config)
        self._bus_voltage_v = config.motor.bus_voltage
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
        self._noise_sigma = c.motor.torque_noise * math.sqrt(c.physics_rate / 2.0)
        self._driver_decay = (math.exp(-self._dt / c.motor.driver_time_constant)
                              if c.motor.driver_time_constant > 0.0 else 0.0)

    def update_config(self, config: WheelConfig) -> None:
        """Change parameters between steps, keeping the state (validated by the caller)."""
        old = self._config
        for name in ('model', 'physics_rate', 'random_seed'):
            if getattr(config, name) != getattr(old, name):
                raise ParameterError(name, getattr(config, name), 'read-only while running')
        self._apply_config(config)
        if config.motor.bus_voltage != old.motor.bus_voltage:
            self._bus_voltage_v = config.motor.bus_voltage

    # ----------------------------------------------------------------- state
    def reset(self) -> None:
        """Back to the initial state: speed, angle, current, counters, idle, noise stream."""
        c = self._config
        self._k = 0
        self._w = c.wheel.initial_speed
        self._th = c.wheel.initial_angle
        self._i = 0.0
        self._integ = 0.0
        self._mode = 'idle'
        self._cmd = 0.0
        self._cmd_clipped = False
        self._last_cmd_time = 0.0
        self._timed_out = False
        self._rejected = 0
        self._clipped = 0
        self._motor_work = 0.0
        self._friction_work = 0.0
        self._rng = np.random.default_rng(stream_seed(c.random_seed, self._namespace))
        self._noise: list[float] = []
        self._noise_pos = 0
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
        """Bus voltage in force, V."""
        return self._bus_voltage_v

    # ----------------------------------------------------------------- inputs
    def set_command(self, mode: str, value: float) -> CommandResult:
        """Select a mode and its command (N·m, A or rad/s); effective at the next physics step."""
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
        if mode == 'speed' and self._mode != 'speed':
            self._integ = 0.0
        self._mode = mode
        self._cmd = applied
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
        return True

    # ----------------------------------------------------------------- physics helpers
    def _cogging(self, th: float) -> float:
        m = self._config.motor
        return m.cogging * math.sin(m.cogging_harmonic * th) if m.cogging else 0.0

    def _friction_at(self, w: float, drive_nm: float) -> float:
        if not self._has_friction:
            return 0.0
        f = self._config.friction
        if w == 0.0:
            return stick_friction_nm(drive_nm, f.breakaway_nm)
        return slip_friction_nm(w, f.coulomb, f.viscous, f.breakaway_nm, f.stribeck_speed)

    def _next_noise(self) -> float:
        if self._noise_pos >= len(self._noise):
            self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
            self._noise_pos = 0
        x = self._noise[self._noise_pos]
        self._noise_pos += 1
        return x

    def _current_demand(self) -> tuple[float, int]:
        """Driver current after command, limiter, driver lag and current limit; limit bits."""
        c = self._config
        m = c.motor
        w = self._w
        flags = 0
        mode = self._mode
        if mode == 'idle':
            self._i = 0.0
            return 0.0, 0
        kt = m.torque_constant
        i_torque_max = c.wheel.max_torque / kt if c.wheel.max_torque > 0.0 else math.inf
        if mode == 'torque':
            i_c = self._cmd / kt
        elif mode == 'current':
            i_c = self._cmd
        else:
            i_c = self._speed_loop(w, i_torque_max)
        if abs(i_c) > i_torque_max:
            i_c = math.copysign(i_torque_max, i_c)
            flags |= _L_TORQUE
        if m.speed_limit > 0.0 and abs(w) > m.speed_limit:
            i_c -= m.speed_limit_gain * (abs(w) - m.speed_limit) * math.copysign(1.0, w)
            flags |= _L_SPEED
        i = i_c + (self._i - i_c) * self._driver_decay
        if m.max_current > 0.0 and abs(i) > m.max_current:
            i = math.copysign(m.max_current, i)
            flags |= _L_CURRENT
        self._i = i
        return i, flags

    def _speed_loop(self, w: float, i_torque_max: float) -> float:
        """PI speed loop with conditional integration (anti-windup), current in A."""
        c = self._config
        m = c.motor
        err = self._cmd - w
        limit = i_torque_max
        if m.max_current > 0.0:
            limit = min(limit, m.max_current)
        # What the bridge can drive against the back-EMF in the direction the loop asks for.
        if m.back_emf_constant > 0.0 and err * w > 0.0:
            limit = min(limit, max(0.0, (self._bus_voltage_v - m.back_emf_constant * abs(w))
                                   / m.resistance))
        kp, ki = c.speed_control.kp, c.speed_control.ki
        trial = kp * err + ki * (self._integ + err * self._dt)
        if abs(trial) < limit or trial * err < 0.0:
            self._integ += err * self._dt
        if ki > 0.0 and math.isfinite(limit):
            bound = limit / ki
            self._integ = max(-bound, min(bound, self._integ))
        out = kp * err + ki * self._integ
        return max(-limit, min(limit, out)) if math.isfinite(limit) else out

    def _motor_piece(self, s: float, aw: float, i_d: float, rf: float, add: float,
                     outward: bool) -> tuple[float, float, float, float, bool]:
        """Motor torque τ_m = m0 + m1 ω in the back-EMF regime at |ω| = aw, sign s.

        Returns (m0, m1, inner, outer, emf): the regime holds for inner < |ω| < outer; `emf`
        says whether the back-EMF limit binds. At a boundary, `outward` picks the regime the
        wheel is moving into.
        """
        m = self._config.motor
        kt = m.torque_constant * rf
        if i_d == 0.0:
            return add, 0.0, 0.0, math.inf, False
        v = self._bus_voltage_v
        ke = m.back_emf_constant
        r = m.resistance
        sig = 1.0 if i_d > 0.0 else -1.0
        ai = abs(i_d)
        if ke == 0.0:
            lim = v / r
            if ai > lim:
                return add + kt * sig * lim, 0.0, 0.0, math.inf, True
            return add + kt * i_d, 0.0, 0.0, math.inf, False
        if sig == s:  # motoring: |i| ≤ max(0, (V − K_e|ω|)/R)
            wb = (v - r * ai) / ke  # the limit binds above this speed
            w0 = v / ke  # no motoring torque above this speed
            if aw < wb or (aw == wb and not outward):
                return add + kt * i_d, 0.0, -math.inf, wb, False
            if aw < w0 or (aw == w0 and not outward):
                return add + kt * sig * v / r, -kt * ke / r, wb, w0, True
            return add, 0.0, w0, math.inf, True
        # braking: |i| ≤ (V + K_e|ω|)/R
        wbb = (r * ai - v) / ke  # the limit binds below this speed
        if aw < wbb or (aw == wbb and not outward):
            return add + kt * sig * v / r, -kt * ke / r, -math.inf, wbb, True
        return add + kt * i_d, 0.0, wbb, math.inf, False

    # ----------------------------------------------------------------- stepping
    def advance(self, n_steps: int,
                inputs: Sequence[tuple[int, Callable[[], object]]] = ()) -> Output:
        """Integrate n physics steps (n ≥ 1) and return the state and the interval's averages.

        `inputs` are (step index, action) pairs sorted by index: an action (a `set_command`, a
        `set_bus_voltage`) runs just before the step of its index, 0 to n − 1, so that the
        averages still cover the whole interval; index n runs after the output is taken.
        """
        w_start = self._w
        jf_c = jf_s = 0.0  # ∫ ω² û dt in (e1, e2) coordinates
        flags = 0
        j = 0
        n_inputs = len(inputs)
        for step in range(n_steps):
            while j < n_inputs and inputs[j][0] <= step:
                inputs[j][1]()
                j += 1
            flags |= self._step_once()
            w2i, c_m, s_m = self._step_w2, self._step_c, self._step_s
            jf_c += w2i * c_m
            jf_s += w2i * s_m
        out = self._output(n_steps * self._dt, w_start, jf_c, jf_s, flags)
        for _, action in inputs[j:]:
            action()
        return out

    def _step_once(self) -> int:
        """One physics step; leaves ∫ω² dt and the mean radial direction in self._step_*."""
        c = self._config
        h = self._dt
        timeout = c.command_timeout
        if (timeout > 0.0 and self._mode != 'idle'
                and self.time_s - self._last_cmd_time >= timeout - 1e-12):
            self._mode = 'idle'
            self._cmd = 0.0
            self._cmd_clipped = False
            self._timed_out = True
        flags = 0
        th0 = self._th
        if self._has_motor:
            m = c.motor
            i_d, flags = self._current_demand()
            rf = 1.0 + m.ripple * math.sin(m.ripple_harmonic * th0) if m.ripple else 1.0
            add = self._cogging(th0) + self._noise_sigma * self._next_noise()
        else:
            i_d = 0.0
            rf = 1.0
            add = self._cmd if self._mode == 'torque' else 0.0
        fr = c.friction
        if self._has_friction:
            tc, b, ts, ws = fr.coulomb, fr.viscous, fr.breakaway_nm, fr.stribeck_speed
        else:
            tc = b = ts = 0.0
            ws = 1.0
        ds = ts - tc
        inertia = c.wheel.inertia
        wmax = c.wheel.max_speed
        w = self._w
        th = th0
        t_rem = h
        w2_int = 0.0
        motor_work = 0.0
        friction_work = 0.0
        tau_m = tau_f = 0.0
        for _seg in range(_MAX_SEGMENTS):
            if t_rem <= 0.0:
                break
            if w == 0.0:
                m0, m1, _, _, emf = (self._motor_piece(1.0, 0.0, i_d, rf, add, True)
                                     if self._has_motor else (add, 0.0, 0, 0, False))
                if emf:
                    flags |= _L_EMF
                if abs(m0) <= ts:  # stiction holds for the rest of the step
                    tau_m, tau_f = m0, m0
                    break
                s = 1.0 if m0 > 0.0 else -1.0
            else:
                s = 1.0 if w > 0.0 else -1.0
            aw = abs(w)
            x = w / ws
            g = math.exp(-x * x) if ds else 0.0
            cf = tc + ds * g
            # Net torque at the segment start decides the direction at regime boundaries.
            if self._has_motor:
                m0, m1, inner, outer, emf = self._motor_piece(s, aw, i_d, rf, add, True)
                a0 = (m0 + m1 * w - s * cf - b * w) / inertia
                if aw == inner and s * a0 <= 0.0:  # on a regime boundary, moving inwards
                    m0, m1, inner, outer, emf = self._motor_piece(s, aw, i_d, rf, add, False)
                    a0 = (m0 + m1 * w - s * cf - b * w) / inertia
                if emf:
                    flags |= _L_EMF
            else:
                m0, m1, inner, outer = add, 0.0, -math.inf, math.inf
                a0 = (m0 - s * cf - b * w) / inertia
            k = (b - m1) / inertia
            if wmax > 0.0 and aw >= wmax and s * a0 > 0.0:
                # Held at the speed limit: the motor torque meets friction. (A wheel above a
                # limit lowered at run time is held where it is, never moved by a jump.)
                tau_f = b * w + s * cf
                tau_m = tau_f
                dth = w * t_rem
                th += dth
                w2_int += w * w * t_rem
                motor_work += tau_m * dth
                friction_work += tau_f * dth
                flags |= _L_SPEED
                t_rem = 0.0
                break
            # Earliest event within the rest of the step.
            t_ev = t_rem
            target = None
            if a0 != 0.0:
                if s * a0 < 0.0:  # slowing down: zero speed or the inner regime boundary
                    bound = max(inner, 0.0)
                    t = _time_to(k, a0, s * bound - w)
                    if t < t_ev:
                        t_ev, target = t, s * bound
                else:  # speeding up: the speed limit or the outer regime boundary
                    bound = min(outer, wmax) if wmax > 0.0 else outer
                    if math.isfinite(bound):
                        t = _time_to(k, a0, s * bound - w)
                        if t < t_ev:
                            t_ev, target = t, s * bound
            phi1, phi2, psi = _phi(k, t_ev)
            w_end = w + a0 * phi1 if target is None else target
            dth = w * t_ev + a0 * phi2
            w2 = w * w * t_ev + 2.0 * w * a0 * phi2 + a0 * a0 * psi  # ∫ω² dt
            w2_int += w2
            motor_work += m0 * dth + m1 * w2
            friction_work += s * cf * dth + b * w2
            th += dth
            w = w_end
            t_rem -= t_ev
            tau_m = m0 + m1 * w
            tau_f = b * w + s * cf if w != 0.0 else stick_friction_nm(tau_m, ts)
        self._k += 1
        self._w = w
        self._th = th
        # The current that drives the final motor torque (back-EMF or speed limit included).
        i_now = (tau_m - add) / (c.motor.torque_constant * rf) if self._has_motor else 0.0
        if self._has_motor:
            self._i = i_now  # the limits clamp the driver state itself: nothing winds up
        self._tau_m_now = tau_m
        self._tau_f_now = tau_f
        self._i_now = i_now
        self._motor_work += motor_work
        self._friction_work += friction_work
        # Mean radial direction over the step: ∫û dθ / Δθ = sinc(Δθ/2) û(θ_mid).
        dth = th - th0
        half = 0.5 * dth
        sinc = math.sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
        th_mid = th0 + half
        self._step_w2 = w2_int
        self._step_c = sinc * math.cos(th_mid)
        self._step_s = sinc * math.sin(th_mid)
        return flags

    # ----------------------------------------------------------------- outputs
    def _power(self, i: float, w: float) -> tuple[float, float]:
        if not self._has_motor:
            return 0.0, 0.0
        m = self._config.motor
        p = m.quiescent_power + i * i * m.resistance + m.back_emf_constant * i * w
        return (p if m.regenerative else max(p, m.quiescent_power)), p

    def _limits(self, flags: int) -> tuple[str, ...]:
        return tuple(n for n, bit in zip(LIMIT_NAMES, _LIMIT_BITS, strict=True)
                     if flags & bit)

    def initial_output(self) -> Output:
        """The state at the current instant with zero interval averages (telemetry cycle 0)."""
        return self._output(0.0, self._w, 0.0, 0.0, 0)

    def _output(self, length_s: float, w_start: float, jf_c: float, jf_s: float,
                flags: int) -> Output:
        c = self._config
        im = c.imbalance
        inertia = c.wheel.inertia
        w, th = self._w, self._th
        active = self._has_motor  # imbalance is part of the proposed model
        us = im.static if active else 0.0
        ud = im.dynamic if active else 0.0
        force, torque = imbalance_wrench(w, th, us, ud, im.static_phase, im.dynamic_phase,
                                         self._e1, self._e2, self._position)
        momentum = inertia * w * self._axis
        zero = np.zeros(3)
        if length_s > 0.0:
            reaction = (-inertia * (w - w_start) / length_s) * self._axis
            fc, fs = rotate_plane(jf_c, jf_s, im.static_phase)
            tc, ts = rotate_plane(jf_c, jf_s, im.dynamic_phase)
            f_avg = (us / length_s) * (fc * self._e1 + fs * self._e2)
            t_avg = (ud / length_s) * (tc * self._e1 + ts * self._e2)
            wrench_force = f_avg
            wrench_torque = reaction + t_avg + cross(self._position, f_avg)
        else:
            reaction = zero
            wrench_force = zero.copy()
            wrench_torque = zero.copy()
        p, p_raw = self._power(self._i_now, w)
        return Output(
            time_s=self.time_s, speed_rad_s=w, angle_rad=wrap_angle(th),
            motor_torque_nm=self._tau_m_now, friction_torque_nm=self._tau_f_now,
            current_a=self._i_now, bus_voltage_v=self._bus_voltage_v if self._has_motor else 0.0,
            bus_power_w=p, bus_power_regen_w=p_raw, momentum_body=momentum,
            reaction_torque_body=reaction, imbalance_force_body=force,
            imbalance_torque_body=torque, wrench_force_body=wrench_force,
            wrench_torque_body=wrench_torque, mode=self._mode, command=self._cmd,
            command_clipped=self._cmd_clipped, limits=self._limits(flags),
            faults=('command_timeout',) if self._timed_out else (),
            rejected_commands=self._rejected, clipped_commands=self._clipped,
            motor_work_j=self._motor_work, friction_work_j=self._friction_work,
            kinetic_energy_j=0.5 * inertia * w * w)
