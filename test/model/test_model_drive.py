"""The proposed model's drive, commands, disturbances and noise streams (doc/model.md §4)."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from model_helpers import I_SEED, TC_SEED, make, run, speeds
from scipy.signal import welch

from rw_ros.model import Wheel

KT = 0.029


def test_torque_limit_clips_and_flags() -> None:
    """A torque command beyond wheel.max_torque is clipped to it, flagged and counted."""
    w = make('near_ideal', wheel__max_torque=0.02)
    res = w.set_command('torque', -0.5)
    assert res.accepted and res.clipped and res.applied == -0.02
    t, om = speeds(run(w, 0.5))
    np.testing.assert_allclose(om, -0.02 * t / I_SEED, atol=1e-12)
    o = w.advance(10)
    assert o.command_clipped and o.clipped_commands == 1 and o.command == -0.02


def test_torque_limit_applies_to_current_commands() -> None:
    """wheel.max_torque also bounds the torque of a current command (K_t i ≤ max_torque)."""
    w = make('proposed', wheel__max_torque=0.01)
    w.set_command('current', 2.0)
    outs = run(w, 0.2)
    assert all(abs(o.motor_torque_nm) <= 0.01 * (1 + 1e-15) for o in outs)
    assert 'torque' in outs[-1].limits
    np.testing.assert_allclose(outs[-1].speed_rad_s, 0.01 * 0.2 / I_SEED, rtol=1e-12)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 10000.0])
@pytest.mark.parametrize(('inertia', 'w0'), [(1e-4, 0.0), (0.031, 675.0)])
@pytest.mark.parametrize('mode', ['current', 'torque'])
def test_limiter_reduces_the_command_before_the_current_limit(mode: str, inertia: float,
                                                              w0: float, rate_hz: float) -> None:
    """§4 (Bialke): the limiter acts on the commanded 10 A, then the 3 A limit clamps.

    K_t (i_c − K_s (ω − ω_lim)) = τ_c + b ω: ω_lim + 0.549 rad/s (K_s = 18.05 A·s/rad; 0.554
    without friction), not the ω_lim + 0.162 of a command clamped to 3 A first; on a small and
    a large rotor.
    """
    i_c, i_max, w_lim, ks, b = 10.0, 3.0, 680.0, 18.05, 1e-6
    w = make('proposed', rate_hz, wheel__inertia=inertia, wheel__initial_speed=w0,
             friction__coulomb=TC_SEED, friction__viscous=b, motor__max_current=i_max,
             motor__bus_voltage=40.0, motor__speed_limit=w_lim, motor__speed_limit_gain=ks)
    res = w.set_command(mode, i_c if mode == 'current' else KT * i_c)
    assert res.accepted
    tau = inertia / (KT * ks + b)  # the settling time constant above ω_lim
    outs = run(w, 0.5 + 30.0 * tau + (680.0 - w0) * inertia / (KT * i_max))
    w_eq = (KT * i_c + KT * ks * w_lim - TC_SEED) / (KT * ks + b)
    i_eq = (TC_SEED + b * w_eq) / KT
    assert w_eq - w_lim == pytest.approx(0.549, abs=5e-4)
    assert outs[-1].speed_rad_s == pytest.approx(w_eq, rel=1e-12)
    # i = i_c − K_s (ω − ω_lim) turns the speed's rounding into K_s times as much current
    assert outs[-1].current_a == pytest.approx(i_eq, abs=1e-11 * ks * w_eq)
    assert 'speed' in outs[-1].limits
    # on the way up the current limit clamped the command: 3 A, never more
    assert max(o.current_a for o in outs) <= i_max
    assert any('current' in o.limits and o.current_a == i_max for o in outs[1:])


@pytest.mark.parametrize('rate_hz', [1000.0, 10000.0])
def test_overspeed_limiter_settles_just_above_its_threshold(rate_hz: float) -> None:
    """K_t (i_c − K_s(ω − ω_lim)) = τ_c: the wheel settles slightly above ω_lim."""
    i_c, w_lim, ks = 1.0, 100.0, 0.5
    w = make('proposed', rate_hz, wheel__inertia=1e-3, friction__coulomb=TC_SEED,
             motor__speed_limit=w_lim, motor__speed_limit_gain=ks)
    w.set_command('current', i_c)
    outs = run(w, 5.0)
    w_eq = w_lim + (i_c - TC_SEED / KT) / ks
    assert outs[-1].speed_rad_s == pytest.approx(w_eq, rel=1e-9)
    assert 'speed' in outs[-1].limits


def test_driver_time_constant() -> None:
    """With τ_d the current follows i_c (1 − e^(−t/τ_d)) in exact steps."""
    tau_d, i_c = 0.01, 0.5
    w = make('proposed', 1000.0, motor__driver_time_constant=tau_d)
    w.set_command('current', i_c)
    outs = run(w, 0.05, rate_out_hz=1000.0)
    t = np.array([o.time_s for o in outs])
    cur = np.array([o.current_a for o in outs])
    np.testing.assert_allclose(cur, i_c * -np.expm1(-t / tau_d), atol=1e-12)


def test_current_mode_with_current_limit() -> None:
    """A current command beyond motor.max_current is clipped; ω = (K_t I_max − τ_c) t / I."""
    w = make('proposed', friction__coulomb=TC_SEED, motor__max_current=1.0)
    res = w.set_command('current', 3.0)
    assert res.clipped and res.applied == 1.0
    t, om = speeds(run(w, 1.0))
    np.testing.assert_allclose(om, (KT * 1.0 - TC_SEED) * t / I_SEED, atol=1e-12)


@pytest.mark.parametrize('setpoint', [40.0, -25.0])
def test_speed_mode_reaches_the_set_point_without_windup(setpoint: float) -> None:
    """The speed loop settles at the set-point; behind the current limit it does not wind up."""
    w = make('proposed', friction__coulomb=TC_SEED, friction__viscous=1e-5,
             motor__max_current=2.0)
    w.set_command('speed', setpoint)
    om = speeds(run(w, 40.0))[1]
    assert om[-1] == pytest.approx(setpoint, abs=1e-3 * abs(setpoint))
    assert np.max(np.abs(om)) <= abs(setpoint) * 1.05  # little overshoot after saturation
    # the first seconds are spent at the current limit: the loop did saturate
    t_sat = abs(setpoint) * I_SEED / (KT * 2.0)
    assert abs(om[round(0.5 * t_sat * 100)]) < abs(setpoint)


def test_speed_command_clipped_to_max_speed() -> None:
    """A speed set-point beyond wheel.max_speed is clipped to it and flagged."""
    w = make('proposed', wheel__max_speed=50.0)
    res = w.set_command('speed', 80.0)
    assert res.clipped and res.applied == 50.0


@pytest.mark.parametrize('model', ['ideal', 'near_ideal'])
@pytest.mark.parametrize('mode', ['current', 'speed'])
def test_current_and_speed_need_the_motor(model: str, mode: str) -> None:
    """Without the proposed model's motor, current and speed commands are refused and counted."""
    w = make(model)
    res = w.set_command(mode, 1.0)
    assert not res.accepted and 'proposed' in res.reason
    o = w.advance(10)
    assert o.mode == 'idle' and o.rejected_commands == 1


@pytest.mark.parametrize('value', [math.nan, math.inf, -math.inf])
def test_non_finite_commands_are_dropped(value: float) -> None:
    """A non-finite command changes nothing and is counted."""
    w = make('proposed')
    w.set_command('torque', 0.01)
    res = w.set_command('torque', value)
    assert not res.accepted
    assert not w.set_bus_voltage(value)
    o = w.advance(10)
    assert o.command == 0.01 and o.rejected_commands == 2 and o.bus_voltage_v == 28.0
    assert math.isfinite(o.speed_rad_s) and o.speed_rad_s > 0.0


def test_command_timeout_idles_and_flags() -> None:
    """command_timeout s without a command put the wheel in idle, flagged until the next one."""
    w = make('near_ideal', command_timeout=0.25, friction__coulomb=TC_SEED)
    w.set_command('torque', 0.01)
    outs = run(w, 0.5)
    on = [o for o in outs if o.time_s < 0.25 - 1e-9]
    off = [o for o in outs if o.time_s >= 0.25 + 0.01]
    assert all(o.mode == 'torque' and not o.faults for o in on[1:])
    assert all(o.mode == 'idle' and 'command_timeout' in o.faults for o in off)
    w.set_command('torque', 0.01)
    o = w.advance(10)
    assert o.mode == 'torque' and not o.faults


def test_bus_voltage_sets_the_emf_limit() -> None:
    """A lower bus voltage lowers the no-load speed the wheel can reach."""
    w = make('proposed', wheel__inertia=1e-4, motor__resistance=2.0)
    w.set_command('current', 50.0)
    assert w.set_bus_voltage(2.9)
    o = run(w, 6.0)[-1]
    assert o.speed_rad_s == pytest.approx(2.9 / 0.029, rel=1e-6)
    assert o.bus_voltage_v == 2.9


def test_bus_power() -> None:
    """P = P_q + i²R + K_e i ω; without regeneration at least P_q."""
    w = make('proposed', motor__quiescent_power=2.0, motor__resistance=1.5,
             wheel__initial_speed=100.0)
    w.set_command('current', -1.0)  # braking: K_e i ω = −2.9 W
    o = w.advance(1)
    p = 2.0 + 1.0 * 1.5 - 0.029 * 1.0 * o.speed_rad_s
    assert o.bus_power_regen_w == pytest.approx(p, rel=1e-12)
    assert o.bus_power_w == 2.0
    w = make('proposed', motor__quiescent_power=2.0, motor__regenerative=True,
             wheel__initial_speed=100.0)
    w.set_command('current', -1.0)
    o = w.advance(1)
    assert o.bus_power_w == pytest.approx(2.0 + 1.0 - 0.029 * o.speed_rad_s, rel=1e-12)


def _swept_mean(harmonic: float, th0: float, th1: float) -> float:
    """Mean of sin(N θ) over [θ0, θ1]: (cos N θ0 − cos N θ1) / (N (θ1 − θ0))."""
    return (math.cos(harmonic * th0) - math.cos(harmonic * th1)) / (harmonic * (th1 - th0))


def test_ripple_and_cogging_follow_the_unwrapped_angle() -> None:
    """τ_m = K_t i (1 + c_r sin(N_r θ)) + τ_cog sin(N_c θ), averaged over the swept angle."""
    w = make('proposed', 10000.0, wheel__initial_speed=20.0, motor__ripple=0.1,
             motor__ripple_harmonic=2.5, motor__cogging=1e-3, motor__cogging_harmonic=3.5)
    w.set_command('current', 1.0)
    prev = w.initial_output()
    for _ in range(200):
        th0 = w.angle_unwrapped_rad  # the angle at the start of the step
        o = w.advance(1)
        th1 = w.angle_unwrapped_rad
        expected = (KT * 1.0 * (1 + 0.1 * _swept_mean(2.5, th0, th1))
                    + 1e-3 * _swept_mean(3.5, th0, th1))
        assert o.motor_torque_nm == pytest.approx(expected, rel=1e-9)
        prev = o
    assert prev.time_s == pytest.approx(0.02)


def test_cogging_acts_at_zero_current() -> None:
    """Cogging is magnetic: it acts in idle too, against stiction."""
    w = make('proposed', 1000.0, wheel__initial_speed=5.0, motor__cogging=5e-3)
    om = speeds(run(w, 1.0))[1]
    assert np.std(np.diff(om)) > 0.0  # cogging modulates the speed
    w0 = make('proposed', 1000.0, wheel__initial_speed=5.0)
    assert np.all(speeds(run(w0, 1.0))[1] == 5.0)


# ---------------------------------------------------------------- noise and streams
def _noise_run(seed: int, ns: str, n: int = 20000) -> np.ndarray:
    w = Wheel(make('proposed', 1000.0, random_seed=seed, motor__torque_noise=1e-4,
                   wheel__inertia=10.0).config, namespace=ns)
    w.set_command('current', 0.0)
    return np.array([w.advance(1).motor_torque_nm for _ in range(n)])


def test_noise_has_the_asked_spectral_density() -> None:
    """White torque noise of one-sided ASD A: Welch's estimate is flat at A."""
    tau = _noise_run(0, '/rw1')
    f, p = welch(tau, fs=1000.0, nperseg=1024)
    asd = np.sqrt(p[1:-1])
    assert np.mean(asd) == pytest.approx(1e-4, rel=0.05)
    assert np.std(asd) / np.mean(asd) < 0.3


@pytest.mark.parametrize('rate_hz', [1000.0, 4000.0])
def test_noise_spectrum_does_not_depend_on_the_step(rate_hz: float) -> None:
    """Same ASD at every physics rate (σ = A √(rate/2))."""
    w = make('proposed', rate_hz, motor__torque_noise=1e-4, wheel__inertia=10.0)
    w.set_command('current', 0.0)
    tau = np.array([w.advance(1).motor_torque_nm for _ in range(16384)])
    p = welch(tau, fs=rate_hz, nperseg=1024)[1]
    assert np.sqrt(np.mean(p[1:-1])) == pytest.approx(1e-4, rel=0.05)


def test_same_seed_and_namespace_is_bit_identical() -> None:
    """The same seed and inputs give a bit-identical run, also in a fresh interpreter."""
    a = _noise_run(7, '/rw1', 3000)
    b = _noise_run(7, '/rw1', 3000)
    assert a.tobytes() == b.tobytes()
    here = Path(__file__).resolve()
    code = (f'import sys; sys.path[:0] = [{str(here.parent)!r}, {str(here.parents[1])!r}]; '
            'from test_model_drive import _noise_run; '
            'print(_noise_run(7, "/rw1", 3000).tobytes().hex())')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == a.tobytes().hex()


def test_wheels_never_share_noise() -> None:
    """Different namespaces or seeds draw uncorrelated streams."""
    a = _noise_run(7, '/rw1', 5000)
    b = _noise_run(7, '/rw2', 5000)
    c = _noise_run(8, '/rw1', 5000)
    assert abs(np.corrcoef(a, b)[0, 1]) < 0.05
    assert abs(np.corrcoef(a, c)[0, 1]) < 0.05


def test_reset_returns_to_the_initial_state() -> None:
    """After reset the same inputs repeat the run exactly, counters cleared, mode idle."""
    w = make('proposed', motor__torque_noise=1e-4, wheel__initial_speed=3.0,
             imbalance__static=1e-5)
    w.set_command('torque', math.nan)
    w.set_command('torque', 0.01)
    first = [w.advance(10) for _ in range(50)]
    w.reset()
    o0 = w.initial_output()
    assert o0.mode == 'idle' and o0.rejected_commands == 0 and o0.time_s == 0.0
    assert o0.speed_rad_s == 3.0 and o0.current_a == 0.0
    w.set_command('torque', 0.01)
    second = [w.advance(10) for _ in range(50)]
    assert [o.speed_rad_s for o in first] == [o.speed_rad_s for o in second]


def test_limits_clamp_the_driver_state_so_nothing_winds_up() -> None:
    """Behind the current limit the lagging driver holds I_max, not the command it was given."""
    tau_d = 0.05
    w = make('proposed', 1000.0, motor__driver_time_constant=tau_d, motor__max_current=1.0)
    w.set_command('current', 5.0)
    run(w, 1.0)
    w.set_command('current', 0.5)
    outs = run(w, 0.2, rate_out_hz=1000.0)
    t = np.array([o.time_s for o in outs]) - outs[0].time_s
    cur = np.array([o.current_a for o in outs])
    np.testing.assert_allclose(cur, 0.5 + 0.5 * np.exp(-t / tau_d), atol=1e-12)


def test_emf_limit_clamps_the_driver_state() -> None:
    """At the back-EMF limit the driver state is the current the bridge drives."""
    w = make('proposed', 1000.0, wheel__inertia=1e-4, motor__driver_time_constant=0.01,
             motor__bus_voltage=3.0, motor__resistance=2.0)
    w.set_command('current', 40.0)
    o = run(w, 3.0)[-1]
    assert 'emf' in o.limits
    bridge = (3.0 - 0.029 * o.speed_rad_s) / 2.0
    assert o.current_a == pytest.approx(bridge, rel=1e-9, abs=1e-12)


@pytest.mark.parametrize('model', ['ideal', 'near_ideal', 'proposed'])
@pytest.mark.parametrize('value', [1e308, -1e10])
def test_absurd_finite_commands_are_refused(model: str, value: float) -> None:
    """A finite but absurd command (no limit set) is refused and counted; the state stays sane."""
    w = make(model)
    w.set_command('torque', 0.01)
    res = w.set_command('torque', value)
    assert not res.accepted and 'corrupt' in res.reason
    assert not w.set_bus_voltage(1e300)
    o = w.advance(10)
    assert o.command == 0.01 and o.rejected_commands == 2
    assert o.speed_rad_s == pytest.approx(0.01 * 0.01 / I_SEED, rel=1e-9)


def test_inputs_inside_an_interval_take_effect_at_their_step() -> None:
    """advance(n, inputs): a command before step 3 of 10 acts for 7 steps; averages span all 10."""
    w = make('ideal', 1000.0)
    out = w.advance(10, [(3, lambda: w.set_command('torque', 0.02)),
                         (10, lambda: w.set_command('torque', 0.0))])
    assert out.speed_rad_s == pytest.approx(0.02 * 0.007 / I_SEED, rel=1e-12)
    assert out.reaction_torque_body[2] == pytest.approx(-I_SEED * out.speed_rad_s / 0.01,
                                                        rel=1e-12)
    assert out.mode == 'torque' and w.advance(10).speed_rad_s == out.speed_rad_s
