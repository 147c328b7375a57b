"""The wheel's fast path: steps certain to be one event-free `affine` segment, evaluated inline.

`segments.run_step` walks the regimes for every step; most steps of a spinning wheel end in the
same one (`affine`: a lag-free, or settled, current piecewise affine in |ω|, away from zero, the
Stribeck band, every drive piece boundary and wheel.max_speed). `FastPath.steps` takes such
steps without the walk and evaluates the same formulas in the same order, so the state is the
walk's bit for bit (test_model_fast_path). Without ripple, cogging or noise the step's motor
torque m0 + m1 ω and φ(k, h) are constants of the command; with them (a varying drive) the
ripple and cogging (their mean over the angle the step's own solution sweeps, the fixed point of
`drive.consistent_sweep` over the same trial solutions as the walk's) and one noise draw change
K_t and the added torque every step, as `Wheel._step_once` computes them.

A driver lag does not stop it once the current has settled on the lag-free one below the
overspeed limiter (where the walk's `lagging` and `coupled` regimes pass the step on to `affine`).

Its interface: it is handed, once, the objects it shares with `Wheel` (the `RotorState` it
advances, the `NoiseStream` it draws from, the `CommandState` it reads, the `Step` holding the
rotor's constants, and the command current as a function), and told by `configure` what the
configuration makes of the drive; it reads nothing else of the wheel.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from rw_ros.model.wheel.commands import CommandState
from rw_ros.model.wheel.drive import L_SPEED, SWEEP_ITERATIONS, Limits
from rw_ros.model.wheel.friction import stick_friction_nm
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.model.wheel.rotor import phi
from rw_ros.model.wheel.segments import Step
from rw_ros.model.wheel.state import NoiseStream, RotorState


class FastPath:
    """A wheel's fast path over the state it is handed (see the module's docstring)."""

    def __init__(self, rotor: RotorState, noise: NoiseStream, commands: CommandState,
                 step: Step, command_current: Callable[[], tuple[float, int]]) -> None:
        self._rs = rotor
        self._noise = noise
        self._cs = commands
        self._st = step  # the rotor's constants (h, inertia, b, τ_c, …) as the walk holds them
        self._command_current = command_current  # (A, limit bits), as `Wheel` steps it
        self._key: tuple | None = None  # the constants below and what they are for
        self._const: tuple | None = None
        self._config: WheelConfig | None = None
        self._limits: Limits | None = None
        self._kt = self._sigma = self._dt = 0.0
        self._angle_terms = (0.0, 0.0, 0.0, 0.0)
        self._has_motor = self._off = False
        self._due_key: tuple | None = None  # (rate, last command time, timeout) of _k_due
        self._k_due = 0

    def configure(self, config: WheelConfig, limits: Limits, kt: float, noise_sigma: float,
                  angle_terms: tuple[float, float, float, float], step_by_step: bool) -> None:
        """The drive in force: the configuration, the limits, the derated K_t (N·m/A), the noise
        per draw (N·m), (ripple, its harmonic, cogging, its harmonic), and whether something
        (seizure, the latch, harmonics, b(T)) is decided step by step, which stops the path."""
        self._config = config
        self._limits = limits
        self._kt = kt
        self._sigma = noise_sigma
        self._angle_terms = angle_terms
        self._off = step_by_step
        self._dt = self._st.h
        self._has_motor = self._st.has_motor

    def steps(self, count: int, jf: list) -> int:
        """Up to `count` steps of the one-segment affine regime on a fast path; steps taken.

        Any step it does not take is left to the regime walk; `jf` accumulates ∫ω² û dt (two
        components) and the limit flags as `Wheel.advance` does.
        """
        mode = self._cs.mode
        if count <= 0 or mode in ('speed', 'pwm') or self._off:
            return 0  # the speed loop's and PWM's current, seizure, latch, harmonics and b(T)
            # are decided step by step (at each step's start speed)
        rs = self._rs
        w = rs.w
        idle = mode == 'idle'
        if w == 0.0:
            return self._rest_steps(count, idle, jf)
        s = 1.0 if w > 0.0 else -1.0
        key = (mode, self._cs.cmd_drive, s, self._limits, self._config)
        const = self._const if key == self._key else None
        if const is None or not const[0] < s * w < const[1]:
            const = self._constants(s, abs(w), idle)
            self._key, self._const = key, const
        if const is None:
            return 0
        has_motor = self._has_motor
        if has_motor and self._st.lam != 0.0 and not idle and not self._settled(s, const):
            return 0
        count = min(count, self._steps_before_timeout(rs.k, idle))
        varying = self._varying_drive()
        done = self._affine_steps(count, s, const, jf, varying)
        if done == 0:
            return 0
        if has_motor and not varying:
            self._noise.skip(done)
        rs.k += done
        rs.tau_f_now = self._st.b * rs.w + const[6]
        rs.i_now = rs.i = s * (const[7] + const[8] * abs(rs.w))
        jf[2] |= const[12]
        return done

    def _varying_drive(self) -> bool:
        """Whether ripple, cogging or noise change the drive's torque from step to step."""
        return self._has_motor and (self._sigma != 0.0 or self._angle_terms[0]
                                    or self._angle_terms[2])

    def _rest_steps(self, count: int, idle: bool, jf: list) -> int:
        """Steps at rest while friction holds a constant drive (the walk's `stick`); steps taken.

        Every such step leaves the state as it found it but for the step count and the noise
        stream, so the walk's sums of zeros (x + 0.0, which turns −0.0 into 0.0) are made once.
        """
        if self._varying_drive():
            return 0
        st, rs = self._st, self._rs
        rest = st.inertia * rs.alpha
        if self._has_motor:
            i_c, flags = self._command_current()
            st.idle, st.i_c, st.lim, st.kt = idle, i_c, self._limits, self._kt
            p = st.piece(1.0, 0.0, True)
            i = rs.i
            if (st.lam != 0.0 and not idle and i != p.j0
                    and not abs(i - p.j0) <= 1e-15 * (abs(i) + abs(p.j0)) + 1e-300):
                return 0  # a lagging current still moving: the walk's stick solves it
            tau_m = (0.0 + 0.0) + st.kt * p.j0  # st.add: cogging and noise off
            i, flags = p.j0, flags | p.flags
        else:
            tau_m = self._cs.cmd if self._cs.mode == 'torque' else 0.0
            i, flags = 0.0, 0
        if not abs(tau_m - rest) <= st.ts:
            return 0  # it breaks away
        count = min(count, self._steps_before_timeout(rs.k, idle))
        if count <= 0:
            return 0
        th = rs.th
        jf[0] += 0.0 * math.cos(th + 0.0)
        jf[1] += 0.0 * math.sin(th + 0.0)
        jf[2] |= flags
        if self._has_motor:
            self._noise.skip(count)
        rs.w_before = rs.w if count == 1 else 0.0
        rs.w = 0.0
        rs.th = th + 0.0
        rs.k += count
        rs.i = rs.i_now = i
        rs.tau_m_now = tau_m
        rs.tau_f_now = stick_friction_nm(tau_m - st.inertia * rs.alpha, st.ts)
        rs.motor_work += 0.0
        rs.friction_work += 0.0
        return count

    def _settled(self, s: float, const: tuple) -> bool:
        """Whether a lagging driver's current is the lag-free one (`Step.settled`'s test), below
        the overspeed limiter: the walk's `lagging` and `coupled` regimes then pass the step on."""
        if const[12] & L_SPEED:
            return False
        rs = self._rs
        i = rs.i
        target = s * (const[7] + const[8] * abs(rs.w))
        return i == target or abs(i - target) <= 1e-15 * (abs(i) + abs(target)) + 1e-300

    def _affine_steps(self, count: int, s: float, const: tuple, jf: list, varying: bool) -> int:
        """The fast loop; steps taken. With `varying` (ripple, cogging, noise) K_t and the added
        torque are the step's, as `Wheel._step_once` makes them; else the command's constants."""
        _, _, lo, hi, m0, m1, scf, j0, j1, phi1, phi2, psi, _ = const
        st, rs, nz = self._st, self._rs, self._noise
        b, inertia, alpha, h = st.b, st.inertia, rs.alpha, self._dt
        sigma, terms = self._sigma, self._angle_terms
        angle_terms = bool(terms[0] or terms[2])
        ripple_n, cogging_n = terms[1], terms[3]
        trial_step = self._trial_step(s, const, b, inertia, alpha, h) if varying else None
        w, th, w_prev = rs.w, rs.th, rs.w_before
        jf_c, jf_s = jf[0], jf[1]
        mwork, fwork = rs.motor_work, rs.friction_work
        sin, cos = math.sin, math.cos
        trial: list = [math.nan, None, 0.0, 0.0, 0.0]  # k of φ, the trial's (m0, m1, a0), φ
        done = 0
        while done < count:
            aw = s * w
            wh = w * h
            if trial_step is not None:
                if nz.pos >= len(nz.block):  # peek: drawn if the step is taken
                    nz.refill()
                noise = sigma * nz.block[nz.pos]
                # drive.consistent_sweep over the trial solutions, inlined (the same secant
                # steps, tests and last call): a call per trial instead of five
                mid_r, mid_c = ripple_n * th, cogging_n * th
                x0 = h * (1.5 * w - 0.5 * w_prev)
                # the step's terms every trial shares, computed once (the same operations)
                bw, lo_gap, hi_gap = b * w, aw - lo, hi - aw
                x1 = trial_step(x0, w, bw, wh, lo_gap, hi_gap, mid_r, mid_c, noise, trial)
                g0 = x1 - x0
                if angle_terms and not abs(g0) <= 1e-15 * abs(x0) + 1e-300:
                    g1 = trial_step(x1, w, bw, wh, lo_gap, hi_gap, mid_r, mid_c, noise,
                                    trial) - x1
                    for _ in range(SWEEP_ITERATIONS):
                        if abs(g1) <= 1e-15 * abs(x1) + 1e-300:
                            break
                        x2 = x1 - g1 * (x1 - x0) / (g1 - g0) if g1 != g0 else x1 + g1
                        if not math.isfinite(x2):
                            x2 = x1 + g1
                        x0, g0, x1 = x1, g1, x2
                        g1 = trial_step(x1, w, bw, wh, lo_gap, hi_gap, mid_r, mid_c, noise,
                                        trial) - x1
                if trial[1] is None:
                    break
                m0, m1, a0 = trial[1]
                phi1, phi2, psi = trial[2], trial[3], trial[4]
                nz.pos += 1
            else:
                a0 = (m0 + m1 * w - scf - b * w) / inertia - alpha
                margin = 2.0 * abs(a0) * h
                if aw - lo <= margin or hi - aw <= margin:
                    break
            w_end = w + a0 * phi1
            dth = wh + a0 * phi2
            w2 = w * w * h + 2.0 * w * a0 * phi2 + a0 * a0 * psi
            mwork += 0.0 + (m0 * dth + m1 * w2)  # 0.0 + : the Step's sums start at 0.0
            fwork += 0.0 + (scf * dth + b * w2)
            dth = 0.0 + dth
            w2 = 0.0 + w2
            half = 0.5 * dth
            sinc = sin(half) / half if abs(half) > 1e-8 else 1.0 - half * half / 6.0
            th_mid = th + half
            th = th + dth
            jf_c += w2 * (sinc * cos(th_mid))
            jf_s += w2 * (sinc * sin(th_mid))
            w_prev = w
            w = w_end
            done += 1
        if done:
            rs.w_before, rs.w, rs.th = w_prev, w, th
            rs.tau_m_now = m0 + m1 * w
            rs.motor_work, rs.friction_work = mwork, fwork
            jf[0], jf[1] = jf_c, jf_s
        return done

    def _trial_step(self, s: float, const: tuple, b: float, inertia: float, alpha: float,
                    h: float) -> Callable[..., float]:
        """The varying loop's trial solution of one step, for a swept angle (rad): the walk's
        one affine segment with ripple and cogging averaged over it (`drive.angle_drive` and
        `drive.swept_mean_sin` inlined, in their operations and order). It leaves the trial's
        (m0, m1, a0) in trial[1] (None if the step is not the one segment: then it returns the
        sweep it was given, which ends the secant iteration) and φ for its k in trial[2:5]."""
        *_, scf, j0, j1, _, _, _, _ = const
        kt_nom = self._kt
        ripple, ripple_n, cogging, cogging_n = self._angle_terms
        half_r, half_c = 0.5 * ripple_n, 0.5 * cogging_n
        shared = ripple_n == cogging_n  # the same mean serves both (same inputs, same value)
        sin = math.sin
        kt_s = None if ripple else kt_nom * s

        def trial_step(swept: float, w: float, bw: float, wh: float, lo_gap: float,
                       hi_gap: float, mid_r: float, mid_c: float, noise: float,
                       trial: list) -> float:
            if ripple:
                half = half_r * swept
                mid = mid_r + half
                if abs(half) < 1e-4:
                    mean_r = sin(mid) * (1.0 - half * half / 6.0)
                else:
                    mean_r = sin(mid) * sin(half) / half
                kt = kt_nom * (1.0 + ripple * mean_r)
                kt_sj = kt * s * j0
            else:
                kt = kt_nom
                kt_sj = kt_s * j0
            if not cogging:
                cog = 0.0
            elif ripple and shared:
                cog = cogging * mean_r
            else:
                half = half_c * swept
                mid = mid_c + half
                if abs(half) < 1e-4:
                    cog = cogging * (sin(mid) * (1.0 - half * half / 6.0))
                else:
                    cog = cogging * (sin(mid) * sin(half) / half)
            m0_t = (cog + noise) + kt_sj
            m1_t = kt * j1
            k = (b - m1_t) / inertia
            a0_t = (m0_t + m1_t * w - scf - bw) / inertia - alpha  # bw = b * w
            margin = 2.0 * abs(a0_t) * h
            if not k >= 0.0 or lo_gap <= margin or hi_gap <= margin:
                trial[1] = None  # not the one segment: the walk takes the step
                return swept
            if k != trial[0]:
                trial[0], trial[2:] = k, phi(k, h)
            trial[1] = (m0_t, m1_t, a0_t)
            return 0.0 + (wh + a0_t * trial[3])  # wh = w * h

        return trial_step

    def _constants(self, s: float, aw: float, idle: bool) -> tuple | None:
        """The fast path's constants for one command, direction and drive piece (or None).

        (piece inner, outer, event levels lo, hi, m0, m1, s·τ_c, j0, j1, φ1, φ2, ψ, flags),
        computed as `Wheel._step_once` and `segments` compute them (m0, m1 and φ for the nominal
        K_t and no added torque: the fixed-drive loop's).
        """
        st = self._st
        if self._has_motor:
            i_c, cmd_flags = self._command_current()
            st.idle, st.i_c, st.lim, st.kt = idle, i_c, self._limits, self._kt
            add = 0.0 + 0.0  # cogging and noise off: st.add as _step_once makes it
        else:
            cmd_flags = 0
            st.idle = idle
            add = self._cs.cmd if self._cs.mode == 'torque' else 0.0
        p = st.piece(s, aw, True)
        kt = st.kt
        m0 = add + kt * s * p.j0
        m1 = kt * p.j1
        k = (st.b - m1) / st.inertia
        if not k >= 0.0:
            return None
        wmax = st.wmax
        lo = max(p.inner, 0.0, st.band)  # the event levels below and above |ω| (EVENTS)
        hi = min(p.outer, wmax) if wmax > 0.0 else p.outer
        return (p.inner, p.outer, lo, hi, m0, m1, s * st.tc, p.j0, p.j1, *phi(k, self._dt),
                cmd_flags | p.flags)

    def _steps_before_timeout(self, k: int, idle: bool) -> int:
        """Steps from step k on before the walk's command-timeout test fires (or a bound)."""
        timeout = self._config.command_timeout
        if timeout <= 0.0 or idle:
            return 1 << 62
        rate, last, due = self._config.physics_rate, self._cs.last_cmd_time, timeout - 1e-12
        key = (rate, last, due)
        if key != self._due_key:  # the first step whose test fires, once per command
            k_due = math.ceil((last + due) * rate) - 2
            while k_due / rate - last < due:  # the same test as _step_once, from just below
                k_due += 1
            self._due_key, self._k_due = key, k_due
        # the test is monotone in the step index: from k it first fires at the later of both
        return max(k, self._k_due) - k
