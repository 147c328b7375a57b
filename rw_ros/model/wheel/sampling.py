"""Whether the physics rate resolves the motor's angle-dependent torques (ripple and cogging).

Ripple and cogging act at `N |ω| / 2π` Hz. The core applies each step the mean of these torques
over the angle the step sweeps, so they never alias into a steady torque; but the rotor's
response to them is only followed when the physics rate samples them, `N |ω| / 2π` below
`physics_rate / 2`. The highest speed comes from the configured limits: `wheel.max_speed`, or
the speed at which the back-EMF limit leaves no motoring torque, `V_bus / K_e`.
"""

from __future__ import annotations

import math

from rw_ros.model.wheel.parameters import WheelConfig


def top_speed_rad_s(config: WheelConfig) -> float:
    """The highest wheel speed the configured limits allow, rad/s (inf if none bounds it)."""
    m = config.motor
    top = config.wheel.max_speed if config.wheel.max_speed > 0.0 else math.inf
    if m.back_emf_constant > 0.0:
        top = min(top, m.bus_voltage / m.back_emf_constant)
    return top


def required_physics_rate_hz(config: WheelConfig) -> float:
    """Physics rate that samples ripple and cogging at the top speed, Hz (0 if they are off)."""
    m = config.motor
    harmonics = [n for n, amp in ((m.ripple_harmonic, m.ripple), (m.cogging_harmonic, m.cogging))
                 if amp > 0.0]
    if config.model != 'proposed' or not harmonics:
        return 0.0
    return 2.0 * max(harmonics) * top_speed_rad_s(config) / (2.0 * math.pi)


def sampling_warning(config: WheelConfig) -> str | None:
    """Why the physics rate under-samples ripple or cogging at the configured limits, or None."""
    need = required_physics_rate_hz(config)
    if need <= config.physics_rate or not math.isfinite(need):
        return None
    m = config.motor
    top = top_speed_rad_s(config)
    names = ' and '.join(f'{name} ({n:g}/rev)' for name, n, amp in (
        ('motor.ripple', m.ripple_harmonic, m.ripple),
        ('motor.cogging', m.cogging_harmonic, m.cogging)) if amp > 0.0)
    n_top = max(n for n, amp in ((m.ripple_harmonic, m.ripple), (m.cogging_harmonic, m.cogging))
                if amp > 0.0)
    limit = ('wheel.max_speed' if config.wheel.max_speed > 0.0
             and top == config.wheel.max_speed else 'motor.bus_voltage / motor.back_emf_constant')
    return (f'physics_rate = {config.physics_rate!r} Hz under-samples {names} above '
            f'{math.pi * config.physics_rate / n_top:.4g} rad/s; '
            f'the wheel can reach {top:.4g} rad/s ({limit}), where they act at '
            f'{need / 2.0:.4g} Hz: their mean over each step is applied (no aliasing), but the '
            f'rotor\'s response to them needs physics_rate >= {need:.4g} Hz')
