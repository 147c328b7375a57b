"""Thermal drag (doc/model.md §3, issue 11): the bearing temperature and b(T) against closed forms.

The lumped temperature obeys C dT/dt = P − (T − T_amb)/R_th; with a constant heat input its step
response is T_amb + P R_th (1 − e^(−t/τ)), τ = C R_th. The viscous coefficient follows
b(T) = b_ref exp(k_b (1/T − 1/T_ref)) with T in kelvin; the numbers below are written out in
kelvin here so that the test does not share the code's conversion.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.model.wheel.thermal import relax, viscous_factor
from rw_ros.params.errors import ParameterError

pytestmark = pytest.mark.filterwarnings('error')

K_B = 3000.0  # K
# A bearing pinned to ambient: τ = C R_th = 1e-9 s, and T∞ − T_amb = P R_th ≤ 1e-5 K here.
PINNED = {'thermal.enable': True, 'thermal.heat_capacity': 1e-3,
          'thermal.thermal_resistance': 1e-6}



def make(flat: dict[str, Any]) -> Wheel:
    """A wheel of the given dotted parameters."""
    return Wheel(WHEEL.from_flat(flat))


def run(w: Wheel, seconds: float, steps_per_output: int = 10) -> list[Output]:
    """Outputs every `steps_per_output` physics steps for `seconds`."""
    n = round(seconds * w.config.physics_rate / steps_per_output)
    return [w.advance(steps_per_output) for _ in range(n)]


# ------------------------------------------------------------------------ b(T)
@pytest.mark.parametrize(('t_c', 't_k'), [(80.0, 353.15), (-10.0, 263.15)])
def test_viscous_drag_at_two_temperatures_follows_the_law(t_c: float, t_k: float) -> None:
    """friction = τ_c + b_ref exp(k_b (1/T − 1/T_ref)) ω on a wheel whose bearing is at T
    (T_ref = 20 °C = 293.15 K), and exactly b_ref at T_ref."""
    b_ref, tc, w0 = 2e-4, 1e-3, 50.0
    expected = tc + b_ref * math.exp(K_B * (1.0 / t_k - 1.0 / 293.15)) * w0
    for temperature, want in ((t_c, expected), (20.0, tc + b_ref * w0)):
        w = make({**PINNED, 'model': 'near_ideal', 'friction.coulomb': tc,
                  'friction.viscous': b_ref, 'wheel.initial_speed': w0,
                  'thermal.ambient_temperature_c': temperature,
                  'thermal.initial_temperature_c': temperature})
        out = w.initial_output()
        assert out.temperature_c == temperature
        assert out.friction_torque_nm == pytest.approx(want, rel=1e-14)
    assert viscous_factor(20.0, 20.0, K_B) == 1.0
    assert math.log(viscous_factor(t_c, 20.0, K_B)) == pytest.approx(
        K_B * (1.0 / t_k - 1.0 / 293.15), rel=1e-12)


def test_a_wheel_coasting_hot_decays_slower_than_cold_by_the_law() -> None:
    """Viscous coast ω0 e^(−b(T) t / I) at 80 °C and 0 °C: each on its closed form, and the
    ratio of the decay rates is exp(k_b (1/353.15 − 1/273.15)) < 1. §3: viscous drag falls as
    the lubricant warms, so the hot wheel keeps its speed longer (not the other way round)."""
    inertia, b_ref, w0 = 0.031, 1e-3, 100.0
    rates = {}
    for t_c, t_k in ((80.0, 353.15), (0.0, 273.15)):
        w = make({**PINNED, 'model': 'near_ideal', 'friction.viscous': b_ref,
                  'wheel.inertia': inertia, 'wheel.initial_speed': w0,
                  'thermal.ambient_temperature_c': t_c, 'thermal.initial_temperature_c': t_c})
        outs = run(w, 20.0, 100)
        t = np.array([o.time_s for o in outs])
        speed = np.array([o.speed_rad_s for o in outs])
        b = b_ref * math.exp(K_B * (1.0 / t_k - 1.0 / 293.15))
        np.testing.assert_allclose(speed, w0 * np.exp(-b * t / inertia), rtol=1e-6)
        rates[t_c] = -np.polyfit(t, np.log(speed), 1)[0]
    assert rates[80.0] < rates[0.0]
    assert rates[80.0] / rates[0.0] == pytest.approx(
        math.exp(K_B * (1.0 / 353.15 - 1.0 / 273.15)), rel=1e-5)


# ------------------------------------------------------------------------ the temperature ODE
def stalled(**extra: Any) -> tuple[Wheel, float]:
    """A proposed wheel held by stiction under 1.5 A into 2 Ω: heat = i² R, no friction work."""
    w = make({'model': 'proposed', 'friction.coulomb': 0.5, 'friction.static': 1.0,
              'motor.resistance': 2.0, 'thermal.enable': True, **extra})
    assert w.set_command('current', 1.5).accepted
    return w, 1.5 * 1.5 * 2.0


def held_at_max_speed(**extra: Any) -> tuple[Wheel, float]:
    """A near-ideal wheel held at wheel.max_speed: heat = (τ_c + b ω) ω, constant (k_b = 0)."""
    w = make({'model': 'near_ideal', 'friction.coulomb': 0.002, 'friction.viscous': 1e-5,
              'wheel.max_speed': 300.0, 'wheel.initial_speed': 300.0, 'thermal.enable': True,
              'thermal.viscous_activation': 0.0, **extra})
    assert w.set_command('torque', 0.05).accepted
    return w, (0.002 + 1e-5 * 300.0) * 300.0


@pytest.mark.parametrize('source', [stalled, held_at_max_speed], ids=['winding', 'friction'])
@pytest.mark.parametrize('rate', [100.0, 1000.0])
def test_step_response_to_a_constant_heat_input(source: Any, rate: float) -> None:
    """T(t) = T_amb + P R_th (1 − e^(−t/τ)) + (T0 − T_amb) e^(−t/τ), τ = C R_th, to rounding at
    any physics rate (the step is the exact exponential, not Euler); T∞ = T_amb + P R_th."""
    c, r, t_amb, t0 = 4.0, 2.5, 15.0, 30.0
    w, power = source(**{'physics_rate': rate, 'thermal.heat_capacity': c,
                         'thermal.thermal_resistance': r, 'thermal.ambient_temperature_c': t_amb,
                         'thermal.initial_temperature_c': t0})
    tau = c * r
    outs = run(w, 5.0 * tau, w.config.steps_per_publish)
    t = np.array([o.time_s for o in outs])
    temp = np.array([o.temperature_c for o in outs])
    want = t_amb + power * r * (1.0 - np.exp(-t / tau)) + (t0 - t_amb) * np.exp(-t / tau)
    np.testing.assert_allclose(temp, want, rtol=0, atol=1e-10)
    assert abs(temp[-1] - (t_amb + power * r)) < 0.01 * abs(t0 - t_amb - power * r)
    assert {o.speed_rad_s for o in outs} <= {0.0, 300.0}  # the heat input was constant indeed


def test_relax_is_the_exact_solution() -> None:
    """One long step equals many short ones (the exponential composes), and the heat lost is
    ∫ (T − T_amb)/R_th dt of that solution."""
    t_amb, power, r, tau = 10.0, 3.0, 2.0, 7.0
    one, lost_one = relax(40.0, t_amb, power, r, tau, 5.0)
    t, lost = 40.0, 0.0
    for _ in range(5000):
        t, dq = relax(t, t_amb, power, r, tau, 1e-3)
        lost += dq
    assert one == pytest.approx(t, rel=1e-13)
    assert lost_one == pytest.approx(lost, rel=1e-11)
    grid = np.linspace(0.0, 5.0, 200001)
    t_inf = t_amb + power * r
    curve = t_inf + (40.0 - t_inf) * np.exp(-grid / tau)
    assert lost_one == pytest.approx(np.trapezoid((curve - t_amb) / r, grid), rel=1e-9)


def test_energy_balance_friction_and_winding_heat_is_stored_or_lost() -> None:
    """∫ τ_f ω dt + ∫ i² R dt = C (T − T0) + ∫ (T − T_amb)/R_th dt over a spin-up and coast,
    the integrals taken from the published samples (every step), not from the model's sums."""
    c, r_th, t_amb, resistance = 3.0, 4.0, 20.0, 1.5
    w = make({'model': 'proposed', 'friction.coulomb': 0.002, 'friction.viscous': 2e-4,
              'motor.resistance': resistance, 'thermal.enable': True,
              'thermal.heat_capacity': c, 'thermal.thermal_resistance': r_th,
              'thermal.ambient_temperature_c': t_amb, 'thermal.initial_temperature_c': 35.0})
    first = w.initial_output()
    outs = [first]
    for mode, value, seconds in (('torque', 0.06, 15.0), ('idle', 0.0, 15.0)):
        w.set_command(mode, value)
        outs += run(w, seconds, 1)
    t = np.array([o.time_s for o in outs])
    temp = np.array([o.temperature_c for o in outs])
    current = np.array([o.current_a for o in outs])
    friction = outs[-1].friction_work_j - first.friction_work_j
    # the current is constant over each step here (torque mode, no lag, no limit), and idle
    # switches it off at once: the step's current is the one published at its end
    winding = float(np.sum(current[1:] ** 2) * resistance * 1e-3)
    stored = c * (temp[-1] - temp[0])
    lost = np.trapezoid((temp - t_amb) / r_th, t)
    assert friction > 1.0 and winding > 1.0  # both sources matter in this run
    assert friction + winding == pytest.approx(stored + lost, rel=1e-6)
    th = w.thermal  # and the model's own books balance to rounding
    assert th.heat_in_j == pytest.approx(friction + winding, rel=1e-6)
    assert th.heat_in_j == pytest.approx(th.heat_stored_j + th.heat_lost_j, rel=1e-12)


# ------------------------------------------------------------------------ switches and refusals
def test_off_by_default_the_bearing_stays_at_the_reference_temperature() -> None:
    """thermal.enable false: temperature = thermal.reference_temperature_c, b = friction.viscous,
    the run identical to one that never names thermal.*, however hot the ambient."""
    base = {'model': 'near_ideal', 'friction.coulomb': 0.002, 'friction.viscous': 1e-4,
            'wheel.initial_speed': 100.0}
    plain = run(make(base), 5.0)
    named = run(make({**base, 'thermal.ambient_temperature_c': 90.0,
                      'thermal.reference_temperature_c': 25.0}), 5.0)
    assert [o.speed_rad_s for o in plain] == [o.speed_rad_s for o in named]
    assert {o.temperature_c for o in plain} == {20.0}
    assert {o.temperature_c for o in named} == {25.0}


def test_reset_and_runtime_changes() -> None:
    """A run-time ambient change keeps the temperature and relaxes towards the new ambient;
    a reset returns to thermal.initial_temperature_c; the switch is structural."""
    w, power = stalled(**{'thermal.heat_capacity': 1.0, 'thermal.thermal_resistance': 1.0,
                          'thermal.initial_temperature_c': 20.0})
    before = run(w, 2.0)[-1].temperature_c
    w.update_config(WHEEL.replace(w.config, {'thermal.ambient_temperature_c': 60.0}))
    assert w.initial_output().temperature_c == before
    after = run(w, 20.0)[-1].temperature_c
    assert after == pytest.approx(60.0 + power * 1.0, abs=1e-6)
    w.reset()
    assert w.initial_output().temperature_c == 20.0
    with pytest.raises(ParameterError, match='thermal.enable'):
        WHEEL.replace(w.config, {'thermal.enable': False})


def test_a_seizure_heats_the_bearing_with_the_rotor_energy() -> None:
    """The kinetic energy ½ I ω² the bearing takes when the rotor seizes is heat: C ΔT = ½ I ω²
    when the step is short against τ (here τ = 1e6 s)."""
    w = make({'model': 'near_ideal', 'wheel.initial_speed': 200.0, 'thermal.enable': True,
              'thermal.heat_capacity': 10.0, 'thermal.thermal_resistance': 1e5})
    w.update_config(WHEEL.replace(w.config, {'fault.seized': True}))
    out = w.advance(10)
    assert out.speed_rad_s == 0.0
    assert 10.0 * (out.temperature_c - 20.0) == pytest.approx(0.5 * 0.031 * 200.0**2, rel=1e-5)


@pytest.mark.parametrize(('name', 'value'), [
    ('thermal.heat_capacity', 0.0), ('thermal.thermal_resistance', -1.0),
    ('thermal.ambient_temperature_c', -300.0), ('thermal.viscous_activation', math.nan),
    ('thermal.enable', 1.0)])
def test_bad_thermal_values_are_refused_by_name(name: str, value: Any) -> None:
    with pytest.raises(ParameterError, match=name.replace('.', r'\.')):
        WHEEL.from_flat({name: value})
