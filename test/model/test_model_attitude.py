"""The attitude controller (doc/model.md §10): closed forms, allocation, slew, shadow set."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rw_ros.model.attitude import (
    CONTROLLER,
    AttitudeController,
    GainParams,
    feedback_torque,
    lyapunov,
    mrp_angle_deg,
    slew_profile,
)
from rw_ros.model.spacecraft import SPACECRAFT, Spacecraft

S, C = math.sqrt(2.0 / 3.0), math.sqrt(1.0 / 3.0)  # pyramid: tilt β with cos β = 1/√3
PYRAMID = [S, 0.0, C, 0.0, S, C, -S, 0.0, C, 0.0, -S, C]
ORTHOGONAL = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
J_DIAG = [10.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 8.0]


def controller(axes: list[float] = ORTHOGONAL, **flat: object) -> AttitudeController:
    """A controller for len(axes)/3 wheels, 1 N·m limits unless given."""
    n = len(axes) // 3
    values = {'wheels': [f'/rw{i + 1}' for i in range(n)], 'wheel_axes': axes,
              'wheel_max_torque': [1.0] * n, 'inertia': J_DIAG, **flat}
    return AttitudeController(CONTROLLER.from_flat(values))


def fly(ctl: AttitudeController, inertia: list[float], attitude: Rotation, duration_s: float,
        rate_hz: float = 100.0, initial_rate: tuple[float, float, float] = (0.0, 0.0, 0.0)
        ) -> list[tuple[float, np.ndarray, object]]:
    """Close the loop without wheels: the requested torque acts on the body as an external
    torque, held between ticks at `rate_hz`; returns (time, body rate, ControlOutput) per tick."""
    sc = Spacecraft(SPACECRAFT.from_flat({'inertia': inertia, 'wheels': ['/rw1'],
                                          'initial_attitude': attitude.as_quat().tolist(),
                                          'initial_rate': list(initial_rate)}))
    out = []
    state = sc.state()
    for k in range(round(duration_s * rate_hz) + 1):
        tick = ctl.tick(k / rate_hz, state.attitude_xyzw, state.rate_body_rad_s, np.zeros(3),
                        np.zeros(len(ctl.config.wheels)))
        out.append((k / rate_hz, state.rate_body_rad_s, tick))
        sc.set_external_torque(tick.control_torque_body)
        state = sc.advance((k + 1) / rate_hz)
    return out


def discrete_poles(samples: np.ndarray, dt: float) -> np.ndarray:
    """Continuous poles of a sampled 2nd-order free response, by a least-squares AR(2) fit."""
    a = np.column_stack([samples[1:-1], samples[:-2]])
    coef, *_ = np.linalg.lstsq(a, samples[2:], rcond=None)
    z = np.roots([1.0, -coef[0], -coef[1]]).astype(complex)
    return np.log(z) / dt


@pytest.mark.parametrize(('k', 'p'), [(0.4, 2.0), (0.4, 0.6), (1.6, 2.0)])
def test_linearised_frequency_and_damping(k: float, p: float) -> None:
    """Small errors about a principal axis: ω_n = sqrt(K/4J), ζ = P/sqrt(KJ), within 1 %."""
    ctl = controller(**{'gains.k': k, 'gains.p': p})
    run = fly(ctl, J_DIAG, Rotation.from_rotvec([0.002, 0.0, 0.0]), 60.0, rate_hz=50.0)
    sigma_x = np.array([t.sigma_br[0] for _, _, t in run])
    poles = discrete_poles(sigma_x, 0.02)
    omega_n = math.sqrt(abs(poles[0] * poles[1]))
    zeta = -float((poles[0] + poles[1]).real) / (2.0 * omega_n)
    j = 10.0  # J_xx
    assert omega_n == pytest.approx(math.sqrt(k / (4.0 * j)), rel=0.01)
    assert zeta == pytest.approx(p / math.sqrt(k * j), rel=0.01)


def test_contract_gains_are_critically_damped_at_0_1_rad_s() -> None:
    """K = 0.4, P = 2.0, J = 10 (doc/model.md §10): 0.1 rad/s, critically damped."""
    g = CONTROLLER.config_cls().gains
    assert (g.k, g.p) == (0.4, 2.0)
    assert math.sqrt(g.k / (4 * 10.0)) == pytest.approx(0.1)
    assert g.p / math.sqrt(g.k * 10.0) == pytest.approx(1.0)


@pytest.mark.parametrize('ki', [0.0, 0.01, 0.05])
def test_lyapunov_rate_is_minus_p_s_squared(ki: float) -> None:
    """With the minus sign in (ω_R − K_I z)^×: V̇ = −P |δω + K_I z|² at any state, with large
    wheel momentum (reference at rest, the wheels exerting L_r on the body)."""
    gains = GainParams(k=0.4, p=2.0, ki=ki)
    j = np.reshape([10.0, 0.2, -0.1, 0.2, 11.0, 0.1, -0.1, 0.1, 9.0], (3, 3))
    rng = np.random.default_rng(8)
    for _ in range(50):
        sigma = rng.uniform(-0.5, 0.5, 3)
        rate = rng.uniform(-0.05, 0.05, 3)
        h = rng.uniform(-20.0, 20.0, 3)  # N·m·s: several wheels near full speed
        integral = rng.uniform(-3.0, 3.0, 3)
        torque = feedback_torque(gains, j, sigma, rate, np.zeros(3), np.zeros(3), h, integral)
        j_rate_dot = -np.cross(rate, j @ rate + h) + torque  # J δω̇ (ḣ exerts −(−L_r))
        z = gains.k * integral + j @ rate
        s = rate + ki * z
        v_dot = s @ (j_rate_dot + gains.k * sigma)
        assert v_dot == pytest.approx(-gains.p * (s @ s), rel=1e-9, abs=1e-18)



@pytest.mark.parametrize('ki', [0.0, 0.01])
def test_coupled_wheels_lyapunov_rate_with_the_response_inertia(ki: float) -> None:
    """Coupled wheels: the body answers the motor torques with [I_RW] = J − Σ I_i â_i â_iᵀ
    ([I_RW] ω̇ = L_r − ω × (J ω + h)); the law with [I_RW] in z, the feed-forward and V keeps
    V̇ = −P |δω + K_I z|², here with a reference turning and accelerating."""
    gains = GainParams(k=0.4, p=2.0, ki=ki)
    j = np.reshape([10.0, 0.2, -0.1, 0.2, 11.0, 0.1, -0.1, 0.1, 9.0], (3, 3))
    inertias = [0.5, 0.3, 0.4, 0.2]  # large rotors, so that [I_RW] differs visibly from J
    ctl = controller(PYRAMID, inertia=j.ravel().tolist(), wheel_inertias=inertias,
                     coupled_wheels=True)
    g = np.array(PYRAMID).reshape(4, 3)
    j_rw = j - sum(i * np.outer(a, a) for i, a in zip(inertias, g, strict=True))
    np.testing.assert_allclose(ctl.config.response_inertia, j_rw, rtol=0, atol=1e-14)
    rng = np.random.default_rng(9)
    for _ in range(50):
        sigma, rate = rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.05, 0.05, 3)
        rate_ref, accel_ref = rng.uniform(-0.03, 0.03, 3), rng.uniform(-0.002, 0.002, 3)
        h, integral = rng.uniform(-20.0, 20.0, 3), rng.uniform(-3.0, 3.0, 3)
        torque = feedback_torque(gains, j, sigma, rate, rate_ref, accel_ref, h, integral, j_rw)
        # δω̇ in the body frame: ω̇ − (ω̇_R − ω × ω_R), ω̇ from the coupled body
        rate_dot = np.linalg.solve(j_rw, torque - np.cross(rate, j @ rate + h))
        delta_dot = rate_dot - (accel_ref - np.cross(rate, rate_ref))
        z = gains.k * integral + j_rw @ (rate - rate_ref)
        s = rate - rate_ref + ki * z
        v_dot = s @ (j_rw @ delta_dot + gains.k * sigma)
        assert v_dot == pytest.approx(-gains.p * (s @ s), rel=1e-9, abs=1e-18)


def test_coupled_wheels_need_inertias_small_against_the_body() -> None:
    """coupled_wheels without wheel_inertias, or with rotors J cannot contain, is refused."""
    from rw_ros.params.errors import ParameterError

    with pytest.raises(ParameterError, match='wheel_inertias'):
        controller(PYRAMID, coupled_wheels=True)
    with pytest.raises(ParameterError, match='positive definite'):
        controller(PYRAMID, coupled_wheels=True, wheel_inertias=[10.0] * 4)
    fixed = controller(PYRAMID, wheel_inertias=[0.5] * 4)
    np.testing.assert_array_equal(fixed.config.response_inertia, np.reshape(J_DIAG, (3, 3)))

def test_lyapunov_function_decreases_along_a_frictionless_run() -> None:
    """V never increases along a closed-loop run with integral action (no friction)."""
    ctl = controller(**{'gains.ki': 0.01})
    run = fly(ctl, J_DIAG, Rotation.from_rotvec([0.5, -0.8, 0.3]), 200.0,
              initial_rate=(0.01, -0.02, 0.005))
    v = np.array([t.lyapunov for _, _, t in run])
    assert v[-1] < 1e-3 * v[0]
    assert np.all(np.diff(v) <= 1e-12 * v[0])


def test_gyroscopic_sign_matters_with_wheel_momentum() -> None:
    """The law's V̇ with the minus sign does not depend on h; with Basilisk's plus sign it does
    (so the test above would catch a sign flip)."""
    gains = GainParams(k=0.4, p=2.0, ki=0.05)
    j = np.diag([10.0, 11.0, 9.0])
    sigma, rate, integral = np.array([0.1, -0.2, 0.05]), np.array([0.01, 0.0, -0.02]), np.ones(3)
    z = gains.k * integral + j @ rate
    s = rate + gains.ki * z
    for h in (np.zeros(3), np.array([10.0, -5.0, 3.0])):
        torque = feedback_torque(gains, j, sigma, rate, np.zeros(3), np.zeros(3), h, integral)
        v_dot = s @ (-np.cross(rate, j @ rate + h) + torque + gains.k * sigma)
        assert v_dot == pytest.approx(-gains.p * s @ s, rel=1e-9)
        plus = torque + 2.0 * np.cross(gains.ki * z, j @ rate + h)  # α = ω_R + K_I z
        v_dot_plus = s @ (-np.cross(rate, j @ rate + h) + plus + gains.k * sigma)
        if h.any():
            assert abs(v_dot_plus - v_dot) > 1e-3 * abs(v_dot)


def test_allocation_three_orthogonal_wheels() -> None:
    """G = I: u = −L_r exactly."""
    ctl = controller()
    u, scale = ctl.allocate([0.01, -0.02, 0.03], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(u, [-0.01, 0.02, -0.03], rtol=1e-15)
    assert scale == 1.0


def test_allocation_four_pyramid_wheels_by_hand() -> None:
    """G Gᵀ = (4/3) I for the pyramid, so G⁺ = ¾ Gᵀ: hand-computed cases."""
    ctl = controller(PYRAMID)
    u, _ = ctl.allocate([0.0, 0.0, 0.04], [0.0] * 4)
    np.testing.assert_allclose(u, [-0.75 * C * 0.04] * 4, rtol=1e-12)  # −0.01732 each
    u, _ = ctl.allocate([0.02, 0.0, 0.0], [0.0] * 4)
    np.testing.assert_allclose(u, [-0.75 * S * 0.02, 0.0, 0.75 * S * 0.02, 0.0], atol=1e-17)
    g = np.reshape(PYRAMID, (4, 3)).T
    torque = np.array([0.003, -0.007, 0.011])
    u, _ = ctl.allocate(torque, [0.0] * 4)
    np.testing.assert_allclose(-g @ u, torque, rtol=1e-12)  # what the wheels exert is L_r
    assert np.linalg.norm(u) == pytest.approx(0.75 * np.linalg.norm(g.T @ torque), rel=1e-12)


@pytest.mark.parametrize('axes', [ORTHOGONAL, PYRAMID])
def test_scaling_keeps_the_direction(axes: list[float]) -> None:
    """A torque beyond the limits: u scaled by one factor, the largest at its limit, the body
    torque parallel to the request."""
    n = len(axes) // 3
    ctl = controller(axes, wheel_max_torque=[0.05] * n)
    torque = np.array([0.3, -0.1, 0.2])
    u, scale = ctl.allocate(torque, [0.0] * n)
    g = np.reshape(axes, (n, 3)).T
    assert scale < 1.0
    assert np.max(np.abs(u)) == pytest.approx(0.05, rel=1e-12)
    exerted = -g @ u
    np.testing.assert_allclose(exerted, scale * torque, rtol=1e-12)
    assert np.linalg.norm(np.cross(exerted, torque)) < 1e-15


def test_the_attitude_first_and_the_null_space_term_within_its_margin() -> None:
    """Wheels full of stored momentum: the null-space term alone asks more than the limits.
    The body torque is exerted whole (scale 1), the null-space term scaled to the margin: one
    wheel exactly at its limit, none beyond; with a request that fits, the sum unchanged; with
    an attitude torque beyond the limits, that scaled and the null-space term dropped."""
    limit = 0.05
    ctl = controller(PYRAMID, wheel_inertias=[0.031] * 4, wheel_max_torque=[limit] * 4,
                     **{'null_space.speed': 50.0, 'null_space.gain': 0.1})
    g = np.reshape(PYRAMID, (4, 3)).T
    full = np.array([670.0, -670.0, 670.0, -670.0])
    torque = np.array([0.01, -0.02, 0.005])
    u, scale = ctl.allocate(torque, full)
    assert scale == 1.0
    np.testing.assert_allclose(-g @ u, torque, rtol=1e-12)
    assert np.max(np.abs(u)) == pytest.approx(limit, rel=1e-12)
    attitude = -np.linalg.pinv(g) @ torque
    n = u - attitude  # what the speed management got: along the null space, towards the bias
    null = np.array([1.0, -1.0, 1.0, -1.0]) / 2.0
    assert np.linalg.norm(g @ n) < 1e-15 and null @ n < 0.0
    near = np.array([52.0, -49.0, 51.0, -50.5])  # a small null-space term: it fits whole
    u_near, _ = ctl.allocate(torque, near)
    alone = ctl.allocate(np.zeros(3), near)[0]
    np.testing.assert_allclose(u_near, attitude + alone, rtol=1e-12, atol=1e-18)
    big = np.array([0.3, -0.1, 0.2])
    u_big, scale_big = ctl.allocate(big, full)
    np.testing.assert_allclose(-g @ u_big, scale_big * big, rtol=1e-12)
    assert scale_big < 1.0 and np.max(np.abs(u_big)) == pytest.approx(limit, rel=1e-12)


def test_null_space_term_exerts_no_torque_and_moves_speeds_to_the_bias() -> None:
    """n = −k_n N Nᵀ I_w (Ω − Ω_b): zero body torque to rounding; integrated on ideal wheels it
    takes the null-space part of the speeds to the bias."""
    ctl = controller(PYRAMID, wheel_inertias=[0.031] * 4,
                     **{'null_space.speed': 50.0, 'null_space.gain': 0.1})
    g = np.reshape(PYRAMID, (4, 3)).T
    speeds = np.array([20.0, -70.0, 65.0, -5.0])
    h_start = 0.031 * g @ speeds
    distance = []
    for _ in range(1000):  # 100 s at 10 Hz, zero attitude torque
        u, _ = ctl.allocate(np.zeros(3), speeds)
        assert np.linalg.norm(g @ u) < 1e-16
        speeds = speeds + u / 0.031 * 0.1
        distance.append(np.linalg.norm(speeds - 50.0 * np.sign(speeds)))
    np.testing.assert_allclose(0.031 * g @ speeds, h_start, atol=1e-13)  # body momentum kept
    assert np.all(np.diff(distance) <= 1e-12)
    # the null-space part of (Ω − Ω_b) decays as e^(−k_n t): e^(−10) after 100 s
    null = np.array([1.0, -1.0, 1.0, -1.0]) / 2.0
    assert abs(null @ (speeds - 50.0 * np.sign(speeds))) < 1e-3


def test_a_270_degree_error_is_corrected_the_short_way() -> None:
    """A target 270° about z is −90°: the shadow set turns the body the short way."""
    target = Rotation.from_rotvec([0.0, 0.0, math.radians(270.0)])
    for flat in ({}, {'max_slew_rate': 0.02}):
        ctl = controller(target_attitude=target.as_quat().tolist(), **flat)
        run = fly(ctl, J_DIAG, Rotation.identity(), 200.0, rate_hz=10.0)
        assert run[0][2].error_deg == pytest.approx(90.0)
        assert np.linalg.norm(run[0][2].sigma_br) <= 1.0
        # σ_BR is from the reference: the target for a step, the start attitude for a slew
        assert mrp_angle_deg(run[0][2].sigma_br) == pytest.approx(0.0 if flat else 90.0)
        turned_deg = np.degrees(np.cumsum([r[2] for _, r, _ in run]) * 0.1)  # about z
        assert turned_deg.min() == pytest.approx(-90.0, abs=10.0)  # −90°, the short way
        assert turned_deg.max() < 1.0  # never the long way round (+270°)
        assert run[-1][2].error_deg < 0.05


def test_slew_profile_trapezoid() -> None:
    """The reference's angle, rate and acceleration: trapezoid, triangle, constant rate."""
    angle, rate, accel = math.pi / 2, 0.035, 0.00175
    t_acc = rate / accel
    total = angle / rate + t_acc
    assert slew_profile(angle, rate, accel, t_acc / 2) == pytest.approx(
        (0.5 * accel * (t_acc / 2) ** 2, accel * t_acc / 2, accel))
    assert slew_profile(angle, rate, accel, total / 2)[1:] == (rate, 0.0)
    assert slew_profile(angle, rate, accel, total / 2)[0] == pytest.approx(angle / 2)
    assert slew_profile(angle, rate, accel, total + 1.0) == (angle, 0.0, 0.0)
    assert slew_profile(angle, rate, accel, total - 1e-9)[0] == pytest.approx(angle)
    t_peak = math.sqrt(0.1 / accel)  # a triangle: too short to reach the rate limit
    short = slew_profile(0.1, rate, accel, 1.5 * t_peak)
    assert short == pytest.approx((0.1 - 0.5 * accel * (0.5 * t_peak) ** 2,
                                   accel * 0.5 * t_peak, -accel))
    assert slew_profile(angle, rate, 0.0, 10.0) == pytest.approx((0.35, rate, 0.0))


def test_slew_follows_the_eigenaxis_at_the_rate_limit() -> None:
    """With max_slew_rate the reference turns about the eigenaxis at that rate and stops on
    the target; the body follows it."""
    axis = np.array([1.0, 1.0, 1.0]) / math.sqrt(3.0)
    target = Rotation.from_rotvec(axis * math.pi / 2)
    ctl = controller(target_attitude=target.as_quat().tolist(), max_slew_rate=0.05)
    run = fly(ctl, [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0], Rotation.identity(),
              120.0, rate_hz=10.0)
    for t, _, tick in run:
        ref = Rotation.from_quat(tick.reference_xyzw)
        expected = Rotation.from_rotvec(axis * min(0.05 * t, math.pi / 2))
        assert (ref.inv() * expected).magnitude() < 1e-9
    assert run[-1][2].error_deg < 0.1  # the rate steps at the end: it overshoots, then settles


def test_integral_is_clamped_component_wise() -> None:
    """∫σ dt is held at ±integral_limit and flagged."""
    ctl = controller(**{'gains.ki': 0.01, 'gains.integral_limit': 0.05})
    attitude = Rotation.from_rotvec([0.4, -0.4, 0.0]).as_quat()
    clamped = [ctl.tick(k * 0.1, attitude, [0.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3)
               for k in range(20)]
    assert not clamped[0].integral_clamped and clamped[-1].integral_clamped
    sigma = clamped[0].sigma_br
    # the integral term: −P K_I K ∫σ with ∫σ = (0.05, −0.05, 0)
    torque_pd = feedback_torque(ctl.config.gains, np.diag([10.0, 12.0, 8.0]), sigma, np.zeros(3),
                                np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3))
    np.testing.assert_allclose(clamped[-1].control_torque_body - torque_pd,
                               -2.0 * 0.01 * 0.4 * np.array([0.05, -0.05, 0.0]), atol=1e-15)


@pytest.mark.parametrize('angle_deg, grows', [(4.0, False), (2.0, True)])
def test_integral_band_holds_the_integral_outside_it(angle_deg: float, grows: bool) -> None:
    """gains.integral_band 3°: at a 4° error ∫σ dt stays at zero and the torque is the PD
    law's; at 2° it grows by σ dt each tick, as with no band (integral separation, §10)."""
    attitude = Rotation.from_rotvec(math.radians(angle_deg) * np.array([0.6, -0.8, 0.0]))
    flat = {'gains.ki': 0.01}
    banded = controller(**flat, **{'gains.integral_band': math.radians(3.0)})
    free = controller(**flat)
    ticks = [[ctl.tick(k * 0.1, attitude.as_quat(), [0.0] * 3, [0.0] * 3, [0.0] * 3)
              for k in range(20)] for ctl in (banded, free)]
    sigma = ticks[0][0].sigma_br
    j = np.diag([10.0, 12.0, 8.0])
    pd = feedback_torque(banded.config.gains, j, sigma, np.zeros(3), np.zeros(3), np.zeros(3),
                         np.zeros(3), np.zeros(3))
    integral = 19 * 0.1 * sigma  # 19 steps of 0.1 s after the first tick
    if grows:
        np.testing.assert_array_equal(ticks[0][-1].control_torque_body,
                                      ticks[1][-1].control_torque_body)
        np.testing.assert_allclose(ticks[0][-1].control_torque_body - pd,
                                   -2.0 * 0.01 * 0.4 * integral, atol=1e-15)
    else:
        np.testing.assert_array_equal(ticks[0][-1].control_torque_body, pd)
        assert not np.allclose(ticks[1][-1].control_torque_body, pd)


def test_current_mode_divides_by_the_torque_constants() -> None:
    """command_mode current: each command is u_i / K_t,i, A."""
    ctl = controller(command_mode='current', wheel_torque_constants=[0.029, 0.05, 0.1])
    tick = ctl.tick(0.0, Rotation.from_rotvec([0.01, 0.02, -0.03]).as_quat(), [0.0] * 3,
                    [0.0] * 3, [0.0] * 3)
    np.testing.assert_allclose(tick.commands, tick.motor_torque_nm / [0.029, 0.05, 0.1])


def test_lyapunov_value() -> None:
    """V at a known state."""
    gains = GainParams(k=0.4, p=2.0, ki=0.1)
    v = lyapunov(gains, np.eye(3) * 10.0, np.array([0.1, 0.0, 0.0]), np.array([0.0, 0.01, 0.0]),
                 np.array([1.0, 0.0, 0.0]))
    z = np.array([0.4, 0.1, 0.0])
    assert v == pytest.approx(0.5 * 10 * 1e-4 + 0.8 * math.log1p(0.01) + 0.05 * z @ z)


def test_runtime_changes_keep_a_target_from_a_message() -> None:
    """A gain change keeps the target set by a message; structural changes are refused."""
    ctl = controller()
    target = Rotation.from_rotvec([0.0, 0.3, 0.0])
    assert ctl.set_target(target.as_quat().tolist())
    assert not ctl.set_target([0.0, 0.0, 0.0, 0.0]) and not ctl.set_target([float('nan')] * 4)
    ctl.update_config(CONTROLLER.replace(ctl.config, {'gains.k': 0.8}))
    assert (ctl.target.inv() * target).magnitude() < 1e-12 and ctl.config.gains.k == 0.8
    new = Rotation.from_rotvec([0.1, 0.0, 0.0])
    ctl.update_config(CONTROLLER.replace(ctl.config, {'target_attitude':
                                                      new.as_quat().tolist()}))
    assert (ctl.target.inv() * new).magnitude() < 1e-12
    with pytest.raises(Exception, match='read-only'):
        CONTROLLER.replace(ctl.config, {'control_rate': 20.0})


def _ticks(ctl: AttitudeController, attitude: np.ndarray, rate: list[float],
           speeds: list[float], n: int = 20) -> list:
    return [ctl.tick(k * 0.1, attitude, rate, [0.0] * 3, speeds) for k in range(n)]


@pytest.mark.parametrize('anti_windup', ['conditional', 'none'])
def test_conditional_integration_holds_what_deepens_a_torque_saturation(anti_windup: str
                                                                        ) -> None:
    """Issue 25.3: K σ far above wheel_max_torque, the body at rest: the integral's step
    −P K_I K σ dt points along the saturated torque, so it is held (none: it grows); the
    torque is then the PD law's, scaled."""
    flat = {'gains.ki': 0.01, 'wheel_max_torque': [0.01] * 3, 'gains.anti_windup': anti_windup}
    ctl = controller(**flat)
    attitude = Rotation.from_rotvec([0.4, -0.4, 0.0]).as_quat()
    ticks = _ticks(ctl, attitude, [0.0] * 3, [0.0] * 3)
    assert all(t.saturated for t in ticks)
    pd = _ticks(controller(**dict(flat, **{'gains.ki': 0.0})), attitude, [0.0] * 3, [0.0] * 3)
    if anti_windup == 'conditional':
        assert np.all(ctl._integral == 0.0)
        np.testing.assert_allclose(ticks[-1].control_torque_body, pd[-1].control_torque_body,
                                   rtol=0, atol=1e-15)
    else:
        np.testing.assert_allclose(ctl._integral, 1.9 * ticks[0].sigma_br, rtol=1e-12)


def test_conditional_integration_lets_the_integral_relieve_a_saturation() -> None:
    """The damping term dominates and saturates against the attitude term: the integral's step
    (along −σ) works against the saturation, so it proceeds as without anti-windup."""
    flat = {'gains.ki': 0.01, 'wheel_max_torque': [0.01] * 3}
    attitude = Rotation.from_rotvec([0.02, 0.0, 0.0]).as_quat()
    rate = [-0.05, 0.0, 0.0]  # −P ω = +0.1 N·m against −K σ ≈ −0.002 N·m
    on = controller(**flat)
    off = controller(**flat, **{'gains.anti_windup': 'none'})
    a, b = _ticks(on, attitude, rate, [0.0] * 3), _ticks(off, attitude, rate, [0.0] * 3)
    assert all(t.saturated for t in a)
    assert on._integral[0] > 0.0
    np.testing.assert_array_equal(on._integral, off._integral)
    np.testing.assert_array_equal(a[-1].commands, b[-1].commands)


@pytest.mark.parametrize(('speed', 'held'), [(680.0, True), (679.0, False), (-680.0, False)])
def test_conditional_integration_holds_while_a_wheel_is_at_its_max_speed(speed: float,
                                                                         held: bool) -> None:
    """A wheel at wheel_max_speed that the law pushes on cannot deliver its torque: that
    integral component is held. Below the limit, or pushed back from it, it integrates."""
    flat = {'gains.ki': 0.01, 'wheel_max_speed': [680.0] * 3}
    attitude = Rotation.from_rotvec([0.1, 0.0, 0.0]).as_quat()  # u_1 = K σ_x > 0
    ctl = controller(**flat)
    ticks = _ticks(ctl, attitude, [0.0] * 3, [speed, 0.0, 0.0])
    assert not any(t.saturated for t in ticks)  # the torque itself is within its limit
    assert ticks[-1].motor_torque_nm[0] > 0.0
    assert (ctl._integral[0] == 0.0) == held
    assert ctl._integral[1] == ctl._integral[2] == 0.0
