"""Bearing friction (doc/model.md §3): viscous, Coulomb and Stribeck terms, with true stiction.

These are the only friction formulas of the core. The wheel's closed-form segments use
`sliding_friction_nm` frozen over a segment only outside `stribeck_band_rad_s`, where the
Stribeck term is below rounding; inside the band the step integrates them numerically.
"""

from __future__ import annotations

import math

# Beyond the band the Stribeck term is below this fraction of the breakaway torque.
STRIBECK_NEGLIGIBLE = 1e-17


def sliding_friction_nm(abs_speed_rad_s: float, coulomb_nm: float, breakaway_nm: float,
                        stribeck_speed_rad_s: float) -> float:
    """Coulomb plus Stribeck part of friction at |ω| > 0, N·m, as a magnitude (no viscous)."""
    ds = breakaway_nm - coulomb_nm
    if ds == 0.0:
        return coulomb_nm
    x = abs_speed_rad_s / stribeck_speed_rad_s
    return coulomb_nm + ds * math.exp(-x * x)


def slip_friction_nm(speed_rad_s: float, coulomb_nm: float, viscous_nms: float,
                     breakaway_nm: float, stribeck_speed_rad_s: float) -> float:
    """Friction torque opposing a moving wheel (speed ≠ 0), N·m, signed like the speed."""
    s = 1.0 if speed_rad_s > 0.0 else -1.0
    return viscous_nms * speed_rad_s + s * sliding_friction_nm(
        abs(speed_rad_s), coulomb_nm, breakaway_nm, stribeck_speed_rad_s)


def stick_friction_nm(drive_torque_nm: float, breakaway_nm: float) -> float:
    """Friction torque of a wheel at rest under a drive torque, N·m (equal to it, to breakaway)."""
    return max(-breakaway_nm, min(breakaway_nm, drive_torque_nm))


def stribeck_band_rad_s(coulomb_nm: float, breakaway_nm: float,
                        stribeck_speed_rad_s: float) -> float:
    """Speed below which the Stribeck term is not negligible, rad/s (0 when static = coulomb)."""
    ds = breakaway_nm - coulomb_nm
    if ds <= 0.0:
        return 0.0
    return stribeck_speed_rad_s * math.sqrt(math.log(ds / (STRIBECK_NEGLIGIBLE * breakaway_nm)))


def degraded_friction(coulomb_nm: float, viscous_nms: float, breakaway_nm: float,
                      factor: float) -> tuple[float, float, float]:
    """Bearing degradation: (τ_c, b, τ_s) all multiplied by one factor (N·m, N·m·s/rad, N·m)."""
    return coulomb_nm * factor, viscous_nms * factor, breakaway_nm * factor
