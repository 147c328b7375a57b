"""The proposed model's current-mode drive (doc/model.md §4), as functions of speed for the rotor.

Per physics step the drive's electronics act once: the command (torque, current or the PI speed
loop) becomes a command current `i_c`, held over the step. Everything after it is continuous in
the step: the overspeed limiter, the current limit and the back-EMF limit make the current
piecewise affine in |ω| (`current_piece`, exact in the closed-form segments; `limited_current`,
the same rule at one speed, for the numerical segments), and the driver lag makes the current an
exponential towards that target. Ripple and cogging are angle-dependent: `swept_mean_sin` gives
their mean over the angle a step sweeps, so that over a revolution they average to zero at any
physics rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

# Limit flags, as bits, OR-ed over an interval.
L_CURRENT, L_EMF, L_TORQUE, L_SPEED = 1, 2, 4, 8

_INF = math.inf


def swept_mean_sin(harmonic: float, angle_rad: float, swept_rad: float) -> float:
    """Mean of sin(N θ) over θ in [angle, angle + swept] (rad): sin(N θ_mid) sinc(N Δθ / 2)."""
    half = 0.5 * harmonic * swept_rad
    mid = harmonic * angle_rad + half
    if abs(half) < 1e-4:
        return math.sin(mid) * (1.0 - half * half / 6.0)
    return math.sin(mid) * math.sin(half) / half


def angle_drive(kt: float, angle_terms: tuple[float, float, float, float], th0: float,
                swept: float) -> tuple[float, float]:
    """(K_t with ripple N·m/A, cogging N·m): their means over `swept` rad from `th0` rad, from the
    nominal K_t and (ripple, its harmonic, cogging N·m, its harmonic)."""
    ripple, ripple_n, cogging, cogging_n = angle_terms
    kt_now = kt * (1.0 + ripple * swept_mean_sin(ripple_n, th0, swept)) if ripple else kt
    return kt_now, cogging * swept_mean_sin(cogging_n, th0, swept) if cogging else 0.0


SWEEP_ITERATIONS = 16


def consistent_sweep(step_sweep: Callable[[float], float], guess_rad: float,
                     active: bool = True) -> float:
    """The swept angle x (rad) with step_sweep(x) = x; the last call made is for the x returned.

    `step_sweep(x)` solves the step with the angle-dependent terms averaged over x rad and
    returns the angle it then sweeps. Held at their mean over the angle actually swept, cogging
    and a constant current's ripple do work equal to their potential's change over the step,
    so they add no energy at any rate (the predicted sweep does: not conservative near the
    Nyquist speed). Secant steps from the prediction; the map's slope is about h² N τ / (4 I),
    far below 1 but on a tiny rotor at a coarse rate. Without `active` terms: one call.
    """
    x0, d0 = guess_rad, step_sweep(guess_rad)
    g0 = d0 - x0
    if not active or abs(g0) <= 1e-15 * abs(x0) + 1e-300:
        return x0
    x1 = d0
    g1 = step_sweep(x1) - x1
    for _ in range(SWEEP_ITERATIONS):
        if abs(g1) <= 1e-15 * abs(x1) + 1e-300:
            break
        x2 = x1 - g1 * (x1 - x0) / (g1 - g0) if g1 != g0 else x1 + g1
        if not math.isfinite(x2):
            x2 = x1 + g1
        x0, g0, x1 = x1, g1, x2
        g1 = step_sweep(x1) - x1
    return x1  # (not converged only across a stiction jump: the last solution stands)


class Limits(NamedTuple):
    """The drive's limits in force: current limit (inf if off), bus, EMF, limiter."""

    max_current_a: float  # inf when disabled
    bus_voltage_v: float
    back_emf_vs: float
    resistance_ohm: float
    limiter_speed_rad_s: float  # inf when the overspeed limiter is off
    limiter_gain_as: float


class Piece(NamedTuple):
    """The drive current j = j0 + j1 |ω| (signed along the motion) for inner < |ω| < outer."""

    j0: float
    j1: float
    inner: float
    outer: float
    flags: int


_IDLE = Piece(0.0, 0.0, -_INF, _INF, 0)


def _choose(p: Piece, q: Piece, aw: float, outward: bool, take_max: bool) -> Piece:
    """max (or min) of two affine pieces at |ω| = aw, narrowed to where the choice holds."""
    vp = p.j0 + p.j1 * aw
    vq = q.j0 + q.j1 * aw
    if vp == vq:  # a tie: the one that wins in the direction of motion (the first if parallel)
        if p.j1 == q.j1:
            first = True
        else:
            first = (p.j1 > q.j1) == (outward == take_max)
    else:
        first = (vp > vq) == take_max
    win = p if first else q
    inner, outer = max(p.inner, q.inner), min(p.outer, q.outer)
    if p.j1 != q.j1:
        x = (q.j0 - p.j0) / (p.j1 - q.j1)
        if x > aw or (x == aw and not outward):
            outer = min(outer, x)
        else:
            inner = max(inner, x)
    return Piece(win.j0, win.j1, inner, outer, win.flags)


def _upper(aw: float, outward: bool, lim: Limits) -> Piece:
    """The motoring bound min(I_max, max(0, (V − K_e|ω|)/R)) at |ω| = aw."""
    imax, v, ke, r = lim.max_current_a, lim.bus_voltage_v, lim.back_emf_vs, lim.resistance_ohm
    if ke == 0.0:
        if v / r < imax:
            return Piece(v / r, 0.0, -_INF, _INF, L_EMF)
        return Piece(imax, 0.0, -_INF, _INF, L_CURRENT)
    a1 = (v - r * imax) / ke  # EMF bound = I_max here (−inf when I_max is off)
    a0 = v / ke  # EMF bound = 0 here
    if aw < a1 or (aw == a1 and not outward):
        return Piece(imax, 0.0, -_INF, a1, L_CURRENT)
    if aw < a0 or (aw == a0 and not outward):
        return Piece(v / r, -ke / r, a1, a0, L_EMF)
    return Piece(0.0, 0.0, a0, _INF, L_EMF)


def _lower(aw: float, outward: bool, lim: Limits) -> Piece:
    """The braking bound max(−I_max, −(V + K_e|ω|)/R) at |ω| = aw."""
    imax, v, ke, r = lim.max_current_a, lim.bus_voltage_v, lim.back_emf_vs, lim.resistance_ohm
    if ke == 0.0:
        if v / r < imax:
            return Piece(-v / r, 0.0, -_INF, _INF, L_EMF)
        return Piece(-imax, 0.0, -_INF, _INF, L_CURRENT)
    a2 = (r * imax - v) / ke  # braking EMF bound = I_max here
    if aw < a2 or (aw == a2 and not outward):
        return Piece(-v / r, -ke / r, -_INF, a2, L_EMF)
    return Piece(-imax, 0.0, a2, _INF, L_CURRENT)


def current_piece(s: float, aw: float, i_c: float, outward: bool, lim: Limits) -> Piece:
    """The lag-free drive current at |ω| = aw moving in direction s (±1), as an affine piece.

    j = min(upper, max(lower, s i_c − K_s max(0, |ω| − ω_lim))): the command after the
    overspeed limiter, clamped by the current limit and the back-EMF limit. At a boundary,
    `outward` picks the piece the wheel is moving into.
    """
    if i_c == 0.0 and lim.limiter_speed_rad_s == _INF:
        return _IDLE
    wl, ks = lim.limiter_speed_rad_s, lim.limiter_gain_as
    if aw > wl or (aw == wl and outward):
        cmd = Piece(s * i_c + ks * wl, -ks, wl, _INF, L_SPEED)
    else:
        cmd = Piece(s * i_c, 0.0, -_INF, wl, 0)
    clipped = _choose(cmd, _lower(aw, outward, lim), aw, outward, True)
    out = _choose(clipped, _upper(aw, outward, lim), aw, outward, False)
    return out._replace(flags=out.flags | cmd.flags)


def limited_current(s: float, aw: float, j_state: float, lim: Limits) -> tuple[float, int]:
    """Clamp a signed driver current j (along s) by the current and back-EMF limits at aw."""
    imax, v, ke, r = lim.max_current_a, lim.bus_voltage_v, lim.back_emf_vs, lim.resistance_ohm
    hi = min(imax, max(0.0, (v - ke * aw) / r))
    lo = max(-imax, -(v + ke * aw) / r)
    if j_state > hi:
        return hi, (L_CURRENT if hi == imax else L_EMF)
    if j_state < lo:
        return lo, (L_CURRENT if lo == -imax else L_EMF)
    return j_state, 0


def limiter_command(s: float, aw: float, i_c: float, lim: Limits) -> float:
    """The command current after the overspeed limiter, signed along s, A."""
    wl = lim.limiter_speed_rad_s
    return s * i_c - (lim.limiter_gain_as * (aw - wl) if aw > wl else 0.0)


def speed_loop_current(error_rad_s: float, integral_rad: float, h_s: float, kp: float,
                       ki: float, limit_a: float) -> tuple[float, float]:
    """One step of the PI speed loop with conditional integration: (current A, new integral)."""
    trial = kp * error_rad_s + ki * (integral_rad + error_rad_s * h_s)
    if abs(trial) < limit_a or trial * error_rad_s < 0.0:
        integral_rad += error_rad_s * h_s
    if ki > 0.0 and math.isfinite(limit_a):
        bound = limit_a / ki
        integral_rad = max(-bound, min(bound, integral_rad))
    out = kp * error_rad_s + ki * integral_rad
    return (max(-limit_a, min(limit_a, out)) if math.isfinite(limit_a) else out), integral_rad


def derated_constants(torque_constant: float, back_emf_constant: float,
                      factor: float) -> tuple[float, float]:
    """Motor derating: (K_t N·m/A, K_e V·s/rad) of the winding, both multiplied by one factor.

    The drive's electronics still convert a torque command with the nominal K_t, so a derated
    motor delivers `factor` times the commanded torque, and its back-EMF falls with it.
    """
    return torque_constant * factor, back_emf_constant * factor


def bus_in_force(bus_voltage_v: float, forced_bus_voltage_v: float) -> float:
    """The bus voltage the drive sees, V: a bus-undervoltage fault (≥ 0) takes precedence."""
    return forced_bus_voltage_v if forced_bus_voltage_v >= 0.0 else bus_voltage_v


def quantised_command(value: float, resolution: float, limit: float = 0.0) -> float:
    """A command rounded to a multiple of one LSB (0.0: exact), kept within a limit (> 0)."""
    if resolution <= 0.0:
        return value
    q = round(value / resolution) * resolution
    if limit > 0.0 and abs(q) > limit:
        q -= math.copysign(resolution, q)
    return q
