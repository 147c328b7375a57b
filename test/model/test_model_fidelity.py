"""Issue 9: aliasing, limiter, lowered limit, driver lag, Stribeck, sampling and body coupling.

Each case against its closed form or an accurate reference (scipy `solve_ivp`, DOP853,
rtol 1e-12), at coarse and fine physics rates.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import I_SEED, TC_SEED, make, run, speeds
from scipy.integrate import solve_ivp

from rw_ros.model import replace_parameters
from rw_ros.model.wheel.sampling import required_physics_rate_hz, sampling_warning

KT = 0.029


def _reference(rhs, y0, t_out, **kw) -> np.ndarray:  # noqa: ANN001
    """DOP853 at rtol 1e-12: the solution's first component at t_out."""
    sol = solve_ivp(rhs, (0.0, t_out[-1]), y0, method='DOP853', rtol=1e-12, atol=1e-14,
                    t_eval=t_out, **kw)
    assert sol.success
    return sol.y


# ---------------------------------------------------------------- 1. cogging and ripple
@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 10000.0])
def test_cogging_at_the_aliasing_speed_coasts_down(rate_hz: float) -> None:
    """N ω h = 2π at 1 kHz: cogging averages to zero and the wheel coasts down on friction."""
    cog, n, w0 = 0.005, 36.0, 174.533
    w = make('proposed', rate_hz, wheel__initial_speed=w0, friction__coulomb=TC_SEED,
             motor__cogging=cog, motor__cogging_harmonic=n)
    t, om = speeds(run(w, 2.0))
    coast = w0 - TC_SEED * t / I_SEED
    ripple_amp = cog / (I_SEED * n * 170.0)  # the speed ripple cogging causes, rad/s
    assert np.max(np.abs(om - coast)) < 2.0 * ripple_amp
    # against the continuous equations over a shorter run
    ref = _reference(lambda _t, y: [y[1], (cog * math.sin(n * y[0]) - TC_SEED) / I_SEED],
                     [0.0, w0], t[:51])
    assert np.max(np.abs(om[:51] - ref[1])) < 2.0 * ripple_amp


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 10000.0])
def test_ripple_at_the_aliasing_speed_averages_out(rate_hz: float) -> None:
    """Ripple at N ω h = 2π: the current's torque is K_t i on average, no steady excess."""
    w0, i_c, cr = 174.533, 0.5, 0.05
    w = make('proposed', rate_hz, wheel__initial_speed=w0, motor__ripple=cr)
    w.set_command('current', i_c)
    t, om = speeds(run(w, 1.0))
    spin = w0 + KT * i_c * t / I_SEED
    assert np.max(np.abs(om - spin)) < 2.0 * cr * KT * i_c / (I_SEED * 36.0 * 174.0)


def _cogging_energy(w, tau_cog: float, n: float) -> float:  # noqa: ANN001
    """½ I ω² + (τ_cog / N) cos(N θ): conserved by a frictionless wheel under cogging, J."""
    inertia = w.config.wheel.inertia
    return 0.5 * inertia * w.speed_rad_s ** 2 + tau_cog / n * math.cos(n * w.angle_unwrapped_rad)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize('cycles_per_step', [0.5, 0.37])  # 0.5: the Nyquist speed
@pytest.mark.parametrize('start_phase', [0.5, 0.37])  # N θ0 / 2π
def test_cogging_conserves_energy_at_any_rate(rate_hz: float, cycles_per_step: float,
                                              start_phase: float) -> None:
    """Issue 25.1: a zero-mean position-dependent torque does no work over its periods, so a
    frictionless wheel keeps ½ I ω² + (τ_cog/N) cos(N θ) over 150 s, also under-sampled at
    N ω h = π (36 per rev, 0.002 N·m, I = 1e-3 kg·m²); before, it gained 3 % at 100 Hz."""
    tau_cog, n, inertia = 0.002, 36.0, 1e-3
    h = 1.0 / rate_hz
    w0 = 2.0 * math.pi * cycles_per_step / (n * h)
    w = make('proposed', rate_hz, wheel__inertia=inertia, motor__cogging=tau_cog,
             motor__cogging_harmonic=n, wheel__initial_speed=w0,
             wheel__initial_angle=2.0 * math.pi * start_phase / n)
    e0 = _cogging_energy(w, tau_cog, n)
    worst = 0.0
    for _ in range(150):
        for _ in range(100):
            w.advance(round(rate_hz / 100.0))
        worst = max(worst, abs(_cogging_energy(w, tau_cog, n) - e0))
    assert worst <= 1e-10 * e0
    assert w.speed_rad_s > 0.9 * w0  # it kept turning: ~4000 cogging periods swept


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize('cycles_per_step', [0.5, 0.37])
def test_ripple_of_a_constant_current_does_no_net_work(rate_hz: float,
                                                       cycles_per_step: float) -> None:
    """K_t i c_r sin(N θ) at a constant current is −d/dθ of (K_t i c_r/N) cos(N θ): the
    frictionless wheel keeps ½ I ω² − K_t i θ + (K_t i c_r/N) cos(N θ) through the Nyquist
    speed and beyond."""
    cr, n, inertia, i_c = 0.05, 36.0, 1e-3, 0.01
    h = 1.0 / rate_hz
    w0 = 2.0 * math.pi * cycles_per_step / (n * h)
    w = make('proposed', rate_hz, wheel__inertia=inertia, motor__ripple=cr,
             motor__ripple_harmonic=n, wheel__initial_speed=w0)
    w.set_command('current', i_c)

    def energy() -> float:
        th = w.angle_unwrapped_rad
        return (0.5 * inertia * w.speed_rad_s ** 2 - KT * i_c * th
                + KT * i_c * cr / n * math.cos(n * th))

    e0 = energy()
    worst = 0.0
    for _ in range(30):
        for _ in range(100):
            w.advance(round(rate_hz / 100.0))
        worst = max(worst, abs(energy() - e0))
    scale = 0.5 * inertia * w.speed_rad_s ** 2 + KT * i_c * w.angle_unwrapped_rad
    assert worst <= 1e-10 * scale
    assert w.speed_rad_s > w0 + 0.9 * KT * i_c * 30.0 / inertia


# ---------------------------------------------------------------- 2. overspeed limiter
ITHACO = {'wheel__inertia': 1e-4, 'friction__coulomb': TC_SEED, 'friction__viscous': 1e-6,
          'motor__max_current': 3.0, 'motor__speed_limit': 680.0,
          'motor__speed_limit_gain': 18.05}


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 10000.0])
def test_limiter_settles_without_chatter_on_a_small_wheel(rate_hz: float) -> None:
    """K_t (i_c − K_s (ω − ω_lim)) = τ_c + b ω: 680.148 rad/s, 0.092 A, at any rate."""
    w = make('proposed', rate_hz, **ITHACO)
    w.set_command('torque', 0.08)
    outs = run(w, 2.0, rate_out_hz=100.0)
    i_c, ks, wl, b = 0.08 / KT, 18.05, 680.0, 1e-6
    w_eq = (KT * i_c + KT * ks * wl - TC_SEED) / (KT * ks + b)
    i_eq = (TC_SEED + b * w_eq) / KT
    assert w_eq == pytest.approx(680.148, abs=5e-4) and i_eq == pytest.approx(0.092, abs=5e-4)
    tail = outs[-50:]
    for o in tail:
        assert o.speed_rad_s == pytest.approx(w_eq, rel=1e-12)
        assert o.current_a == pytest.approx(i_eq, rel=1e-9)
        assert 'speed' in o.limits
    # the approach on the continuous equations, current limit included
    def rhs(_t: float, y: list) -> list:
        i = i_c - (ks * (y[0] - wl) if y[0] > wl else 0.0)
        i = max(-3.0, min(3.0, i))
        return [(KT * i - TC_SEED - b * y[0]) / 1e-4]
    t, om = speeds(outs)
    ref = _reference(rhs, [0.0], t[:120])[0]
    np.testing.assert_allclose(om[:120], ref, rtol=0, atol=1e-8 * w_eq)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_limiter_through_a_lagging_driver_follows_the_coupled_equations(rate_hz: float) -> None:
    """With τ_d the limiter and the driver form a 2-state loop: against DOP853 at 1e-9."""
    tau_d = 1e-3
    w = make('proposed', rate_hz, motor__driver_time_constant=tau_d, wheel__initial_speed=10.0,
             **ITHACO)
    w.set_command('torque', 0.08)
    t, om = speeds(run(w, 1.5))
    i_c, ks, wl, b = 0.08 / KT, 18.05, 680.0, 1e-6

    def rhs(_t: float, y: list) -> list:
        target = i_c - (ks * (y[0] - wl) if y[0] > wl else 0.0)
        i = max(-3.0, min(3.0, y[1]))
        return [(KT * i - TC_SEED - b * y[0]) / 1e-4, (target - i) / tau_d]

    ref = _reference(rhs, [10.0, 0.0], t)[0]
    np.testing.assert_allclose(om, ref, rtol=0, atol=1e-9 * 680.0)


# ---------------------------------------------------------------- 3. lowered max_speed
@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize(('model', 'tau_d'), [('near_ideal', 0.0), ('proposed', 0.0),
                                              ('proposed', 0.01)])
def test_lowered_max_speed_comes_down_on_friction(model: str, rate_hz: float,
                                                  tau_d: float) -> None:
    """Above a lowered limit the drive stops pushing: ω = ω0 − τ_c t / I, then held at it."""
    inertia = 1e-3
    w = make(model, rate_hz, friction__coulomb=TC_SEED, wheel__initial_speed=79.0,
             wheel__inertia=inertia,
             **({'motor__driver_time_constant': tau_d} if model == 'proposed' else {}))
    w.set_command('torque', 0.005)
    run(w, 5.0)
    w_top = w.speed_rad_s
    assert w_top > 90.0
    w.update_config(replace_parameters(w.config, {'wheel.max_speed': 80.0}))
    t, om = speeds(run(w, 10.0))
    t = t - t[0]
    t_star = (w_top - 80.0) * inertia / TC_SEED
    expected = np.where(t < t_star, w_top - TC_SEED * t / inertia, 80.0)
    np.testing.assert_allclose(om, expected, rtol=0, atol=1e-11 * w_top)
    assert om[-1] == 80.0


# ---------------------------------------------------------------- 4. driver lag
@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_lagging_current_drives_the_rotor_exactly(rate_hz: float) -> None:
    """i = i_c (1 − e^(−t/τ)): ω = ω0 + (K_t i_c (t − τ (1 − e^(−t/τ))) − τ_c t) / I."""
    tau, i_c, w0 = 0.01, 1.0, 10.0
    w = make('proposed', rate_hz, motor__driver_time_constant=tau, friction__coulomb=TC_SEED,
             wheel__initial_speed=w0)
    w.set_command('current', i_c)
    t, om = speeds(run(w, 1.0))
    expected = w0 + (KT * i_c * (t + tau * np.expm1(-t / tau)) - TC_SEED * t) / I_SEED
    np.testing.assert_allclose(om, expected, rtol=0, atol=1e-11 * expected.max())


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_lagging_current_breaks_away_when_it_reaches_breakaway(rate_hz: float) -> None:
    """From rest the wheel moves once K_t i(t) = τ_s, at t_b = −τ ln(1 − τ_s / (K_t i_c))."""
    tau, i_c = 0.01, 0.2
    w = make('proposed', rate_hz, motor__driver_time_constant=tau, friction__coulomb=TC_SEED)
    w.set_command('current', i_c)
    t, om = speeds(run(w, 0.5))
    t_b = -tau * math.log1p(-TC_SEED / (KT * i_c))
    dt = np.maximum(t - t_b, 0.0)
    expected = (KT * i_c * (dt - tau * (math.exp(-t_b / tau) - np.exp(-np.maximum(t, t_b) / tau)))
                - TC_SEED * dt) / I_SEED
    np.testing.assert_allclose(om, expected, rtol=0, atol=1e-11 * expected.max())


def test_lagging_current_with_viscous_drag_against_dop853() -> None:
    """Viscous drag, lag and a command reversal at 100 Hz, against the continuous equations."""
    tau, b = 0.01, 2e-3
    w = make('proposed', 100.0, motor__driver_time_constant=tau, friction__coulomb=TC_SEED,
             friction__viscous=b, wheel__initial_speed=30.0)
    w.set_command('current', -1.5)
    t, om = speeds(run(w, 0.5))

    def rhs(_t: float, y: list) -> list:
        return [(KT * y[1] - TC_SEED * math.copysign(1.0, y[0]) - b * y[0]) / I_SEED,
                (-1.5 - y[1]) / tau]

    ref = _reference(rhs, [30.0, 0.0], t)[0]
    assert np.all(ref > 0.0)
    np.testing.assert_allclose(om, ref, rtol=0, atol=1e-10 * 30.0)


# ---------------------------------------------------------------- 5. Stribeck
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_stribeck_breakaway_to_1e9(model: str, rate_hz: float) -> None:
    """A 0.0031 N·m breakaway over τ_s = 0.003: within 1e-9 relative of DOP853 (issue: 1e-6)."""
    ts, ws, cmd = 0.003, 0.1, 0.0031
    w = make(model, rate_hz, friction__coulomb=TC_SEED, friction__static=ts,
             friction__stribeck_speed=ws)
    w.set_command('torque', cmd)
    t, om = speeds(run(w, 40.0, rate_out_hz=10.0))

    def rhs(_t: float, y: list) -> list:
        return [(cmd - TC_SEED - (ts - TC_SEED) * math.exp(-(y[0] / ws) ** 2)) / I_SEED]

    ref = _reference(rhs, [0.0], t)[0]
    assert ref[-1] > 6.0 * ws  # it went through the band and out
    np.testing.assert_allclose(om[1:], ref[1:], rtol=1e-9)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_stribeck_coast_stops_when_the_continuous_wheel_does(rate_hz: float) -> None:
    """Coasting into the Stribeck band: speeds and the stopping time as DOP853 gives them."""
    ts, ws, w0 = 0.004, 0.2, 1.5
    w = make('near_ideal', rate_hz, friction__coulomb=TC_SEED, friction__static=ts,
             friction__stribeck_speed=ws, wheel__initial_speed=w0)
    t, om = speeds(run(w, 25.0))

    def rhs(_t: float, y: list) -> list:
        return [-(TC_SEED + (ts - TC_SEED) * math.exp(-(y[0] / ws) ** 2)) / I_SEED]

    def stop(_t: float, y: list) -> float:
        return y[0]
    stop.terminal = True
    sol = solve_ivp(rhs, (0.0, 30.0), [w0], method='DOP853', rtol=1e-12, atol=1e-14,
                    events=stop, dense_output=True)
    t_stop = sol.t_events[0][0]
    moving = t < t_stop
    np.testing.assert_allclose(om[moving], sol.sol(t[moving])[0], rtol=0, atol=1e-9 * w0)
    assert np.all(om[~moving] == 0.0)


# ---------------------------------------------------------------- 6. sampling warning
def test_sampling_warning_from_the_configured_limits() -> None:
    """N ω_max / 2π beyond physics_rate / 2 warns; the rate it names is enough."""
    c = make('proposed', 1000.0, motor__cogging=1e-3, wheel__max_speed=100.0).config
    assert required_physics_rate_hz(c) == pytest.approx(2 * 36 * 100.0 / (2 * math.pi))
    assert sampling_warning(c) is not None
    message = sampling_warning(make('proposed', 1000.0, motor__ripple=0.01,
                                    wheel__max_speed=600.0).config)
    assert message is not None
    for name in ('physics_rate', 'motor.ripple', 'wheel.max_speed'):
        assert name in message
    need = required_physics_rate_hz(make('proposed', 1000.0, motor__ripple=0.01).config)
    assert need == pytest.approx(2 * 36 * (28.0 / 0.029) / (2 * math.pi))  # V_bus / K_e
    assert sampling_warning(make('proposed', 20000.0, motor__ripple=0.01,
                                 wheel__max_speed=600.0).config) is None
    assert sampling_warning(make('proposed', 1000.0).config) is None  # no ripple, no cogging
    assert sampling_warning(make('near_ideal', 100.0, motor__cogging=1e-3).config) is None


# ---------------------------------------------------------------- 7. body coupling
def test_body_acceleration_is_exact_within_a_step() -> None:
    """A held body acceleration α about the axis: ω = ω0 + ((τ − τ_c)/I − α) t."""
    alpha = 0.3
    for rate_hz in (100.0, 1000.0):
        w = make('near_ideal', rate_hz, friction__coulomb=TC_SEED, wheel__initial_speed=5.0,
                 wheel__axis=(0.0, 0.6, 0.8))
        assert w.set_body_acceleration([0.0, alpha / 0.6 / 2.0, alpha / 0.8 / 2.0])
        w.set_command('torque', 0.01)
        t, om = speeds(run(w, 1.0))
        expected = 5.0 + ((0.01 - TC_SEED) / I_SEED - alpha) * t
        np.testing.assert_allclose(om, expected, rtol=0, atol=1e-12 * 5.0)


def test_body_acceleration_refuses_bad_input() -> None:
    """Non-finite or wrongly shaped accelerations are refused and counted; zero is a fixed base."""
    w = make('near_ideal')
    assert not w.set_body_acceleration([math.nan, 0.0, 0.0])
    assert not w.set_body_acceleration([1.0, 2.0])
    assert w.advance(1).rejected_commands == 2
    np.testing.assert_array_equal(w.body_acceleration_body, np.zeros(3))


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_wheel_on_a_free_body_matches_the_coupled_equations(rate_hz: float) -> None:
    """Seed wheel at 0.05 N·m for 60 s on a free 10 kg·m² body: Basilisk's 93.1018 rad/s."""
    j_body, tau, b = 10.0, 0.05, 1e-6
    w = make('near_ideal', rate_hz, friction__coulomb=TC_SEED, friction__viscous=b)
    fixed = make('near_ideal', rate_hz, friction__coulomb=TC_SEED, friction__viscous=b)
    for wheel in (w, fixed):
        wheel.set_command('torque', tau)
    n = round(rate_hz / 100.0)
    outs = [w.initial_output()]
    for _ in range(6000):
        # The body (J including the rotor) turns under the wheel's reaction: J ω̇_b = −I Ω̇,
        # and I (Ω̇ + ω̇_b) = τ_m − τ_f, so ω̇_b = −(τ_m − τ_f) / (J − I), from the state now.
        net = outs[-1].motor_torque_nm - outs[-1].friction_torque_nm if len(outs) > 1 else \
            tau - TC_SEED
        w.set_body_acceleration([0.0, 0.0, -net / (j_body - I_SEED)])
        outs.append(w.advance(n))
    w_fixed = run(fixed, 60.0)[-1].speed_rad_s

    def rhs(_t: float, y: list) -> list:
        net = tau - TC_SEED - b * y[0]
        return [net * j_body / (I_SEED * (j_body - I_SEED))]

    ref = _reference(rhs, [0.0], np.array([60.0]))[0][-1]
    assert outs[-1].speed_rad_s == pytest.approx(ref, rel=1e-7)
    assert ref == pytest.approx(93.1018, abs=2e-4)
    assert w_fixed == pytest.approx(92.8134, abs=2e-4)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
def test_lagging_current_clipped_by_the_emf_limit_against_dop853(rate_hz: float) -> None:
    """The driver's exponential meets the back-EMF limit (V − K_e ω)/R and then rides it."""
    tau, v, r, inertia, i_c = 0.01, 3.0, 2.0, 1e-3, 40.0
    w = make('proposed', rate_hz, wheel__inertia=inertia, motor__driver_time_constant=tau,
             motor__bus_voltage=v, motor__resistance=r, friction__coulomb=TC_SEED,
             wheel__initial_speed=5.0)
    w.set_command('current', i_c)
    t, om = speeds(run(w, 1.0))

    def rhs(_t: float, y: list) -> list:
        bound = (v - KT * y[0]) / r
        i = min(y[1], bound)
        dw = (KT * i - TC_SEED) / inertia
        return [dw, (i_c - y[1]) / tau if y[1] < bound else -KT / r * dw]

    ref = _reference(rhs, [5.0, 0.0], t)[0]
    assert ref[-1] > 30.0
    np.testing.assert_allclose(om, ref, rtol=0, atol=1e-8 * ref[-1])
