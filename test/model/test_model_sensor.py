"""The tachometer model and its faults against closed forms (rw_ros/model/wheel/sensor.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rw_ros.model.wheel import Wheel
from rw_ros.model.wheel.inputs import ParameterInput, apply_input
from rw_ros.model.wheel.parameters import WHEEL

I = 0.031  # noqa: E741 - inertia, kg·m²
T = 0.01  # the default telemetry period, s


def wheel(**flat: object) -> Wheel:
    """An ideal wheel (no friction) with dotted parameters given as keyword a__b for a.b."""
    return Wheel(WHEEL.from_flat({'model': 'ideal',
                                  **{k.replace('__', '.'): v for k, v in flat.items()}}))


def run(w: Wheel, cycles: int) -> list:
    """Outputs of `cycles` telemetry cycles (10 steps each)."""
    return [w.advance(10) for _ in range(cycles)]


def test_sensor_off_measures_the_truth_bit_for_bit() -> None:
    """The default: measured speed and angle are the true ones."""
    w = wheel()
    w.set_command('torque', 0.01)
    for out in run(w, 300):
        assert out.measured_speed_rad_s == out.speed_rad_s
        assert out.measured_angle_rad == out.angle_rad


@pytest.mark.parametrize('speed', [0.05, 3.0, 300.0])
def test_pulse_count_is_carried_between_samples(speed: float) -> None:
    """At constant ω: each reading is Δcount · 2π/(P T), within one pulse per period of ω, and
    the readings sum to the pulses passed: Σ ω_m T = 2π/P · floor(θ P/2π), to rounding."""
    pulses = 64.0
    w = wheel(wheel__initial_speed=speed, sensor__tachometer_pulses=pulses)
    outs = run(w, 500)
    lsb = 2.0 * math.pi / (pulses * T)
    readings = np.array([o.measured_speed_rad_s for o in outs])
    assert np.all(np.abs(readings - speed) < lsb + 1e-9)
    assert np.allclose(readings / lsb, np.round(readings / lsb), atol=1e-6)  # whole pulses
    travelled = speed * 500 * T
    assert readings.sum() * T == pytest.approx(
        2.0 * math.pi / pulses * math.floor(travelled * pulses / (2.0 * math.pi)), rel=1e-9)
    if speed * T < 2.0 * math.pi / pulses:  # slower than a pulse per period: mostly 0
        assert np.mean(readings == 0.0) > 0.5


def test_latency_delays_the_reading_by_whole_cycles() -> None:
    """sensor.latency_cycles L: the reading of cycle k is the true speed of cycle k − L."""
    w = wheel(sensor__latency_cycles=3.0)
    w.set_command('torque', I)
    outs = run(w, 50)
    for k in range(3, 50):
        assert outs[k].measured_speed_rad_s == outs[k - 3].speed_rad_s
    assert outs[1].measured_speed_rad_s == 0.0  # the initial reading until the line fills


def test_speed_noise_has_its_standard_deviation_and_leaves_the_physics_alone() -> None:
    """White noise of σ on the reading; the true speed (with torque noise on) is unchanged."""
    base = {'model': 'proposed', 'motor.torque_noise': 1e-4}
    quiet = Wheel(WHEEL.from_flat(base))
    noisy = Wheel(WHEEL.from_flat({**base, 'sensor.speed_noise': 0.2}))
    for w in (quiet, noisy):
        w.set_command('torque', 0.001)
    a, b = run(quiet, 4000), run(noisy, 4000)
    assert [o.speed_rad_s for o in a] == [o.speed_rad_s for o in b]
    err = np.array([o.measured_speed_rad_s - o.speed_rad_s for o in b])
    assert np.std(err) == pytest.approx(0.2, rel=0.05)
    assert abs(np.mean(err)) < 0.02


def test_tachometer_faults_freeze_bias_or_add_noise_while_the_truth_goes_on() -> None:
    """frozen holds the last reading; bias adds fault.tachometer_bias; noise adds white noise."""
    w = wheel()
    w.set_command('torque', I)  # ω = t
    held = run(w, 10)[-1].measured_speed_rad_s
    assert apply_input(w, ParameterInput.of({'fault.tachometer': 'frozen'})) is None
    for out in run(w, 20):
        assert out.measured_speed_rad_s == held and out.speed_rad_s > held
        assert 'tachometer_frozen' in out.faults
    apply_input(w, ParameterInput.of({'fault.tachometer': 'bias', 'fault.tachometer_bias': 0.5}))
    for out in run(w, 5):
        assert out.measured_speed_rad_s == pytest.approx(out.speed_rad_s + 0.5, rel=1e-15)
    apply_input(w, ParameterInput.of({'fault.tachometer': 'noise', 'fault.tachometer_noise': 1.0}))
    err = [o.measured_speed_rad_s - o.speed_rad_s for o in run(w, 2000)]
    assert np.std(err) == pytest.approx(1.0, rel=0.08)
    apply_input(w, ParameterInput.of({'fault.tachometer': 'none'}))
    out = w.advance(10)
    assert out.measured_speed_rad_s == out.speed_rad_s and out.faults == ()


def test_command_resolution_rounds_the_applied_command() -> None:
    """motor.command_resolution q: the drive applies round(command / q) · q."""
    w = wheel(motor__command_resolution=0.005)
    result = w.set_command('torque', 0.0123)
    assert result.applied == pytest.approx(0.010, abs=1e-15)
    out = w.advance(100)
    assert out.speed_rad_s == pytest.approx(0.010 * 0.1 / I, rel=1e-12)
    assert out.command == pytest.approx(0.010, abs=1e-15)


def test_a_fractional_latency_is_refused() -> None:
    """Latency is whole cycles: 1.5 is refused naming the parameter."""
    with pytest.raises(ValueError, match='sensor.latency_cycles'):
        WHEEL.from_flat({'sensor.latency_cycles': 1.5})
