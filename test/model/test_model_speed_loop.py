"""Speed-mode PI loop: the core's steps follow the linear map whose radius decides stability."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from model_helpers import make

from rw_ros.model.wheel.speed_loop import speed_loop_map, speed_loop_radius, speed_loop_warning

# (inertia kg·m², physics rate Hz, viscous N·m·s/rad, driver time constant s, steps, stable)
CASES = [
    (0.031, 1000.0, 0.0, 0.0, 3000, True),       # the seed wheel with the default gains
    (0.0077, 100.0, 2e-4, 0.005, 400, True),     # viscous friction and a driver lag
    (1e-4, 1000.0, 1e-6, 0.0, 200, False),       # a small wheel: the default gains diverge
    (2e-5, 100.0, 0.0, 0.002, 200, False),
]


@pytest.mark.parametrize(('inertia', 'rate_hz', 'viscous', 'tau_d', 'steps', 'stable'), CASES)
def test_core_steps_follow_the_linear_map(inertia: float, rate_hz: float, viscous: float,
                                          tau_d: float, steps: int, stable: bool) -> None:
    """Away from the limits, ω after k steps is (Aᵏ x₀)[0] to rounding; growth is ρᵏ."""
    w0 = 1e-6  # rad/s; the run ends before |ω| reaches 0.5 rad/s, so no limit binds
    w = make('proposed', rate_hz, wheel__inertia=inertia, wheel__initial_speed=w0,
             friction__viscous=viscous, motor__driver_time_constant=tau_d)
    w.set_command('speed', 0.0)
    a = speed_loop_map(w.config)
    x = np.array([w0, 0.0, 0.0])
    scale = w0
    i_scale = 0.0
    for _ in range(steps):
        if abs(x[0]) > 0.5:
            break
        o = w.advance(1)
        x = a @ x
        scale, i_scale = max(scale, abs(x[0])), max(i_scale, abs(x[2]))
        assert o.speed_rad_s == pytest.approx(x[0], rel=0, abs=1e-10 * scale)
        assert o.current_a == pytest.approx(x[2], rel=0, abs=1e-10 * i_scale)
        assert not o.limits
    rho = speed_loop_radius(w.config)
    assert (rho < 1.0) == stable
    if stable:
        assert abs(x[0]) < 0.2 * w0
        assert speed_loop_warning(w.config) is None
    else:
        assert abs(x[0]) > 10.0 * w0
        message = speed_loop_warning(w.config)
        assert message is not None
        for name in ('speed_control.kp', 'speed_control.ki', 'wheel.inertia', 'physics_rate'):
            assert name in message


def test_gains_scaled_with_the_inertia_are_stable_again() -> None:
    """Scaling kp and ki with I keeps the loop's bandwidth, so the small wheel is stable."""
    big = make('proposed', 1000.0).config
    small = dataclasses.replace(big, wheel=dataclasses.replace(big.wheel, inertia=1e-4))
    assert speed_loop_radius(small) > 1.0
    ratio = 1e-4 / big.wheel.inertia
    scaled = dataclasses.replace(small, speed_control=dataclasses.replace(
        big.speed_control, kp=big.speed_control.kp * ratio, ki=big.speed_control.ki * ratio))
    assert speed_loop_radius(scaled) == pytest.approx(speed_loop_radius(big), rel=1e-9)


def test_no_warning_without_a_motor() -> None:
    """Only the proposed model has a speed loop."""
    for model in ('ideal', 'near_ideal'):
        assert speed_loop_warning(make(model, 100.0, wheel__inertia=2e-5).config) is None
