"""Issue 25.3, the integral's anti-windup in the closed loop (`gains.anti_windup`,
`gains.integral_band`, doc/model.md §10): a saturated step, and the issue's two named cases,
each defined here with its parameters.

The issue asks that both named cases "settle monotonically after the slew and faster than
today". Measured: in (a) the saturation ends within 20 s and the overshoot at 250-300 s is the
integral gathered over the 82° approach, with nothing saturated: windup from a large setpoint
change, which the saturation-based conditional integration rightly leaves alone (it settles
at 688 s against 662 s). Integral separation (`gains.integral_band` 2.5°, the integral held
while the error is above the band) settles it at 585 s (10 Hz) / 584 s (100 Hz) against
662 / 663 s, and cuts the largest rise of the error's 10 s window maxima after the approach
from 0.44° to 0.026°. Monotonic it is not at
`ki` 0.01: the linearised loop's integral mode is a complex pair (ζ ≈ 0.76), so the
friction offset left by the PD approach is removed with a small overshoot; at `ki` 0.005
(a real pair) the same band does come down monotonically. In (b), since the allocation gives
the attitude priority, nothing saturates and the integral is not involved; what is left
after the slew are wiggles below 0.1°, the response to the wheels' imbalance (balanced
wheels settle at the slew's end).

Rates: 10 Hz physics and telemetry keep each run at a few seconds of wall time; the cases are
repeated at 100 Hz physics and telemetry (the issue's "several physics rates").
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from offline_helpers import PYRAMID, THREE, variant
from scipy.spatial.transform import Rotation

from rw_ros.model.attitude import ControlOutput
from rw_ros.offline.loop import ClosedLoop, LoopSetup, load_loop, settle_time_s

RATES = {'physics_rate': 10.0, 'publish_rate': 10.0}  # Hz, every wheel
PHYSICS_RATES_HZ = (10.0, 100.0)  # each wheel's physics_rate and publish_rate
BAND = {'gains.integral_band': math.radians(2.5)}  # above the PD law's 2° friction offset
RPM = math.pi / 30.0  # rad/s per rpm
WINDOW_S = 10.0  # "monotonic": the error's maximum over each 10 s window never rises


class Run:
    """One loop run: times and error (1 Hz rows) and what its control ticks said."""

    def __init__(self, setup: LoopSetup, duration_s: float) -> None:
        loop = ClosedLoop(setup)
        self.saturated_s: list[float] = []  # times of the ticks whose torque was scaled
        self.clamped = 0  # ticks with a component of ∫σ dt held at the clamp

        def record(_stamp_ns: int, what: str, value: object) -> None:
            if what == 'control':
                control: ControlOutput = value[0]  # type: ignore[index]
                if control.saturated:
                    self.saturated_s.append(control.time_s)
                self.clamped += control.integral_clamped

        rows = np.array(list(loop.run(duration_s, 1.0, record)))
        self.columns = loop.columns
        self.t = rows[:, 0]
        self.error_deg = rows[:, loop.columns.index('error_deg')]
        self.rows = rows

    def at(self, time_s: float) -> float:
        """The error at a row's time, deg."""
        return float(self.error_deg[np.argmin(np.abs(self.t - time_s))])

    def settle_s(self, threshold_deg: float = 0.01) -> float:
        """First time after which the error stays below the threshold, s."""
        return settle_time_s(self.t, self.error_deg, threshold_deg)

    def window_maxima(self, after_s: float) -> np.ndarray:
        """The error's maximum over each WINDOW_S window from after_s on, deg."""
        e = self.error_deg[self.t >= after_s]
        n = int(WINDOW_S)  # rows are 1 s apart
        return np.array([e[i:i + n].max() for i in range(0, len(e) - n + 1, n)])


def monotonic(maxima: np.ndarray) -> bool:
    """The window maxima never rise."""
    return bool(np.all(np.diff(maxima) <= 0.0))


# ---------------------------------------------------------------- a saturated step
def test_conditional_integration_settles_a_saturated_step_sooner() -> None:
    """The three-wheel loop (friction, K_I 0.01, integral_limit 2.0) asked for a 90° step with
    torques capped at 0.005 N·m, saturated for about 160 s: without anti-windup the integral
    runs into its clamp during the approach and the loop settles late; holding what deepens
    the saturation, it never reaches the clamp and settles over 10 % sooner."""
    runs = {}
    for anti in ('none', 'conditional'):
        runs[anti] = Run(variant(THREE, wheel=RATES, spacecraft={'publish_rate': 10.0},
                                 controller={'gains.anti_windup': anti, 'max_slew_rate': 0.0,
                                             'wheel_max_torque': [0.005] * 3,
                                             'wheel_max_speed': [680.0] * 3}), 700.0)
    assert runs['none'].clamped > 1000 and runs['conditional'].clamped == 0
    assert runs['conditional'].settle_s() < 0.9 * runs['none'].settle_s() < 700.0


# ---------------------------------------------------------------- (a) scenario 6
# Basilisk's scenarioAttitudeFeedbackRW (the issue's "scenario 6"): three wheels on the body
# axes at 100, 200 and 300 rpm, the body at σ_BN = (0.1, 0.2, −0.3) turning at
# (0.001, −0.01, 0.03) rad/s, a step to the inertial target (its inertial3D guidance: no slew).
SCENARIO_6_SIGMA = (0.1, 0.2, -0.3)
SCENARIO_6_RATE_RAD_S = [0.001, -0.01, 0.03]
SCENARIO_6_SPEEDS_RAD_S = (100.0 * RPM, 200.0 * RPM, 300.0 * RPM)


def wheel_rates(rate_hz: float) -> dict:
    """Every wheel's physics and publish rate, Hz."""
    return {'physics_rate': rate_hz, 'publish_rate': rate_hz}


def max_rise(maxima: np.ndarray) -> float:
    """The largest rise from one window maximum to the next, deg (0 if they never rise)."""
    return float(max(0.0, np.max(np.diff(maxima))))


def scenario_6(anti_windup: str, wheel: dict | None = None,
               controller: dict | None = None, rate_hz: float = 10.0) -> LoopSetup:
    """Issue 25.3 (a), "Scenario 6 with friction and ki 0.01, integral_limit 2.0 overshoots
    (0.845° at 300 s after 0.208° at 250 s) and settles below 0.01° only at 672 s".

    Reconstructed as scenario 6's start on the shipped three-wheel satellite
    (config/closed_loop_three_wheels.yaml: J ≈ 10 kg·m², the seed wheels with the shipped
    friction, Coulomb 0.002 N·m, viscous 1e-6, breakaway 0.003; gains K 0.4, P 2, ki 0.01,
    integral_limit 2.0; wheel_max_torque 0.05 N·m). With anti_windup none it gives 0.245° at
    250 s, 0.800° at 300 s and settles at 662 s: the issue's shape and times within 10 s, its
    figures within 0.04°. Basilisk's own spacecraft (J = 900/800/600 kg·m², K 3.5, P 30, HR16
    wheels) with ki 0.01 is still at 13° after 300 s (P K_I J = 270 N·m·s there), and the
    friction presets, inertia, wheel and torque-limit variants tried all stay further off.
    """
    return variant(THREE, wheel={**wheel_rates(rate_hz), **(wheel or {})},
                   spacecraft={'publish_rate': 10.0,
                               'initial_attitude': Rotation.from_mrp(SCENARIO_6_SIGMA)
                               .as_quat().tolist(),
                               'initial_rate': SCENARIO_6_RATE_RAD_S},
                   controller={'gains.anti_windup': anti_windup, 'max_slew_rate': 0.0,
                               'max_slew_accel': 0.0, 'target_attitude': [0.0, 0.0, 0.0, 1.0],
                               'wheel_max_speed': [680.0] * 3, **(controller or {})},
                   speeds=SCENARIO_6_SPEEDS_RAD_S)


def test_scenario_6_with_friction_overshoots_as_the_issue_says() -> None:
    """The reconstruction of (a) with the clamp alone: low at 250 s, about four times higher
    at 300 s, below 0.01° only after 640 s (issue: 0.208°, 0.845°, 672 s). Its torque
    saturates only in the first 20 s of the 82° step, under either anti-windup."""
    none = Run(scenario_6('none'), 700.0)
    assert 0.15 < none.at(250.0) < 0.3
    assert 0.7 < none.at(300.0) < 0.9
    assert 640.0 < none.settle_s() < 700.0
    assert none.saturated_s and max(none.saturated_s) < 20.0
    conditional = Run(scenario_6('conditional'), 30.0)
    assert conditional.saturated_s and max(conditional.saturated_s) < 20.0


def test_scenario_6_overshoots_as_much_with_nothing_saturated_and_no_friction() -> None:
    """The overshoot of (a) is not windup: with torque to spare (wheel_max_torque 10 N·m, no
    tick saturated) and frictionless wheels it is still there (0.14° at 250 s, 0.72° at 300 s),
    and then anti-windup must not act: conditional and none give the same rows, bit for bit.
    It is the unsaturated law: the integral of the 82° approach, turned across the axes by
    its gyroscopic term (ω_R − K_I z) × (J ω + h) with the wheels' stored h (1.2 N·m·s).
    Without the integral the same start comes down monotonically."""
    free = {'wheel.max_torque': 20.0, 'friction.coulomb': 0.0, 'friction.viscous': 0.0,
            'friction.static': 0.0}
    roomy = {'wheel_max_torque': [10.0] * 3}
    none = Run(scenario_6('none', free, roomy), 320.0)
    conditional = Run(scenario_6('conditional', free, roomy), 320.0)
    assert not none.saturated_s and not conditional.saturated_s
    np.testing.assert_array_equal(conditional.rows, none.rows)
    assert 0.1 < none.at(250.0) < 0.2 and 0.6 < none.at(300.0) < 0.8
    assert not monotonic(none.window_maxima(100.0))
    pd = Run(scenario_6('none', free, {**roomy, 'gains.ki': 0.0}), 300.0)
    assert monotonic(pd.window_maxima(20.0)) and pd.at(300.0) < 0.02


# ---------------------------------------------------------------- (b) stored momentum
# The shipped pyramid's wheels with their momentum stored near the 680 rad/s limit, in the
# null space of the axes as the shipped ±50 rad/s are (no net momentum).
STORED_SPEEDS_RAD_S = (670.0, -670.0, 670.0, -670.0)


def stored_momentum(anti_windup: str, controller: dict | None = None,
                    rate_hz: float = 10.0) -> LoopSetup:
    """Issue 25.3 (b), "a case saturated by stored momentum ends at 4.65° after 320 s".

    Reconstructed as the shipped loop (config/closed_loop.yaml: its 90° slew at 2 °/s, friction,
    ki 0.01, integral_limit 2.0) with the wheels at ±670 rad/s. Its null-space term drives them
    towards ±50 rad/s and asks k_n I ΔΩ ≈ 0.38 N·m of wheels limited to 0.05 N·m: the
    allocation scales every torque, the attitude's with it, to about an eighth, for 330 s.
    With anti_windup none the error rebounds to 37.0° after the slew and is at 0.37° at 320 s
    (not the issue's 4.65°: that case could not be found among the stored speeds and sign
    patterns tried; 0.2° to 166° at 320 s, none at 4.65°).
    """
    return variant(PYRAMID, wheel=wheel_rates(rate_hz), spacecraft={'publish_rate': 10.0},
                   controller={'gains.anti_windup': anti_windup,
                               'wheel_max_speed': [680.0] * 4, **(controller or {})},
                   speeds=STORED_SPEEDS_RAD_S)


@pytest.mark.parametrize('rate_hz', PHYSICS_RATES_HZ)
def test_stored_momentum_settles_after_the_slew_without_saturating(rate_hz: float) -> None:
    """(b): the null-space term asks 0.38 N·m of 0.05 N·m wheels. When the allocation scaled the
    whole command (before), the attitude's torque went down to an eighth for 330 s and the error
    rebounded after the slew to 37° (none) or 21.9° (conditional). The attitude first, the
    null-space term within its margin (doc/model.md §10): nothing scales the attitude, and with
    the anti-windup and the band on the error is below 0.1° from the slew's end on, never
    returns above it, and settles no later than without them (10 Hz: 299 s against 334 s;
    100 Hz: 351 s both, nothing saturating, the integral's course the same). That tail, up to
    0.05° (0.07° at 100 Hz), is the wheels' imbalance: balanced wheels settle at the slew's
    end, 65 s, under both."""
    slew_end_s = 72.0  # 90° at 2 °/s with 20 s ramps: the reference stops at 65 s
    runs = {anti: Run(stored_momentum(anti, BAND if anti == 'conditional' else None, rate_hz),
                      400.0) for anti in ('conditional', 'none')}
    for anti, run in runs.items():
        assert not run.saturated_s and run.clamped == 0, anti
        after = run.error_deg[run.t >= slew_end_s]
        assert after.max() < 0.1, (anti, after.max())
        # the wheels are brought down from ±670 rad/s all the same, towards ±50 rad/s
        speeds = [run.rows[-1, i] for i, c in enumerate(run.columns) if c.endswith('_speed')]
        assert len(speeds) == 4 and all(abs(w) < 100.0 for w in speeds), speeds
    assert runs['conditional'].settle_s() <= runs['none'].settle_s() < 360.0
    # What keeps it above 0.01° after the slew is the wheels' imbalance (the shipped wheels'
    # jitter), not the integral: without it the same run is below 0.01° from the slew's end.
    balanced = Run(variant(PYRAMID, wheel={**wheel_rates(rate_hz), 'imbalance.enable': False},
                           spacecraft={'publish_rate': 10.0},
                           controller={'gains.anti_windup': 'conditional', **BAND,
                                       'wheel_max_speed': [680.0] * 4},
                           speeds=STORED_SPEEDS_RAD_S), 200.0)
    assert balanced.settle_s() <= 66.0
    assert balanced.error_deg[balanced.t >= slew_end_s].max() < 0.01


# ---------------------------------------------------------------- (a) integral separation
@pytest.mark.parametrize('rate_hz', PHYSICS_RATES_HZ)
def test_integral_band_settles_scenario_6_sooner_with_a_smaller_rebound(rate_hz: float) -> None:
    """(a) with integral separation (band 2.5°): the 82° approach is the PD law's, the integral
    starts inside the band and removes the friction offset. Below 0.01° at 585 s (10 Hz) and
    584 s (100 Hz), where without anti-windup it is still above at 600 s (settles at 662 s);
    the rebound after the approach (largest rise of a 10 s window maximum) falls from 0.44° to
    0.026°. It is not monotonic: see the next test."""
    runs = {anti: Run(scenario_6(anti, controller=BAND if anti == 'conditional' else None,
                                 rate_hz=rate_hz), 600.0) for anti in ('conditional', 'none')}
    band, none = runs['conditional'], runs['none']
    assert band.settle_s() < 600.0 and none.settle_s() == math.inf
    assert none.error_deg[-1] > 0.015
    assert max_rise(band.window_maxima(20.0)) < 0.1 * max_rise(none.window_maxima(20.0))
    assert band.at(300.0) < 0.15 < 0.7 < none.at(300.0)


def test_integral_band_comes_down_monotonically_where_the_integral_mode_is_real() -> None:
    """Linearised about zero error, one axis of the law with y = ∫σ dt is
    4J y‴ + 4P(1 + K_I J) y″ + K y′ + P K_I K y = 0: at K_I 0.01 its integral mode is a
    complex pair (ζ ≈ 0.76), so removing the friction offset overshoots a little whatever held
    the integral before; at K_I 0.005 all three roots are real. There (a) with the band comes
    down monotonically after the approach, where without it it rebounds."""
    j, p, k = 10.0, 2.0, 0.4
    for ki, real in ((0.01, False), (0.005, True)):
        roots = np.roots([4.0 * j, 4.0 * p * (1.0 + ki * j), k, p * ki * k])
        assert bool(np.all(np.abs(roots.imag) < 1e-12)) == real, roots
    slow = {'gains.ki': 0.005}
    band = Run(scenario_6('conditional', controller={**slow, **BAND}), 400.0)
    none = Run(scenario_6('none', controller=slow), 400.0)
    assert monotonic(band.window_maxima(20.0)) and band.at(400.0) < 0.2
    assert not monotonic(none.window_maxima(20.0))


# ---------------------------------------------------------------- the speed limit known
def test_the_shipped_loops_controller_knows_the_wheels_speed_limits() -> None:
    """config/closed_loop*.yaml give the controller each wheel's wheel.max_speed (and, as
    before, wheel.inertia), in the controller's wheel order: the anti-windup's speed
    saturation is then live in the shipped loops, from the same numbers as the wheels'."""
    for path in (PYRAMID, THREE):
        setup = load_loop(path)
        c = setup.controller
        wheels = [setup.wheels[ns].wheel for ns in c.wheels]
        assert list(c.wheel_max_speed) == [w.max_speed for w in wheels] != [], path
        assert list(c.wheel_inertias) == [w.inertia for w in wheels], path
