"""Balances and limits over random wheels and command sequences (a seeded, bounded search)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest
from model_helpers import random_case

from rw_ros.model import Wheel, config_from_flat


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
