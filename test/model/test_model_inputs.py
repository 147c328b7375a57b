"""The core's typed input schedule and scenario timelines (rw_ros/model/wheel/inputs.py)."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from rw_ros.model.wheel.inputs import (
    CommandInput,
    FaultClearInput,
    ParameterInput,
    Schedule,
    ScheduleError,
    Timed,
    check_inputs,
    load_scenario,
)
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.offline.simulate import Command, SimulationError, simulate_outputs

I, TC, B = 0.031, 0.002, 1e-4  # noqa: E741 - inertia kg·m², Coulomb N·m, viscous
NEAR_IDEAL = WHEEL.from_flat({'model': 'near_ideal', 'friction.coulomb': TC,
                              'friction.viscous': B, 'wheel.initial_speed': 100.0})


def write(tmp_path: Path, text: str) -> Path:
    """A scenario file with `text`."""
    path = tmp_path / 'scenario.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_schedule_takes_inputs_at_the_first_step_at_or_after_their_time() -> None:
    """Step = ceil(t · physics_rate) (within rounding), offsets relative to the interval."""
    s = Schedule([Timed(0.0105, CommandInput('torque', 1.0)), Timed(0.002, CommandInput('idle')),
                  Timed(0.003, CommandInput('torque', 2.0))], 1000.0)
    assert s.take(0, 10) == [(2, CommandInput('idle')), (3, CommandInput('torque', 2.0))]
    assert s.take(10, 10) == [(1, CommandInput('torque', 1.0))]
    assert s.take(20, 10) == []
    s.rewind()
    assert len(s.take(0, 100)) == 3


def test_a_bad_profile_value_is_refused_before_the_first_row() -> None:
    """A value the core refuses late in a profile stops the run before the first row."""
    commands = [Command(0.0, 'torque', 0.01), Command(5.0, 'torque', 1e12)]
    with pytest.raises(SimulationError, match='5.0 s.*beyond'):
        simulate_outputs(NEAR_IDEAL, commands, 10.0)


CAMPAIGN = """\
- {time: 2.0, fault: friction_factor, value: 3.0}
- {time: 4.0, fault: friction_factor, clear: true}
"""


def spin_down(w0: float, t: float, factor: float) -> float:
    """Coulomb + viscous spin-down with the bearing scaled by factor (doc/model.md §6.3)."""
    return (w0 + TC / B) * math.exp(-factor * B * t / I) - TC / B


def test_a_bearing_fault_campaign_follows_the_piecewise_closed_form(tmp_path: Path) -> None:
    """Spin-down from 100 rad/s, friction ×3 from 2 s to 4 s: three closed-form pieces."""
    scenario = load_scenario(write(tmp_path, CAMPAIGN), NEAR_IDEAL)
    rows = dict(simulate_outputs(NEAR_IDEAL, [], 6.0, rate_hz=10.0, scenario=scenario))
    w2 = spin_down(100.0, 2.0, 1.0)
    w4 = spin_down(w2, 2.0, 3.0)
    for t, expected in ((1.0, spin_down(100.0, 1.0, 1.0)), (3.0, spin_down(w2, 1.0, 3.0)),
                        (6.0, spin_down(w4, 2.0, 1.0))):
        key = min(rows, key=lambda k: abs(k - t))
        assert rows[key].speed_rad_s == pytest.approx(expected, rel=1e-9)
    assert 'bearing_degradation' in rows[min(rows, key=lambda k: abs(k - 3.0))].faults
    assert rows[min(rows, key=lambda k: abs(k - 5.0))].faults == ()


@pytest.mark.parametrize('text, words', [
    ('- {time: 2.0, fault: friction_factor, value: 3.0}\n'
     '- {time: 1.0, fault: friction_factor, value: 1.0}\n', ('entry 1', 'increasing')),
    ('- {time: 1.0, parameter: friction.colomb, value: 1.0}\n', ('friction.colomb', 'unknown')),
    ('- {time: 1.0, fault: wobble, value: 1.0}\n', ('wobble', 'unknown')),
    ('- {time: 1.0, fault: seized, clear: true}\n', ('fault.seized', 'not set')),
    ('- {time: 1.0, parameter: wheel.inertia, value: 0.1}\n', ('wheel.inertia', 'read-only')),
    ('- {time: 1.0, fault: friction_factor, value: -2.0}\n', ('fault.friction_factor', '-2.0')),
    ('- {time: 1.0, fault: friction_factor, value: .nan}\n', ('fault.friction_factor', 'nan')),
    ('- {time: 1.0, command: current, value: 1.0}\n', ('current', 'proposed')),
    ('- {time: 1.0, command: spin, value: 1.0}\n', ('spin',)),
    ('- {time: -1.0, command: idle}\n', ('time', '-1.0')),
    ('- {time: 1.0, command: torque}\n- {time: 2.0}\n', ('entry 1', 'keys')),
    ('{time: 1.0}\n', ('list',)),
    ('- [1.0, 2.0]\n', ('entry 0', 'mapping')),
    ('- {time: 1.0, fault: friction_factor, value: 2.0}\n'
     '- {time: 1.5, fault: friction_factor, clear: true}\n'
     '- {time: 2.0, fault: friction_factor, clear: true}\n', ('2.0 s', 'not set')),
])
def test_bad_timelines_are_refused_in_one_line(tmp_path: Path, text: str,
                                               words: tuple[str, ...]) -> None:
    """Out of order, unknown names, clearing a fault not set, bad values: one line naming it."""
    with pytest.raises(ScheduleError) as info:
        load_scenario(write(tmp_path, text), NEAR_IDEAL)
    message = str(info.value)
    assert '\n' not in message and 'scenario.yaml' in message
    for word in words:
        assert word in message, message


def test_check_inputs_applies_changes_in_order() -> None:
    """A change valid only after an earlier one (static above a raised coulomb) passes."""
    timed = [Timed(1.0, ParameterInput.of({'friction.coulomb': 0.004, 'friction.static': 0.005})),
             Timed(2.0, FaultClearInput('friction_factor'))]
    with pytest.raises(ScheduleError, match='not set'):
        check_inputs(NEAR_IDEAL, timed)
    check_inputs(NEAR_IDEAL, timed[:1])


@pytest.mark.parametrize('rate_hz', [100.0, 1000.0])
@pytest.mark.parametrize('model', ['near_ideal', 'proposed'])
def test_a_scenario_lowers_max_speed_under_a_wheel_spinning_from_the_start(
        tmp_path: Path, model: str, rate_hz: float) -> None:
    """wheel.max_speed 200 → 80 rad/s at 1 s under a wheel started at 150 rad/s and driven
    outward (issue 25.4): accepted; the drive is cut above the limit, so ω = ω(1 s) − τ_c
    (t − 1 s) / I down to 80 rad/s, then held there by the drive."""
    w0, inertia, tau = 150.0, 1e-3, 0.005
    config = WHEEL.from_flat({'model': model, 'physics_rate': rate_hz, 'friction.coulomb': TC,
                              'wheel.inertia': inertia, 'wheel.max_speed': 200.0,
                              'wheel.initial_speed': w0})
    path = write(tmp_path, '- {time: 1.0, parameter: wheel.max_speed, value: 80.0}\n')
    scenario = load_scenario(path, config)
    rows = list(simulate_outputs(config, [Command(0.0, 'torque', tau)], 45.0, rate_hz=10.0,
                                 scenario=scenario))
    t = [time for time, _ in rows]
    om = [out.speed_rad_s for _, out in rows]
    w1 = w0 + (tau - TC) / inertia  # at 1 s
    t_star = 1.0 + (w1 - 80.0) * inertia / TC
    expected = [w0 + (tau - TC) * x / inertia if x <= 1.0 else
                w1 - TC * (x - 1.0) / inertia if x < t_star else 80.0 for x in t]
    assert max(abs(a - b) for a, b in zip(om, expected, strict=True)) <= 1e-11 * w1
    assert om[-1] == 80.0
    # the start is still checked against the initial speed
    with pytest.raises(Exception, match='wheel.initial_speed'):
        WHEEL.from_flat({'model': model, 'wheel.max_speed': 100.0, 'wheel.initial_speed': w0})
