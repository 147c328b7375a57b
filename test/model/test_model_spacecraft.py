"""The spacecraft rigid body (doc/model.md §9): closed forms (a)–(c), momentum, silent wheels."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rw_ros.model import Wheel, config_from_flat
from rw_ros.model.spacecraft import SPACECRAFT, Spacecraft

J_TILTED = [10.0, 0.2, -0.1, 0.2, 11.0, 0.1, -0.1, 0.1, 9.0]


def body(inertia: list[float], wheels: tuple[str, ...] = ('/rw1',), **flat: object) -> Spacecraft:
    """A spacecraft from flat parameters."""
    return Spacecraft(SPACECRAFT.from_flat({'inertia': inertia, 'wheels': list(wheels),
                                            **flat}))


def kinetic_energy(inertia: list[float], rate: np.ndarray) -> float:
    """½ ωᵀ J ω, J."""
    return 0.5 * float(rate @ np.reshape(inertia, (3, 3)) @ rate)


def test_a_wheel_spin_up_turns_the_body_the_other_way() -> None:
    """(a) One wheel spun from rest to Ω: the body turns at ω = −J⁻¹ I Ω â."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    wheel = Wheel(config_from_flat({'model': 'ideal', 'wheel.axis': tuple(axis.tolist()),
                                    'wheel.inertia': 0.031}), '/rw1')
    sc = body(J_TILTED)
    out = wheel.initial_output()
    sc.wheel_wrench('/rw1', 0.0, out.wrench_torque_body)
    sc.wheel_momentum('/rw1', 0.0, out.momentum_body)
    wheel.set_command('torque', 0.05)
    for k in range(1, 501):  # 5 s of spin-up, then 1 s of coast
        if k == 401:
            wheel.set_command('torque', 0.0)
        out = wheel.advance(10)
        sc.wheel_wrench('/rw1', k / 100, out.wrench_torque_body)
        sc.wheel_momentum('/rw1', k / 100, out.momentum_body)
        state = sc.advance(k / 100)
    omega_wheel = 0.05 * 4.0 / 0.031
    assert wheel.speed_rad_s == pytest.approx(omega_wheel, rel=1e-12)
    expected = -np.linalg.solve(np.reshape(J_TILTED, (3, 3)), 0.031 * omega_wheel * axis)
    # the body turned a little, so compare in body frame the relative momentum balance
    np.testing.assert_allclose(state.rate_body_rad_s, expected, rtol=1e-3)
    # exactly: the inertial total stays zero, and J ω + h = 0 in body frame
    np.testing.assert_allclose(state.momentum_inertial, 0.0, atol=1e-15)
    j = np.reshape(J_TILTED, (3, 3))
    np.testing.assert_allclose(j @ state.rate_body_rad_s + state.wheel_momentum_body, 0.0,
                               atol=1e-14)


def test_a_principal_axis_spin_up_exact() -> None:
    """(a) along a principal axis the body rate is exactly −I Ω / J_aa at every stamp."""
    wheel = Wheel(config_from_flat({'model': 'ideal', 'wheel.axis': (0.0, 1.0, 0.0)}), '/rw1')
    sc = body([10.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 8.0])
    out = wheel.initial_output()
    sc.wheel_wrench('/rw1', 0.0, out.wrench_torque_body)
    sc.wheel_momentum('/rw1', 0.0, out.momentum_body)
    wheel.set_command('torque', 0.08)
    for k in range(1, 301):
        out = wheel.advance(10)
        sc.wheel_wrench('/rw1', k / 100, out.wrench_torque_body)
        sc.wheel_momentum('/rw1', k / 100, out.momentum_body)
        state = sc.advance(k / 100)
        np.testing.assert_allclose(state.rate_body_rad_s,
                                   [0.0, -0.031 * wheel.speed_rad_s / 12.0, 0.0], atol=1e-15)


def test_b_principal_axis_spin_is_kept() -> None:
    """(b) Torque-free, h = 0, ω along a principal axis: ω is kept."""
    sc = body([10.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 8.0], initial_rate=[0.0, 0.0, 0.3])
    for k in range(1, 10001):
        state = sc.advance(k / 100)
    np.testing.assert_allclose(state.rate_body_rad_s, [0.0, 0.0, 0.3], rtol=1e-12, atol=1e-15)
    expected = Rotation.from_rotvec([0.0, 0.0, 0.3 * 100.0])
    assert (Rotation.from_quat(state.attitude_xyzw).inv() * expected).magnitude() < 1e-9


def test_c_intermediate_axis_tumbles_with_momentum_and_energy_kept() -> None:
    """(c) About the intermediate axis it tumbles while |H| and ½ωᵀJω stay constant."""
    inertia = [10.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 8.0]  # x is intermediate
    rate0 = np.array([0.5, 1e-2, 1e-2])
    sc = body(inertia, initial_rate=rate0.tolist())
    h0, e0 = None, kinetic_energy(inertia, rate0)
    h_norm = float(np.linalg.norm(np.reshape(inertia, (3, 3)) @ rate0))
    lowest = 1.0
    for k in range(1, 12001):  # 120 s at 100 Hz
        state = sc.advance(k / 100)
        if h0 is None:
            h0 = state.momentum_inertial
        lowest = min(lowest, float(state.rate_body_rad_s[0]))
        assert kinetic_energy(inertia, state.rate_body_rad_s) == pytest.approx(e0, rel=1e-9)
        assert np.linalg.norm(state.momentum_inertial) == pytest.approx(h_norm, rel=1e-12)
    assert lowest < -0.45  # ω_x reversed: the Dzhanibekov flip
    np.testing.assert_allclose(state.momentum_inertial, h0, atol=1e-12)


def feed_cycle(sc: Spacecraft, wheel: Wheel, ns: str, k: int) -> None:
    """One telemetry cycle of a wheel into the spacecraft, stamped k/100 s."""
    out = wheel.advance(10) if k > 0 else wheel.initial_output()
    sc.wheel_wrench(ns, k / 100, out.wrench_torque_body)
    sc.wheel_momentum(ns, k / 100, out.momentum_body)


def test_silent_wheel_exerts_nothing_is_flagged_and_comes_back() -> None:
    """A wheel silent past wheel_timeout is flagged and exerts nothing; when heard again, a
    restarted wheel (new momentum) does not make the body rate jump, and the loop goes on."""
    cfg = {'model': 'ideal', 'wheel.axis': (0.0, 0.0, 1.0)}
    w1, w2 = Wheel(config_from_flat(cfg), '/rw1'), Wheel(config_from_flat(cfg), '/rw2')
    sc = body([10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0], ('/rw1', '/rw2'),
              wheel_timeout=0.2)
    w1.set_command('torque', 0.01)
    w2.set_command('torque', 0.02)
    for k in range(0, 101):
        feed_cycle(sc, w1, '/rw1', k)
        feed_cycle(sc, w2, '/rw2', k)
        if k:
            state = sc.advance(k / 100)
    assert state.wheels_heard == ('/rw1', '/rw2') and state.wheels_timed_out == ()
    w1.set_command('torque', 0.0)
    rate_silent = None
    for k in range(101, 201):  # /rw2 silent for 1 s (its node was killed)
        feed_cycle(sc, w1, '/rw1', k)
        ready = sc.ready_time_s(now_s=k / 100)  # as the node paces itself on its clock
        # it waits for /rw2 until wheel_timeout has passed, then goes on without it
        assert ready == pytest.approx(1.0 if k <= 120 else k / 100)
        state = sc.advance(ready)
        if k > 125:
            assert state.wheels_timed_out == ('/rw2',)
            rate_silent = rate_silent if rate_silent is not None else state.rate_body_rad_s
            np.testing.assert_allclose(state.rate_body_rad_s, rate_silent, atol=1e-15)
    assert state.wheels_heard == ('/rw1',)
    w2 = Wheel(config_from_flat(cfg), '/rw2')  # restarted: at rest again
    w2.set_command('torque', -0.02)
    before = state.rate_body_rad_s
    feed_cycle(sc, w2, '/rw2', 200)  # cycle 0 of the new node, stamped now
    np.testing.assert_allclose(sc.state().rate_body_rad_s, before, atol=1e-15)
    for k in range(201, 301):
        feed_cycle(sc, w1, '/rw1', k)
        feed_cycle(sc, w2, '/rw2', k)  # the new node's cycle k − 200, on the same clock
        state = sc.advance(k / 100)
    assert state.wheels_heard == ('/rw1', '/rw2') and state.wheels_timed_out == ()
    # over the last second only /rw2 exerted a torque, +0.02 N·m on the body about z
    assert state.rate_body_rad_s[2] - before[2] == pytest.approx(0.02 / 10.0, rel=1e-9)


def test_refused_messages_are_counted_and_change_nothing() -> None:
    """Non-finite values, unknown wheels and stale stamps are refused and counted."""
    sc = body(J_TILTED, initial_rate=[0.01, 0.0, 0.0])
    assert sc.wheel_momentum('/rw1', 0.0, [0.0, 0.0, 0.0])
    assert sc.wheel_wrench('/rw1', 0.0, [0.0, 0.0, 0.0])
    assert not sc.wheel_wrench('/rw1', 0.0, [0.0, 0.0, 0.0])  # stale
    assert not sc.wheel_wrench('/rw1', 0.01, [float('nan'), 0.0, 0.0])
    assert not sc.wheel_momentum('/rw9', 0.01, [0.0, 0.0, 0.0])
    assert not sc.wheel_momentum('/rw1', float('inf'), [0.0, 0.0, 0.0])
    assert not sc.set_external_torque([0.0, float('inf'), 0.0])
    assert not sc.wheel_momentum('/rw1', 0.01, [0.0, 0.0])
    assert sc.state().rejected_messages == 6
    np.testing.assert_allclose(sc.advance(0.01).rate_body_rad_s[0], 0.01, rtol=1e-6)


def test_external_torque_is_held_and_integrated() -> None:
    """A held external torque about a principal axis spins the body up linearly."""
    sc = body([10.0, 0.0, 0.0, 0.0, 12.0, 0.0, 0.0, 0.0, 8.0])
    assert sc.set_external_torque([0.0, 0.0, 0.04])
    for k in range(1, 501):
        state = sc.advance(k / 100)
    np.testing.assert_allclose(state.rate_body_rad_s, [0.0, 0.0, 0.04 * 5.0 / 8.0], atol=1e-15)
    np.testing.assert_allclose(state.accel_body_rad_s2, [0.0, 0.0, 0.005], atol=1e-12)
    np.testing.assert_allclose(state.momentum_inertial, [0.0, 0.0, 0.2], atol=1e-14)


def test_wheels_on_offset_grids_conserve_momentum() -> None:
    """Live wheels start at different instants, so their stamps interleave: stepping to
    `ready_time_s()` after every message still applies each message once, and the total
    momentum stays zero to rounding."""
    axes = [(1.0, 0.0, 0.0), (0.0, 0.6, 0.8)]
    wheels = [Wheel(config_from_flat({'model': 'near_ideal', 'wheel.axis': a,
                                      'friction.coulomb': 0.002}), f'/rw{i + 1}')
              for i, a in enumerate(axes)]
    for w, torque in zip(wheels, (0.03, -0.05), strict=True):
        w.set_command('torque', torque)
    sc = body(J_TILTED, ('/rw1', '/rw2'))
    offsets = (0.0, 0.0037)  # s: the second node started 3.7 ms later
    steps = 0
    for k in range(0, 300):
        for ns, w, off in zip(('/rw1', '/rw2'), wheels, offsets, strict=True):
            out = w.advance(10) if k else w.initial_output()
            sc.wheel_wrench(ns, off + k / 100, out.wrench_torque_body)
            sc.wheel_momentum(ns, off + k / 100, out.momentum_body)
            ready = sc.ready_time_s()
            if ready > sc.time_s:
                sc.advance(ready)
                steps += 1
    state = sc.state()
    assert steps > 500  # two steps per period: the grids interleave
    np.testing.assert_allclose(state.momentum_inertial, 0.0, atol=1e-14)
    h = state.wheel_momentum_body
    assert np.linalg.norm(h) > 0.1
    np.testing.assert_allclose(np.reshape(J_TILTED, (3, 3)) @ state.rate_body_rad_s + h, 0.0,
                               atol=1e-14)


def _imbalanced_flight(coupling: str, scale: float, duration_s: float,
                       physics_rate_hz: float = 1000.0, **flat: object
                       ) -> tuple[np.ndarray, float, float]:
    """A seed-imbalance wheel off the centre of mass, at 300 rad/s, on a body at rest, its
    telemetry at 100 Hz: (body rates per cycle, largest drift of the inertial total momentum,
    |H|)."""
    wheel = Wheel(config_from_flat({
        'physics_rate': physics_rate_hz, 'model': 'ideal', 'wheel.axis': (0.0, 0.6, 0.8),
        'wheel.position': (0.1, 0.2, -0.3),
        'wheel.inertia': 0.031, 'wheel.initial_speed': 300.0, 'imbalance.coupling': coupling,
        'imbalance.static': 1.5e-5 * scale, 'imbalance.dynamic': 4e-6 * scale, **flat}), '/rw1')
    sc = body(J_TILTED)
    out = wheel.initial_output()
    sc.wheel_telemetry('/rw1', 0.0, out.wrench_torque_body, out.momentum_body)
    h0 = sc.state().momentum_inertial
    rates, drift = [], 0.0
    for k in range(1, round(duration_s * 100) + 1):
        out = wheel.advance(round(physics_rate_hz / 100.0))
        sc.wheel_telemetry('/rw1', k / 100, out.wrench_torque_body, out.momentum_body)
        state = sc.advance(k / 100)
        rates.append(state.rate_body_rad_s)
        drift = max(drift, float(np.abs(state.momentum_inertial - h0).max()))
    return np.array(rates), drift, float(np.linalg.norm(h0))


@pytest.mark.parametrize('physics_rate_hz', [100.0, 1000.0, 10000.0])
def test_full_imbalance_coupling_conserves_the_total_momentum(physics_rate_hz: float) -> None:
    """Issue 25.5: under imbalance.coupling full the imbalance is internal, so R(q) H stays to
    rounding at any physics rate; simple (an external wrench, Basilisk's simple jitter) lets it
    drift."""
    _, drift_full, size = _imbalanced_flight('full', 1.0, 20.0, physics_rate_hz)
    _, drift_simple, _ = _imbalanced_flight('simple', 1.0, 20.0, physics_rate_hz)
    assert drift_full < 1e-14 * size * 100.0
    assert drift_simple > 1e-4  # N·m·s


def test_full_imbalance_coupling_agrees_with_simple_to_first_order() -> None:
    """The body's response to the imbalance (the rate it adds) is the same under both couplings
    to first order: their difference is second order, a factor ten smaller for a tenth of the
    imbalance, relative to the response."""
    rest, _, _ = _imbalanced_flight('simple', 0.0, 10.0)
    relative = []
    for scale in (1.0, 0.1):
        simple, _, _ = _imbalanced_flight('simple', scale, 10.0)
        full, _, _ = _imbalanced_flight('full', scale, 10.0)
        response = np.abs(simple - rest).max()
        assert response > 1e-6 * scale  # rad/s: the imbalance does turn the body
        relative.append(np.abs(full - simple).max() / response)
    assert relative[0] < 1e-3
    assert relative[1] == pytest.approx(0.1 * relative[0], rel=0.05)
