"""Injected faults (fault.*) against their closed forms, and their refusals (issue 11)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rw_ros.model.wheel import Wheel
from rw_ros.model.wheel.inputs import ClearFaultsInput, ParameterInput, apply_input
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig
from rw_ros.params.errors import ParameterError

I = 0.031  # noqa: E741 - the seed wheel's inertia, kg·m²
TC, B = 0.002, 1e-4  # Coulomb N·m, viscous N·m·s/rad
AXIS = np.array([0.0, 0.0, 1.0])


def config(model: str = 'near_ideal', **flat: object) -> WheelConfig:
    """A wheel of `model` with the seed friction and the given flat parameters."""
    values: dict[str, object] = {'model': model, 'friction.coulomb': TC, 'friction.viscous': B}
    values.update(flat)
    return WHEEL.from_flat(values)


def set_params(wheel: Wheel, **changes: object) -> None:
    """Apply run-time changes through the core's input (names with '__' for '.')."""
    refusal = apply_input(wheel, ParameterInput.of(
        {k.replace('__', '.'): v for k, v in changes.items()}))
    assert refusal is None, refusal


# ---------------------------------------------------------------------------------- bearing
@pytest.mark.parametrize('factor', [0.5, 3.0])
def test_bearing_degradation_spin_down_follows_the_scaled_closed_form(factor: float) -> None:
    """τ_c and b scaled by f: ω(t) = (ω0 + τ_c/b) e^(−f b t/I) − τ_c/b, stopping at
    t* = (I/(f b)) ln(1 + b ω0/τ_c) (doc/model.md §6.3 with the degraded bearing)."""
    w0 = 50.0
    wheel = Wheel(config(**{'wheel.initial_speed': w0, 'fault.friction_factor': factor}))
    for t in (1.0, 10.0, 60.0):
        while wheel.time_s < t - 1e-12:
            out = wheel.advance(100)
        expected = (w0 + TC / B) * math.exp(-factor * B * t / I) - TC / B
        assert out.speed_rad_s == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert 'bearing_degradation' in out.faults
    t_stop = (I / (factor * B)) * math.log1p(B * w0 / TC)
    while wheel.time_s < t_stop + 0.01:
        out = wheel.advance(10)
    assert out.speed_rad_s == 0.0


def test_bearing_degradation_scales_breakaway() -> None:
    """At rest, static friction f·τ_s holds a torque just below it and yields just above."""
    f, ts = 2.0, 0.003
    for tau, moves in ((0.999 * f * ts, False), (1.001 * f * ts, True)):
        wheel = Wheel(config(**{'friction.static': ts, 'fault.friction_factor': f}))
        wheel.set_command('torque', tau)
        out = wheel.advance(100)
        assert (out.speed_rad_s > 0.0) is moves


# ---------------------------------------------------------------------------------- seized
@pytest.mark.parametrize('model', ['ideal', 'near_ideal', 'proposed'])
def test_seized_rotor_stops_in_one_step_and_balances_momentum(model: str) -> None:
    """Seizing at ω0: ω = 0 after the first step; over that interval reaction·T = −ΔH = I ω0 â
    (the body takes the wheel's momentum once); then no exchange torque under any command."""
    w0 = 80.0
    c = config(model, **{'wheel.initial_speed': w0})
    wheel = Wheel(c)
    wheel.set_command('torque', 0.01)
    before = wheel.advance(10)
    h_before = before.momentum_body
    set_params(wheel, fault__seized=True)
    energy_before = before.kinetic_energy_j + before.friction_work_j - before.motor_work_j
    first = wheel.advance(1)
    assert first.speed_rad_s == 0.0
    assert 'seized' in first.faults
    period = 1.0 / c.physics_rate
    np.testing.assert_allclose(first.reaction_torque_body * period, h_before, rtol=1e-15)
    np.testing.assert_allclose(first.wrench_torque_body * period, h_before, rtol=1e-15)
    # the bearing absorbs the kinetic energy: the energy balance still closes
    energy_after = first.kinetic_energy_j + first.friction_work_j - first.motor_work_j
    assert energy_after == pytest.approx(energy_before, rel=1e-12)
    later = wheel.advance(100)
    assert later.speed_rad_s == 0.0 and later.motor_torque_nm == 0.0
    np.testing.assert_array_equal(later.reaction_torque_body, np.zeros(3))
    np.testing.assert_array_equal(later.wrench_torque_body, np.zeros(3))
    set_params(wheel, fault__seized=False)  # freed: the command in force acts again
    freed = wheel.advance(100)
    assert freed.speed_rad_s > 0.0 and 'seized' not in freed.faults


# ---------------------------------------------------------------------------------- derating
def emf_settling_speed(kt: float, ke: float, r: float, v: float) -> float:
    """doc/model.md §6.6: ω* = (K_t V/R − τ_c) / (K_t K_e/R + b), rad/s."""
    return (kt * v / r - TC) / (kt * ke / r + B)


MOTOR = {'motor.torque_constant': 0.2, 'motor.back_emf_constant': 0.2, 'motor.resistance': 1.0}


def test_derating_scales_the_delivered_torque() -> None:
    """Torque mode, no friction: the drive converts with nominal K_t, the winding delivers f·τ:
    ω(t) = f τ t / I."""
    f, tau = 0.6, 0.02
    wheel = Wheel(WHEEL.from_flat({'fault.torque_constant_factor': f}))
    wheel.set_command('torque', tau)
    out = wheel.advance(2000)
    assert out.speed_rad_s == pytest.approx(f * tau * 2.0 / I, rel=1e-12)
    assert out.motor_torque_nm == pytest.approx(f * tau, rel=1e-12)
    assert 'motor_derating' in out.faults


def test_derating_moves_the_emf_limit_by_kt_and_ke() -> None:
    """A current command the bridge cannot drive settles at ω* with K_t and K_e both scaled."""
    f = 0.5
    wheel = Wheel(config('proposed', **MOTOR, **{'fault.torque_constant_factor': f}))
    wheel.set_command('current', 50.0)
    out = wheel.advance(60_000)
    expected = emf_settling_speed(f * 0.2, f * 0.2, 1.0, 28.0)
    assert out.speed_rad_s == pytest.approx(expected, rel=1e-7)
    assert 'emf' in out.limits


# ---------------------------------------------------------------------------------- undervoltage
def test_bus_undervoltage_takes_precedence_and_the_emf_limit_bites() -> None:
    """fault.bus_voltage forces the bus over messages; cleared, the last message is in force."""
    wheel = Wheel(config('proposed', **MOTOR))
    wheel.set_bus_voltage(30.0)
    set_params(wheel, fault__bus_voltage=12.0)
    assert wheel.set_bus_voltage(31.0)  # accepted, but the fault is in force
    assert wheel.bus_voltage_v == 12.0
    wheel.set_command('current', 50.0)
    out = wheel.advance(60_000)
    assert out.bus_voltage_v == 12.0 and 'bus_undervoltage' in out.faults
    assert out.speed_rad_s == pytest.approx(emf_settling_speed(0.2, 0.2, 1.0, 12.0), rel=1e-7)
    set_params(wheel, fault__bus_voltage=-1.0)
    assert wheel.bus_voltage_v == 31.0
    assert 'bus_undervoltage' not in wheel.advance(1).faults


# ---------------------------------------------------------------------------------- command loss
def test_command_loss_ignores_commands_and_the_timeout_acts() -> None:
    """Commands under fault.command_loss are lost (not applied, not counted); the timeout since
    the last command received then idles the wheel."""
    wheel = Wheel(config('ideal', command_timeout=0.5))
    wheel.set_command('torque', 0.01)
    wheel.advance(100)
    set_params(wheel, fault__command_loss=True)
    for _ in range(4):  # a ground station keeps commanding every 0.1 s
        result = wheel.set_command('torque', 0.05)
        assert not result.accepted and result.lost
        out = wheel.advance(100)
    assert out.mode == 'torque' and out.command == 0.01  # only the first command acted
    assert out.rejected_commands == 0
    assert 'command_loss' in out.faults
    out = wheel.advance(100)  # 0.5 s since the last command that arrived
    assert out.mode == 'idle' and 'command_timeout' in out.faults
    w = out.speed_rad_s
    assert w == pytest.approx(0.01 * 0.5 / I, rel=1e-12)  # ideal: no friction, coasts at w
    set_params(wheel, fault__command_loss=False)
    assert wheel.set_command('torque', 0.0).accepted


# ---------------------------------------------------------------------------------- latch
def test_overspeed_latch_trips_to_idle_until_cleared() -> None:
    """Above the latch speed the drive goes idle at once and refuses commands (counted) until
    clear_faults; the trip is in the step where the speed first exceeds the latch."""
    wheel = Wheel(config('ideal', **{'fault.overspeed_latch_speed': 5.0}))
    wheel.set_command('torque', I)  # ω = t rad/s
    out = wheel.advance(6000)
    h = 1.0 / wheel.config.physics_rate
    assert out.mode == 'idle' and 'overspeed_latch' in out.faults
    assert 5.0 < out.speed_rad_s <= 5.0 + h + 1e-12
    result = wheel.set_command('torque', -I)
    assert not result.accepted and 'clear_faults' in result.reason
    assert wheel.advance(10).rejected_commands == 1
    assert apply_input(wheel, ClearFaultsInput()) is None
    assert wheel.set_command('torque', -I).accepted
    out = wheel.advance(1000)
    assert 'overspeed_latch' not in out.faults and out.speed_rad_s < 5.0


def test_reset_clears_the_latch() -> None:
    """A reset (back to the initial state) also clears the latch."""
    wheel = Wheel(config('ideal', **{'fault.overspeed_latch_speed': 1.0}))
    wheel.set_command('torque', I)
    wheel.advance(2000)
    assert wheel.latched
    wheel.reset()
    assert not wheel.latched and wheel.set_command('torque', I).accepted


def test_each_active_fault_is_named() -> None:
    """Every fault set is listed in the outputs' faults, and none when all are healthy."""
    wheel = Wheel(config('proposed'))
    assert wheel.advance(1).faults == ()
    set_params(wheel, fault__friction_factor=2.0, fault__torque_constant_factor=0.9,
               fault__bus_voltage=10.0, fault__command_loss=True, fault__seized=True)
    assert set(wheel.advance(1).faults) == {'bearing_degradation', 'motor_derating',
                                            'bus_undervoltage', 'command_loss', 'seized'}


@pytest.mark.parametrize('name, value', [
    ('fault.friction_factor', -1.0), ('fault.friction_factor', 0.0),
    ('fault.friction_factor', math.nan), ('fault.friction_factor', math.inf),
    ('fault.torque_constant_factor', 1.5), ('fault.torque_constant_factor', 0.0),
    ('fault.overspeed_latch_speed', -1.0), ('fault.seized', 1.0), ('fault.bus_voltage', True),
])
def test_bad_fault_values_are_refused_in_one_line(name: str, value: object) -> None:
    """Negative, zero or non-finite factors, a negative latch speed, wrong types: refused with
    a one-line message naming the parameter; the wheel keeps its config."""
    wheel = Wheel(WheelConfig())
    with pytest.raises(ParameterError) as info:
        WHEEL.replace(wheel.config, {name: value})
    assert name in str(info.value) and '\n' not in str(info.value)
    refusal = apply_input(wheel, ParameterInput.of({name: value}))
    assert refusal is not None and name in refusal.reason
    assert wheel.config == WheelConfig()
