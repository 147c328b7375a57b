"""Stability of the speed-mode PI loop as the core runs it: one linear map per physics step.

The core's speed loop is discrete (the PI acts once per physics step), so gains that suit a
large wheel can make a small wheel's loop diverge at a low physics rate. Away from every limit
and from zero speed (where Coulomb friction and stiction only shift or stop the motion), the core's
step is linear in (ω, ∫e dt, i):

    ∫e_{k+1} = ∫e_k + h e_k,  e_k = ω_ref − ω_k
    i_c      = kp e_k + ki ∫e_{k+1}    (the command current, held over the step)
    i_{k+1}  = d i_k + (1 − d) i_c,  d = exp(−h / τ_driver)
    ω_{k+1}  = a ω_k + g i_c + g_e (i_k − i_c),  a = exp(−b h / I),  g = K_t φ1(b/I, h) / I,
               g_e = K_t ∫₀ʰ e^(−b(h−u)/I) e^(−u/τ_driver) du / I   (the driver's exponential)

The loop is stable when the spectral radius of that map is below 1. Ripple, cogging and noise
are left out: they disturb the loop but do not change its stability.
"""

import math

import numpy as np

from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.model.wheel.rotor import phi1


def speed_loop_map(config: WheelConfig) -> np.ndarray:
    """The 3×3 map of (ω rad/s, ∫e rad, i A) over one physics step, set-point zero."""
    h = 1.0 / config.physics_rate
    m = config.motor
    kp, ki = config.speed_control.kp, config.speed_control.ki
    d = math.exp(-h / m.driver_time_constant) if m.driver_time_constant > 0.0 else 0.0
    b = config.friction.viscous if config.model != 'ideal' else 0.0
    inertia = config.wheel.inertia
    k = b / inertia
    a = math.exp(-k * h)
    g = m.torque_constant * phi1(k, h) / inertia
    g_e = 0.0
    if m.driver_time_constant > 0.0:
        g_e = m.torque_constant * a * phi1(1.0 / m.driver_time_constant - k, h) / inertia
    integ = np.array([-h, 1.0, 0.0])
    command = np.array([-kp, 0.0, 0.0]) + ki * integ
    current = (1.0 - d) * command + np.array([0.0, 0.0, d])
    omega = np.array([a, 0.0, 0.0]) + (g - g_e) * command + g_e * np.array([0.0, 0.0, 1.0])
    return np.vstack([omega, integ, current])


def speed_loop_radius(config: WheelConfig) -> float:
    """Spectral radius of the speed loop per physics step (dimensionless; below 1 is stable)."""
    return float(max(abs(np.linalg.eigvals(speed_loop_map(config)))))


def speed_loop_warning(config: WheelConfig) -> str | None:
    """Why speed mode would diverge with this config, or None (also None without a motor)."""
    if config.model != 'proposed':
        return None
    rho = speed_loop_radius(config)
    if rho < 1.0:
        return None
    c = config.speed_control
    return (f'speed_control.kp = {c.kp!r} A·s/rad and speed_control.ki = {c.ki!r} A/rad make '
            f'the speed loop unstable for wheel.inertia = {config.wheel.inertia!r} kg·m² at '
            f'physics_rate = {config.physics_rate!r} Hz (it grows by {rho:.3g}× per step; '
            'stable below 1): scale both gains with the inertia or raise physics_rate')
