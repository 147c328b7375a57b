"""Bearing friction (MODEL.md §3): viscous, Coulomb and Stribeck terms, with true stiction.

The wheel integrator (`rw_ros.model.wheel`) inlines these formulas in its hot loop and splits
steps at zero speed; these functions are the reference form, used at the output instants and by
the tests.
"""

from __future__ import annotations

import math


def slip_friction_nm(speed_rad_s: float, coulomb_nm: float, viscous_nms: float,
                     breakaway_nm: float, stribeck_speed_rad_s: float) -> float:
    """Friction torque opposing a moving wheel (speed ≠ 0), N·m, signed like the speed."""
    s = 1.0 if speed_rad_s > 0.0 else -1.0
    x = speed_rad_s / stribeck_speed_rad_s
    return viscous_nms * speed_rad_s + s * (
        coulomb_nm + (breakaway_nm - coulomb_nm) * math.exp(-x * x))


def stick_friction_nm(drive_torque_nm: float, breakaway_nm: float) -> float:
    """Friction torque of a wheel at rest under a drive torque, N·m (equal to it, to breakaway)."""
    return max(-breakaway_nm, min(breakaway_nm, drive_torque_nm))
