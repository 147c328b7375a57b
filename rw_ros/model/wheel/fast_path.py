"""The wheel's fast path: steps certain to be one event-free `affine` segment, evaluated inline.

`segments.run_step` walks the regimes for every step; most steps of a spinning wheel end in the
same one (`affine`: a lag-free, or settled, current piecewise affine in |ω|, away from zero, the
Stribeck band, every drive piece boundary and wheel.max_speed). `FastPath._fast_steps` takes such
steps without the walk and evaluates the same formulas in the same order, so the state is the
walk's bit for bit (test_model_fast_path). Without ripple, cogging or noise the step's motor
torque m0 + m1 ω and φ(k, h) are constants of the command; with them (a varying drive) the
ripple and cogging (their mean over the angle the step's own solution sweeps, the fixed point of
`drive.consistent_sweep` over the same trial solutions as the walk's) and one noise draw change
K_t and the added torque every step, as `Wheel._step_once` computes them.

A driver lag does not stop it once the current has settled on the lag-free one below the
overspeed limiter (where the walk's `lagging` and `coupled` regimes pass the step on to `affine`).
The mixin reads and writes `Wheel`'s state; it is a module of its own only to keep `wheel.py`
short enough to read.
"""

from __future__ import annotations

import math

from rw_ros.model.wheel.drive import L_SPEED, consistent_sweep
from rw_ros.model.wheel.friction import stick_friction_nm
from rw_ros.model.wheel.rotor import phi

_NOISE_BLOCK = 4096
"""Noise draws made at a time (numpy's generator is cheap per block, dear per call)."""


class FastPath:
    """`Wheel`'s fast path (a mixin: every attribute it uses is `Wheel`'s)."""

    def _fast_steps(self, count: int, jf: list) -> int:
        """Up to `count` steps of the one-segment affine regime on a fast path; steps taken.

        Any step it does not take is left to `_step_once`; `jf` accumulates ∫ω² û dt (two
        components) and the limit flags as `advance` does.
        """
        mode = self._mode
        if (count <= 0 or mode == 'speed' or self._seized or self._latch_speed
                or self._jitter_on or self._thermal_on):
            return 0  # seizure, latch, harmonics and b(T) are decided step by step
        w = self._w
        idle = mode == 'idle'
        if w == 0.0:
            return self._rest_steps(count, idle, jf)
        s = 1.0 if w > 0.0 else -1.0
        key = (mode, self._cmd_drive, s, self._limits_now, self._config)
        const = self._fast_const if key == self._fast_key else None
        if const is None or not const[0] < s * w < const[1]:
            const = self._fast_constants(s, abs(w), idle)
            self._fast_key, self._fast_const = key, const
        if const is None:
            return 0
        has_motor = self._has_motor
        if has_motor and self._st.lam != 0.0 and not idle and not self._settled(s, const):
            return 0
        count = min(count, self._steps_before_timeout(self._k, idle))
        varying = self._varying_drive()
        done = self._affine_steps(count, s, const, jf, varying)
        if done == 0:
            return 0
        if has_motor and not varying:
            self._consume_noise(done)
        self._k += done
        self._tau_f_now = self._st.b * self._w + const[6]
        self._i_now = self._i = s * (const[7] + const[8] * abs(self._w))
        jf[2] |= const[12]
        return done

    def _varying_drive(self) -> bool:
        """Whether ripple, cogging or noise change the drive's torque from step to step."""
        return self._has_motor and (self._noise_sigma != 0.0 or self._angle_terms[0]
                                    or self._angle_terms[2])

    def _rest_steps(self, count: int, idle: bool, jf: list) -> int:
        """Steps at rest while friction holds a constant drive (the walk's `stick`); steps taken.

        Every such step leaves the state as it found it but for the step count and the noise
        stream, so the walk's sums of zeros (x + 0.0, which turns −0.0 into 0.0) are made once.
        """
        if self._varying_drive():
            return 0
        st = self._st
        rest = st.inertia * self._alpha
        if self._has_motor:
            i_c, flags = self._command_current()
            st.idle, st.i_c, st.lim, st.kt = idle, i_c, self._limits_now, self._kt
            p = st.piece(1.0, 0.0, True)
            i = self._i
            if (st.lam != 0.0 and not idle and i != p.j0
                    and not abs(i - p.j0) <= 1e-15 * (abs(i) + abs(p.j0)) + 1e-300):
                return 0  # a lagging current still moving: the walk's stick solves it
            tau_m = (0.0 + 0.0) + st.kt * p.j0  # st.add: cogging and noise off
            i, flags = p.j0, flags | p.flags
        else:
            tau_m = self._cmd if self._mode == 'torque' else 0.0
            i, flags = 0.0, 0
        if not abs(tau_m - rest) <= st.ts:
            return 0  # it breaks away
        count = min(count, self._steps_before_timeout(self._k, idle))
        if count <= 0:
            return 0
        th = self._th
        jf[0] += 0.0 * math.cos(th + 0.0)
        jf[1] += 0.0 * math.sin(th + 0.0)
        jf[2] |= flags
        if self._has_motor:
            self._consume_noise(count)
        self._w_before = self._w if count == 1 else 0.0
        self._w = 0.0
        self._th = th + 0.0
        self._k += count
        self._i = self._i_now = i
        self._tau_m_now = tau_m
        self._tau_f_now = stick_friction_nm(tau_m - st.inertia * self._alpha, st.ts)
        self._motor_work += 0.0
        self._friction_work += 0.0
        return count

    def _settled(self, s: float, const: tuple) -> bool:
        """Whether a lagging driver's current is the lag-free one (`Step.settled`'s test), below
        the overspeed limiter: the walk's `lagging` and `coupled` regimes then pass the step on."""
        if const[12] & L_SPEED:
            return False
        i = self._i
        target = s * (const[7] + const[8] * abs(self._w))
        return i == target or abs(i - target) <= 1e-15 * (abs(i) + abs(target)) + 1e-300

    def _affine_steps(self, count: int, s: float, const: tuple, jf: list, varying: bool) -> int:
        """The fast loop; steps taken. With `varying` (ripple, cogging, noise) K_t and the added
        torque are the step's, as `_step_once` makes them; else the command's constants."""
        _, _, lo, hi, m0, m1, scf, j0, j1, phi1, phi2, psi, _ = const
        st = self._st
        b, inertia, alpha, h = st.b, st.inertia, self._alpha, self._dt
        sigma = self._noise_sigma
        angle_terms = bool(self._angle_terms[0] or self._angle_terms[2])
        angle_drive = self._angle_drive
        w, th, w_prev = self._w, self._th, self._w_before
        jf_c, jf_s = jf[0], jf[1]
        mwork, fwork = self._motor_work, self._friction_work
        sin, cos = math.sin, math.cos
        trial: list = [math.nan, None]  # (k of φ, the last trial's (m0, m1, a0, φ) or None)
        done = 0
        while done < count:
            aw = s * w
            if varying:
                if self._noise_pos >= len(self._noise):  # peek: drawn if the step is taken
                    self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
                    self._noise_pos = 0
                noise = sigma * self._noise[self._noise_pos]

                def swept_by(swept: float, w: float = w, th: float = th, aw: float = aw,
                             noise: float = noise) -> float:
                    """The walk's one affine segment with the angle terms over `swept`."""
                    kt, cog = angle_drive(th, swept)
                    m0_t = (cog + noise) + kt * s * j0
                    m1_t = kt * j1
                    k = (b - m1_t) / inertia
                    a0_t = (m0_t + m1_t * w - scf - b * w) / inertia - alpha
                    margin = 2.0 * abs(a0_t) * h
                    if not k >= 0.0 or aw - lo <= margin or hi - aw <= margin:
                        trial[1] = None  # not the one segment: the walk takes the step
                        return swept
                    if k != trial[0]:
                        trial[0], trial[2:] = k, phi(k, h)
                    trial[1] = (m0_t, m1_t, a0_t)
                    return 0.0 + (w * h + a0_t * trial[3])

                consistent_sweep(swept_by, h * (1.5 * w - 0.5 * w_prev), angle_terms)
                if trial[1] is None:
                    break
                m0, m1, a0 = trial[1]
                phi1, phi2, psi = trial[2:]
                self._noise_pos += 1
            else:
                a0 = (m0 + m1 * w - scf - b * w) / inertia - alpha
                margin = 2.0 * abs(a0) * h
                if aw - lo <= margin or hi - aw <= margin:
                    break
            w_end = w + a0 * phi1
            dth = w * h + a0 * phi2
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
            self._w_before, self._w, self._th = w_prev, w, th
            self._tau_m_now = m0 + m1 * w
            self._motor_work, self._friction_work = mwork, fwork
            jf[0], jf[1] = jf_c, jf_s
        return done

    def _fast_constants(self, s: float, aw: float, idle: bool) -> tuple | None:
        """The fast path's constants for one command, direction and drive piece (or None).

        (piece inner, outer, event levels lo, hi, m0, m1, s·τ_c, j0, j1, φ1, φ2, ψ, flags),
        computed as `_step_once` and `segments` compute them (m0, m1 and φ for the nominal K_t
        and no added torque: the fixed-drive loop's).
        """
        st = self._st
        if self._has_motor:
            i_c, cmd_flags = self._command_current()
            st.idle, st.i_c, st.lim, st.kt = idle, i_c, self._limits_now, self._kt
            add = 0.0 + 0.0  # cogging and noise off: st.add as _step_once makes it
        else:
            cmd_flags = 0
            st.idle = idle
            add = self._cmd if self._mode == 'torque' else 0.0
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
        """Steps from step k on before `_step_once`'s command-timeout test fires (or a bound)."""
        timeout = self._config.command_timeout
        if timeout <= 0.0 or idle:
            return 1 << 62
        rate, last, due = self._config.physics_rate, self._last_cmd_time, timeout - 1e-12
        k_due = max(k, math.ceil((last + due) * rate) - 2)
        while k_due / rate - last < due:  # the same test as _step_once, from just below
            k_due += 1
        return k_due - k

    def _consume_noise(self, n: int) -> None:
        """Skip n draws of the noise stream, as n calls of `_next_noise` would."""
        while n > 0:
            if self._noise_pos >= len(self._noise):
                self._noise = self._rng.standard_normal(_NOISE_BLOCK).tolist()
                self._noise_pos = 0
            take = min(n, len(self._noise) - self._noise_pos)
            self._noise_pos += take
            n -= take
