"""Balances and limits over random wheels and command sequences (a seeded, bounded search)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from rw_ros.model import Wheel, config_from_flat

CHOICES = {
    'physics_rate': [100.0, 1000.0, 10000.0], 'wheel.inertia': [2e-5, 1e-3, 0.031],
    'friction.coulomb': [0.0, 0.002, 0.01], 'friction.viscous': [0.0, 1e-6, 1e-4],
    'friction.stribeck_speed': [0.05, 1.0], 'wheel.max_speed': [0.0, 50.0, 600.0],
    'wheel.max_torque': [0.0, 0.05], 'motor.max_current': [0.0, 1.0],
    'motor.bus_voltage': [5.0, 28.0], 'motor.resistance': [0.5, 2.0],
    'motor.driver_time_constant': [0.0, 0.002], 'motor.speed_limit': [0.0, 300.0],
    'motor.speed_limit_gain': [0.0, 5.0], 'motor.ripple': [0.0, 0.05],
    'motor.cogging': [0.0, 1e-3], 'motor.torque_noise': [0.0, 1e-4],
}


def random_case(rng: random.Random) -> tuple[dict, list[tuple[str, float, int]]]:
    """A random valid config and a command sequence of (mode, value, cycles)."""
    cfg = {k: rng.choice(v) for k, v in CHOICES.items()}
    cfg['model'] = rng.choice(['ideal', 'near_ideal', 'proposed'])
    cfg['friction.static'] = cfg['friction.coulomb'] * rng.choice([1.0, 1.5, 3.0])
    cfg.update({'publish_rate': 100.0, 'imbalance.static': 1e-5, 'imbalance.dynamic': 1e-6})
    modes = ['idle', 'torque'] + (['current', 'speed'] if cfg['model'] == 'proposed' else [])
    scale = {'idle': 0.0, 'torque': 0.1, 'current': 3.0, 'speed': 400.0}
    commands = []
    for _ in range(12):
        mode = rng.choice(modes)
        commands.append((mode, rng.uniform(-1.0, 1.0) * scale[mode], rng.randint(1, 40)))
    return cfg, commands


@pytest.mark.parametrize('seed', range(40))
def test_balances_and_limits_hold(seed: int) -> None:
    """Σ τ_z Δt = −ΔH, ∫τ_m ω = ΔE + ∫τ_f ω, |ω| ≤ max_speed and a finite state, always."""
    cfg, commands = random_case(random.Random(seed))
    config = config_from_flat(cfg)
    wheel = Wheel(config)
    first = wheel.initial_output()
    impulse = np.zeros(3)
    out = first
    for mode, value, cycles in commands:
        wheel.set_command(mode, value)
        for _ in range(cycles):
            out = wheel.advance(config.steps_per_publish)
            impulse += out.reaction_torque_body * 0.01
            assert all(math.isfinite(x) for x in (out.speed_rad_s, out.angle_rad,
                                                   out.current_a, out.motor_torque_nm))
            if config.wheel.max_speed:
                assert abs(out.speed_rad_s) <= config.wheel.max_speed
    h_scale = config.wheel.inertia * max(1.0, abs(out.speed_rad_s), abs(first.speed_rad_s))
    np.testing.assert_allclose(impulse, -(out.momentum_body - first.momentum_body), rtol=0,
                               atol=1e-12 * h_scale)
    e_kin = out.kinetic_energy_j - first.kinetic_energy_j
    scale = abs(out.motor_work_j) + abs(out.friction_work_j) + abs(e_kin) + 1e-15
    assert out.motor_work_j == pytest.approx(e_kin + out.friction_work_j, abs=1e-9 * scale)


@pytest.mark.parametrize('seed', range(20))
def test_balances_hold_on_an_accelerating_body(seed: int) -> None:
    """With a held body acceleration α: ∫τ_m ω = ΔE + ∫τ_f ω + I α Δθ, limits, momentum."""
    rng = random.Random(1000 + seed)
    cfg, commands = random_case(rng)
    config = config_from_flat(cfg)
    wheel = Wheel(config)
    accel = [rng.uniform(-5.0, 5.0) for _ in range(3)]
    assert wheel.set_body_acceleration(accel)
    alpha = float(np.dot(accel, np.asarray(config.wheel.axis) / np.linalg.norm(config.wheel.axis)))
    first = wheel.initial_output()
    th0 = wheel.angle_unwrapped_rad
    impulse = np.zeros(3)
    out = first
    for mode, value, cycles in commands:
        wheel.set_command(mode, value)
        for _ in range(cycles):
            out = wheel.advance(config.steps_per_publish)
            impulse += out.reaction_torque_body * 0.01
            assert math.isfinite(out.speed_rad_s)
            if config.wheel.max_speed:
                assert abs(out.speed_rad_s) <= config.wheel.max_speed
    h_scale = config.wheel.inertia * max(1.0, abs(out.speed_rad_s), abs(first.speed_rad_s))
    np.testing.assert_allclose(impulse, -(out.momentum_body - first.momentum_body), rtol=0,
                               atol=1e-12 * h_scale)
    coupling = config.wheel.inertia * alpha * (wheel.angle_unwrapped_rad - th0)
    e_kin = out.kinetic_energy_j - first.kinetic_energy_j
    scale = (abs(out.motor_work_j) + abs(out.friction_work_j) + abs(e_kin) + abs(coupling)
             + 1e-15)
    assert out.motor_work_j == pytest.approx(e_kin + out.friction_work_j + coupling,
                                             abs=1e-9 * scale)
