"""The physics core against the closed-form cases of doc/model.md §6, by model and physics rate."""

from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import I_SEED, TC_SEED, busy_wheel, make, profile, run, speeds

RATES_HZ = [100.0, 1000.0, 10000.0, 100000.0]
MODELS = ['ideal', 'near_ideal', 'proposed']
# Piecewise-linear and exponential cases are solved exactly: only rounding separates them from
# the closed form. Relative to the full-scale value, over up to 1e5 steps.
RTOL_EXACT = 1e-11


# ---------------------------------------------------------------- 1. ideal spin-up
@pytest.mark.parametrize('rate_hz', RATES_HZ)
@pytest.mark.parametrize('model', MODELS)
def test_ideal_spin_up(model: str, rate_hz: float) -> None:
    """ω(t) = ω₀ + τ t / I with friction and disturbances off, in every model."""
    tau, w0 = 0.01, -3.0
    w = make(model, rate_hz, wheel__initial_speed=w0)
    w.set_command('torque', tau)
    t, om = speeds(run(w, 1.0 if rate_hz < 1e5 else 0.1))
    expected = w0 + tau * t / I_SEED
    np.testing.assert_allclose(om, expected, rtol=0, atol=RTOL_EXACT * abs(expected).max())


# ---------------------------------------------------------------- 2. Coulomb spin-up
@pytest.mark.parametrize('rate_hz', RATES_HZ)
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
@pytest.mark.parametrize('viscous', [0.0, 1e-3])
def test_coulomb_spin_up(model: str, rate_hz: float, viscous: float) -> None:
    """From rest, τ > τ_s: (τ − τ_c) t / I, or ((τ − τ_c)/b)(1 − e^(−bt/I)) with viscous drag."""
    tau = 0.01
    w = make(model, rate_hz, friction__coulomb=TC_SEED, friction__viscous=viscous)
    w.set_command('torque', tau)
    t, om = speeds(run(w, 1.0 if rate_hz < 1e5 else 0.1))
    if viscous:
        expected = (tau - TC_SEED) / viscous * -np.expm1(-viscous * t / I_SEED)
    else:
        expected = (tau - TC_SEED) * t / I_SEED
    np.testing.assert_allclose(om, expected, rtol=0, atol=RTOL_EXACT * expected.max())


# ---------------------------------------------------------------- 3. spin-down
@pytest.mark.parametrize('rate_hz', RATES_HZ[:3])
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
@pytest.mark.parametrize('viscous', [0.0, 2e-4])
def test_spin_down_stops_exactly(model: str, rate_hz: float, viscous: float) -> None:
    """Coasting from ω₀: the closed-form decay until t*, then exactly zero (no creep)."""
    w0 = 0.5
    w = make(model, rate_hz, friction__coulomb=TC_SEED, friction__viscous=viscous,
             wheel__initial_speed=w0)
    if viscous:
        t_stop = (I_SEED / viscous) * math.log1p(viscous * w0 / TC_SEED)
    else:
        t_stop = I_SEED * w0 / TC_SEED
    t, om = speeds(run(w, t_stop + 1.0, rate_out_hz=10.0))
    before = t <= t_stop + 1e-9  # the sample at t* itself is zero to rounding
    if viscous:
        expected = (w0 + TC_SEED / viscous) * np.exp(-viscous * t[before] / I_SEED) \
            - TC_SEED / viscous
    else:
        expected = w0 - TC_SEED * t[before] / I_SEED
    np.testing.assert_allclose(om[before], expected, rtol=0, atol=RTOL_EXACT * w0)
    assert np.all(om[~before] == 0.0)
    assert np.all(om >= 0.0)


# ---------------------------------------------------------------- 4. stiction
@pytest.mark.parametrize('rate_hz', RATES_HZ)
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
@pytest.mark.parametrize('sign', [1.0, -1.0])
def test_stiction_holds_up_to_breakaway(model: str, rate_hz: float, sign: float) -> None:
    """At rest with |τ| ≤ τ_s the wheel stays at exactly zero, and friction equals the drive."""
    ts = 0.003
    w = make(model, rate_hz, friction__coulomb=TC_SEED, friction__static=ts,
             friction__viscous=1e-4)
    for tau in (0.5 * ts, ts):
        w.set_command('torque', sign * tau)
        outs = run(w, 0.2)
        assert all(o.speed_rad_s == 0.0 for o in outs)
        assert all(o.angle_rad == 0.0 for o in outs)
        assert outs[-1].friction_torque_nm == pytest.approx(sign * tau, rel=1e-12)


@pytest.mark.parametrize('rate_hz', RATES_HZ)
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
def test_just_above_breakaway_it_moves(model: str, rate_hz: float) -> None:
    """A drive just above breakaway starts the wheel, which then keeps accelerating."""
    ts = 0.003
    w = make(model, rate_hz, friction__coulomb=TC_SEED, friction__static=ts)
    w.set_command('torque', ts * (1.0 + 1e-6))
    outs = run(w, 0.5)
    om = np.array([o.speed_rad_s for o in outs[1:]])
    assert np.all(om > 0.0)
    assert np.all(np.diff(om) > 0.0)


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 100000.0])
def test_stribeck_coast_stops_without_reversal(rate_hz: float) -> None:
    """With a Stribeck hump the wheel coasts to exactly zero and stays there."""
    w = make('near_ideal', rate_hz, friction__coulomb=TC_SEED, friction__static=0.004,
             friction__stribeck_speed=0.5, wheel__initial_speed=2.0, wheel__inertia=0.003)
    om = speeds(run(w, 4.0, rate_out_hz=10.0))[1]
    assert np.all(om >= 0.0)
    assert om[-1] == 0.0
    assert np.all(np.diff(om) <= 0.0)


def test_reversal_through_zero_is_split() -> None:
    """A reversing torque above breakaway carries the wheel through zero without a stall."""
    tau = -0.01
    w = make('near_ideal', 1000.0, friction__coulomb=TC_SEED, wheel__initial_speed=1.0)
    w.set_command('torque', tau)
    t, om = speeds(run(w, 10.0))
    t_zero = 1.0 * I_SEED / (-tau + TC_SEED)
    expected = np.where(t < t_zero, 1.0 + (tau - TC_SEED) * t / I_SEED,
                        (tau + TC_SEED) * (t - t_zero) / I_SEED)
    np.testing.assert_allclose(om, expected, rtol=0, atol=RTOL_EXACT * abs(expected).max())


# ---------------------------------------------------------------- 5. imbalance
AXES = [(0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (1.0, 1.0, 1.0), (0.0, -1.0, 0.0)]


@pytest.mark.parametrize('axis', AXES)
def test_imbalance_amplitude_rotation_and_phase(axis: tuple[float, float, float]) -> None:
    """F = U_s ω² û(θ+φ_s), τ = U_d ω² û(θ+φ_d): amplitude, orthogonality, û(0) and rotation."""
    us, ud, ws = 15e-6, 4e-6, 300.0
    w = make('proposed', 1000.0, wheel__axis=axis, wheel__initial_speed=ws,
             imbalance__static=us, imbalance__dynamic=ud, imbalance__dynamic_phase=0.5)
    a = np.array(axis) / np.linalg.norm(axis)
    x = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 1.0 - 1e-12 else np.array([0.0, 1.0, 0.0])
    u0 = x - (x @ a) * a
    u0 /= np.linalg.norm(u0)
    o = w.initial_output()  # θ = 0: the static imbalance points along û(0)
    np.testing.assert_allclose(o.imbalance_force_body, us * ws**2 * u0, atol=1e-15)
    outs = run(w, 0.1, rate_out_hz=1000.0)
    forces = np.array([o.imbalance_force_body for o in outs])
    torques = np.array([o.imbalance_torque_body for o in outs])
    np.testing.assert_allclose(np.linalg.norm(forces, axis=1), us * ws**2, rtol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(torques, axis=1), ud * ws**2, rtol=1e-12)
    np.testing.assert_allclose(forces @ a, 0.0, atol=1e-15)
    np.testing.assert_allclose(torques @ a, 0.0, atol=1e-15)
    for o in outs:  # right-handed about â at the wheel angle, torque 0.5 rad ahead
        u = np.cos(o.angle_rad) * u0 + np.sin(o.angle_rad) * np.cross(a, u0)
        np.testing.assert_allclose(o.imbalance_force_body, us * ws**2 * u, atol=1e-12)
        ut = np.cos(o.angle_rad + 0.5) * u0 + np.sin(o.angle_rad + 0.5) * np.cross(a, u0)
        np.testing.assert_allclose(o.imbalance_torque_body, ud * ws**2 * ut, atol=1e-12)


def test_imbalance_rotates_at_wheel_speed() -> None:
    """Each body component is a sinusoid at ω/2π Hz (peak of the spectrum)."""
    from scipy.signal import periodogram

    ws = 2.0 * math.pi * 37.0  # 37 Hz
    w = make('proposed', 1000.0, wheel__initial_speed=ws, imbalance__static=1e-5)
    fx = np.array([o.imbalance_force_body[0] for o in run(w, 2.0, rate_out_hz=1000.0)])
    f, p = periodogram(fx, fs=1000.0)
    assert f[np.argmax(p)] == pytest.approx(37.0, abs=0.5)


def test_imbalance_offset_adds_r_cross_f() -> None:
    """With the wheel at r ≠ 0 the torque gains exactly r × F."""
    r = np.array([0.3, -0.2, 0.1])
    kw = dict(wheel__initial_speed=200.0, imbalance__static=1e-5, imbalance__dynamic=2e-6)
    at_origin = run(make('proposed', **kw), 0.05)
    offset = run(make('proposed', wheel__position=tuple(r), **kw), 0.05)
    for a, b in zip(at_origin, offset, strict=True):
        np.testing.assert_allclose(b.imbalance_force_body, a.imbalance_force_body, rtol=1e-15)
        np.testing.assert_allclose(
            b.imbalance_torque_body, a.imbalance_torque_body + np.cross(r, a.imbalance_force_body),
            atol=1e-18)


@pytest.mark.parametrize('ws', [50.0, 628.3])
def test_wrench_is_the_interval_average_of_the_force(ws: float) -> None:
    """At constant speed the published force is (1/T)∫U ω² û dt, free of aliasing."""
    us = 1e-5
    w = make('proposed', 1000.0, wheel__initial_speed=ws, imbalance__static=us,
             imbalance__static_phase=0.3)
    o0 = w.initial_output()
    th0 = 0.0
    o = w.advance(10)
    t_len = 0.01
    th1 = th0 + ws * t_len
    # ∫û(θ+φ) dθ / (ω T) over the interval, in the (e1, e2) plane
    c = (math.sin(th1 + 0.3) - math.sin(th0 + 0.3)) / (ws * t_len)
    s = (math.cos(th0 + 0.3) - math.cos(th1 + 0.3)) / (ws * t_len)
    expected = us * ws**2 * np.array([c, s, 0.0])
    np.testing.assert_allclose(o.wrench_force_body, expected, atol=1e-12 * us * ws**2)
    assert o0.reaction_torque_body.tolist() == [0.0, 0.0, 0.0]


# ---------------------------------------------------------------- 6. back-EMF limit
@pytest.mark.parametrize('rate_hz', [100.0, 1000.0, 10000.0])
def test_emf_limit_settles_with_the_closed_form(rate_hz: float) -> None:
    """ω* = (K_t V/R − τ_c)/(K_t K_e/R + b), approached with time constant I/(K_t K_e/R + b)."""
    kt = ke = 0.029
    r, v, b, inertia = 2.0, 5.0, 1e-5, 1e-3
    w = make('proposed', rate_hz, wheel__inertia=inertia, friction__coulomb=TC_SEED,
             friction__viscous=b, motor__resistance=r, motor__bus_voltage=v)
    w.set_command('current', 50.0)  # far above what the bridge can drive
    w_star = (kt * v / r - TC_SEED) / (kt * ke / r + b)
    tau = inertia / (kt * ke / r + b)
    outs = run(w, 5.0 * tau, rate_out_hz=10.0)
    t, om = speeds(outs)
    np.testing.assert_allclose(om, w_star * -np.expm1(-t / tau), rtol=0, atol=1e-9 * w_star)
    assert all('emf' in o.limits for o in outs[1:])


# ---------------------------------------------------------------- 7. momentum, 8. energy
@pytest.mark.parametrize('rate_hz', [1000.0, 10000.0])
def test_momentum_balance(rate_hz: float) -> None:
    """Σ τ_z Δt = −ΔH over the run, per cycle and in total, to rounding of full-scale momentum."""
    w = busy_wheel(rate_hz)
    outs = profile(w)
    h_full = w.config.wheel.inertia * w.config.wheel.max_speed
    impulse = sum(o.reaction_torque_body * 0.01 for o in outs[1:])
    dh = outs[-1].momentum_body - outs[0].momentum_body
    np.testing.assert_allclose(impulse, -dh, rtol=0, atol=1e-12 * h_full)
    for a, b in zip(outs, outs[1:], strict=False):
        np.testing.assert_allclose(b.reaction_torque_body * 0.01,
                                   -(b.momentum_body - a.momentum_body), atol=1e-14 * h_full)
    assert max(abs(o.speed_rad_s) for o in outs) > 100.0  # the run exercised the limits


@pytest.mark.parametrize('rate_hz', [1000.0, 10000.0])
def test_energy_balance(rate_hz: float) -> None:
    """∫τ_m ω dt = ΔE_kin + ∫τ_f ω dt through stick, slip, limits and disturbances."""
    w = busy_wheel(rate_hz)
    outs = profile(w)
    o = outs[-1]
    e_kin = o.kinetic_energy_j - outs[0].kinetic_energy_j
    scale = abs(o.motor_work_j) + abs(o.friction_work_j)
    assert o.motor_work_j == pytest.approx(e_kin + o.friction_work_j, abs=1e-9 * scale)
    assert o.friction_work_j > 0.0


# ---------------------------------------------------------------- 9. current limit
@pytest.mark.parametrize('model_rate', [100.0, 1000.0, 100000.0])
def test_current_limit_caps_the_torque(model_rate: float) -> None:
    """A torque command above K_t I_max gives K_t I_max: ω = (K_t I_max − τ_c) t / I."""
    kt, imax = 0.029, 1.0
    w = make('proposed', model_rate, friction__coulomb=TC_SEED, motor__max_current=imax)
    w.set_command('torque', 0.2)
    outs = run(w, 0.5)
    t, om = speeds(outs)
    expected = (kt * imax - TC_SEED) * t / I_SEED
    np.testing.assert_allclose(om, expected, rtol=0, atol=RTOL_EXACT * expected.max())
    assert all(o.motor_torque_nm <= kt * imax * (1 + 1e-15) for o in outs)
    assert all('current' in o.limits for o in outs[1:])


# ---------------------------------------------------------------- 10. speed limit
@pytest.mark.parametrize('rate_hz', RATES_HZ[:3])
@pytest.mark.parametrize('model', MODELS)
def test_speed_limit_reached_and_never_exceeded(model: str, rate_hz: float) -> None:
    """Under a saturating command the speed reaches max_speed exactly and stays there."""
    wmax = 20.0
    w = make(model, rate_hz, friction__coulomb=TC_SEED if model != 'ideal' else 0.0,
             wheel__max_speed=wmax, motor__max_current=5.0)
    w.set_command('torque', -0.1)
    outs = run(w, 10.0)
    om = np.array([o.speed_rad_s for o in outs])
    assert np.all(np.abs(om) <= wmax)
    assert om[-1] == -wmax
    held = [o for o in outs if o.speed_rad_s == -wmax]
    assert len(held) > 100
    assert all(o.reaction_torque_body[2] == 0.0 for o in held[1:])
    assert 'speed' in held[-1].limits
    # and it leaves the limit when the command turns
    w.set_command('torque', 0.1)
    assert w.advance(10).speed_rad_s > -wmax


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize('harmonics', [False, True])
def test_full_imbalance_coupling_wrench(rate_hz: float, harmonics: bool) -> None:
    """imbalance.coupling full: the wrench is −Δh/Δt of the wheel's whole momentum, which at
    constant speed is the simple model's imbalance wrench exactly (doc/model.md §5); under a
    spin-up they differ only by the tangential term, at most (U_d + |r| U_s) |ω̇|."""
    flat = dict(wheel__axis=(0.0, 0.6, 0.8), wheel__position=(0.1, 0.2, -0.3),
                wheel__initial_speed=300.0, imbalance__static=1.5e-5, imbalance__dynamic=4e-6)
    if harmonics:
        flat.update(imbalance__harmonics__force_numbers=[2.0, 14.5],
                    imbalance__harmonics__force_coefficients=[1e-6, 8e-9],
                    imbalance__harmonics__force_phases=[0.3, 0.0],
                    imbalance__harmonics__torque_numbers=[1.01],
                    imbalance__harmonics__torque_coefficients=[6.3e-7],
                    imbalance__harmonics__torque_phases=[0.0])
    simple, full = (make('ideal', rate_hz, imbalance__coupling=c, **flat)
                    for c in ('simple', 'full'))
    for w in (simple, full):
        w.initial_output()
    scale = 1.5e-5 * 300.0 ** 2
    for _ in range(20):
        a, b = simple.advance(round(rate_hz / 100)), full.advance(round(rate_hz / 100))
        np.testing.assert_allclose(b.wrench_torque_body, a.wrench_torque_body, rtol=0,
                                   atol=1e-12 * scale)
        off_axis = np.linalg.norm(b.momentum_body - a.momentum_body)  # simple: I ω â alone
        assert 0.0 < off_axis <= 2.0 * (4e-6 + 0.375 * 1.5e-5) * 300.0
    accel = 0.05 / I_SEED
    for w in (simple, full):
        w.set_command('torque', 0.05)
    bound = (4e-6 + np.linalg.norm([0.1, 0.2, -0.3]) * 1.5e-5) * accel
    worst = 0.0
    for _ in range(20):
        a, b = simple.advance(round(rate_hz / 100)), full.advance(round(rate_hz / 100))
        worst = max(worst, float(np.abs(b.wrench_torque_body - a.wrench_torque_body).max()))
    assert 0.0 < worst <= bound * (1.0 if not harmonics else 2.0)
