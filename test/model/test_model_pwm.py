"""The proposed model's PWM mode: a duty d puts d·V_bus on the winding (doc/model.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from model_helpers import make, run, speeds

KT = KE = 0.029  # N·m/A, V·s/rad (the defaults)
INERTIA = 1e-4  # kg·m²: a small rotor, so that the time constant is a tenth of a second


@pytest.mark.parametrize('rate_hz', [1000.0, 10000.0])
@pytest.mark.parametrize(('duty', 'bus_v', 'r_ohm'), [(0.5, 28.0, 1.0), (-0.3, 12.0, 2.5)])
def test_pwm_reaches_the_no_load_speed(duty: float, bus_v: float, r_ohm: float,
                                       rate_hz: float) -> None:
    """No friction, no current limit: ω(t) = (d V_bus/K_e)(1 − e^(−t/τ)), τ = I R/(K_t K_e).

    From doc/model.md §4 with a terminal voltage d V_bus: the winding current is
    i = (d V_bus − K_e ω)/R (τ_d = 0), so I ω̇ = K_t i = (K_t K_e/R)(d V_bus/K_e − ω), a first
    order lag to the no-load speed d V_bus/K_e with τ = I R/(K_t K_e). The model holds each
    step's current at the step's start speed (as the speed loop's), a forward-Euler step whose
    deviation from the exponential is at most ω_∞ h/(2 e τ) (at t = τ); the bound below is a
    little above that, far below what a wrong τ or a wrong no-load speed would give.
    """
    w = make('proposed', rate_hz, wheel__inertia=INERTIA, motor__bus_voltage=bus_v,
             motor__resistance=r_ohm)
    res = w.set_command('pwm', duty)
    assert res.accepted and res.applied == duty and not res.clipped
    tau = INERTIA * r_ohm / (KT * KE)
    w_inf = duty * bus_v / KE
    t, om = speeds(run(w, 8.0 * tau, 1000.0))
    expected = w_inf * (1.0 - np.exp(-t / tau))
    h = 1.0 / rate_hz
    np.testing.assert_allclose(om, expected, rtol=0.0, atol=0.25 * abs(w_inf) * h / tau)
    o = w.advance(round(rate_hz * tau))
    assert o.mode == 'pwm' and o.command == duty
    assert o.speed_rad_s == pytest.approx(w_inf, rel=1e-3)
    # the current of the last step, at its start speed: one step's speed change from the end's
    step_change = abs(w_inf - o.speed_rad_s) * h / tau
    assert o.current_a == pytest.approx((duty * bus_v - KE * o.speed_rad_s) / r_ohm,
                                        abs=1.01 * KE * step_change / r_ohm + 1e-12)


def test_current_limit_clamps_pwm() -> None:
    """At rest d V_bus/R = 14 A is far above I_max = 0.5 A: the current is I_max, flagged, and
    the wheel spins up at K_t I_max / I until the back-EMF brings the current under it."""
    w = make('proposed', wheel__inertia=INERTIA, motor__max_current=0.5)
    w.set_command('pwm', 0.5)
    outs = run(w, 0.1)
    for o in outs[1:]:
        assert o.current_a == 0.5 and 'current' in o.limits
    t, om = speeds(outs)
    np.testing.assert_allclose(om, KT * 0.5 * t / INERTIA, rtol=1e-12, atol=1e-12)
    # above (d V_bus − R I_max)/K_e the winding's own current is below the limit
    o = run(w, 6.0)[-1]
    assert 'current' not in o.limits
    assert o.speed_rad_s == pytest.approx(0.5 * 28.0 / KE, rel=1e-3)


def test_overspeed_limiter_acts_on_pwm() -> None:
    """The overspeed limiter reduces the PWM current above ω_lim: K_t(i_pwm − K_s(ω − ω_lim))
    = 0 settles at ω = (d V_bus/R + K_s ω_lim)/(K_e/R + K_s), below the no-load speed."""
    w_lim, ks = 200.0, 0.05
    w = make('proposed', wheel__inertia=INERTIA, motor__speed_limit=w_lim,
             motor__speed_limit_gain=ks)
    w.set_command('pwm', 0.5)
    o = run(w, 3.0)[-1]
    assert 'speed' in o.limits
    assert o.speed_rad_s == pytest.approx((14.0 + ks * w_lim) / (KE + ks), rel=1e-6)


def test_pwm_duty_is_clipped_and_needs_the_motor() -> None:
    """A duty beyond ±1 is clipped to it and counted; the ideal models have no winding."""
    w = make('proposed')
    res = w.set_command('pwm', -1.5)
    assert res.accepted and res.clipped and res.applied == -1.0
    assert not make('near_ideal').set_command('pwm', 0.5).accepted
    assert not w.set_command('pwm', math.nan).accepted
