"""Harmonic imbalance jitter (doc/model.md §5, Masterson & Miller 2002), beside the fundamental.

Harmonic i of a set adds `C_i ω² û(h_i θ + α_i)` to the radial force (C in kg·m = N/(rad/s)²)
or the radial torque (C in kg·m² = N·m/(rad/s)²), with û the rotating radial unit vector of
`rw_ros.model.wheel.imbalance`: each body-frame component is a sinusoid at h_i ω/2π Hz of amplitude
C_i ω². The phase comes from the integrated, unwrapped angle θ (fractional h_i need it). With
h = 1, C = U_s, α = φ_s a term is exactly the static imbalance. Everything here is in the plane
coordinates (along e1, e2) of that module.
"""

from __future__ import annotations

import math

from rw_ros.model.wheel.parameters import HarmonicParams

Terms = tuple[tuple[float, float, float], ...]
"""(h, C, α) per harmonic term."""


def _terms(numbers: tuple[float, ...], coefficients: tuple[float, ...],
           phases: tuple[float, ...]) -> Terms:
    return tuple((h, c, a) for h, c, a in zip(numbers, coefficients, phases, strict=True)
                 if c != 0.0)


def plane_sum(terms: Terms, speed_rad_s: float, angle_rad: float) -> tuple[float, float]:
    """Σ C ω² (cos, sin)(h θ + α): the instantaneous sum in (e1, e2), N or N·m."""
    w2 = speed_rad_s * speed_rad_s
    c = s = 0.0
    for h, coef, alpha in terms:
        arg = h * angle_rad + alpha
        c += coef * math.cos(arg)
        s += coef * math.sin(arg)
    return w2 * c, w2 * s


def step_sum(terms: Terms, w2_dt: float, angle_mid_rad: float,
             half_sweep_rad: float) -> tuple[float, float]:
    """∫ Σ C ω² û(h θ + α) dt over one step in (e1, e2), N·s or N·m·s.

    `w2_dt` is ∫ ω² dt over the step (rad²/s), the angle swept is 2·half_sweep_rad about
    angle_mid_rad; as for the fundamental, ∫ û(hθ) dθ / Δθ = sinc(h Δθ/2) û(h θ_mid).
    """
    c = s = 0.0
    for h, coef, alpha in terms:
        x = h * half_sweep_rad
        sinc = math.sin(x) / x if abs(x) > 1e-8 else 1.0 - x * x / 6.0
        arg = h * angle_mid_rad + alpha
        c += coef * sinc * math.cos(arg)
        s += coef * sinc * math.sin(arg)
    return w2_dt * c, w2_dt * s


class HarmonicJitter:
    """The force and torque harmonic terms of one wheel and their impulse over an interval."""

    def __init__(self, params: HarmonicParams) -> None:
        self.configure(params)
        self.clear()

    def configure(self, params: HarmonicParams) -> None:
        """Take new terms between steps; the impulse gathered so far is kept."""
        self._force = _terms(params.force_numbers, params.force_coefficients,
                             params.force_phases)
        self._torque = _terms(params.torque_numbers, params.torque_coefficients,
                              params.torque_phases)

    @property
    def active(self) -> bool:
        """Whether any term has a non-zero coefficient."""
        return bool(self._force or self._torque)

    def clear(self) -> None:
        """Forget the impulse gathered (start of an interval, reset)."""
        self._impulse = [0.0, 0.0, 0.0, 0.0]

    def add_step(self, w2_dt: float, angle_mid_rad: float, half_sweep_rad: float) -> None:
        """Gather one step's impulse (see `step_sum`)."""
        if w2_dt == 0.0:
            return
        fc, fs = step_sum(self._force, w2_dt, angle_mid_rad, half_sweep_rad)
        tc, ts = step_sum(self._torque, w2_dt, angle_mid_rad, half_sweep_rad)
        imp = self._impulse
        imp[0] += fc
        imp[1] += fs
        imp[2] += tc
        imp[3] += ts

    def take_impulse(self) -> tuple[float, float, float, float]:
        """(force e1, e2 in N·s; torque e1, e2 in N·m·s) gathered since the last take; clears."""
        out = tuple(self._impulse)
        self.clear()
        return out  # type: ignore[return-value]

    def momentum(self, speed_rad_s: float, angle_rad: float
                 ) -> tuple[float, float, float, float]:
        """Plane terms whose torque (with r × F) is the terms' off-axis momentum, N·m·s:
        Σ C (ω/h) û(h θ + α + π/2), minus whose rate at constant ω is `now` (full coupling)."""
        def terms(ts: Terms) -> tuple[float, float]:
            c = s = 0.0
            for h, coef, alpha in ts:
                if h == 0.0:  # a fixed direction: no internal form (left out under full)
                    continue
                arg = h * angle_rad + alpha + 0.5 * math.pi
                c += coef / h * math.cos(arg)
                s += coef / h * math.sin(arg)
            return speed_rad_s * c, speed_rad_s * s
        return (*terms(self._force), *terms(self._torque))

    def now(self, speed_rad_s: float, angle_rad: float) -> tuple[float, float, float, float]:
        """(force e1, e2 in N; torque e1, e2 in N·m) at this speed and unwrapped angle."""
        return (*plane_sum(self._force, speed_rad_s, angle_rad),
                *plane_sum(self._torque, speed_rad_s, angle_rad))
