"""Per-topic telemetry rates (`telemetry.*_rate`): declared in the wheel's one table, each a
divisor of publish_rate, refused otherwise by name at start and on a run-time change."""

from __future__ import annotations

from pathlib import Path

import pytest

from rw_ros.interface.telemetry import TOPIC_RATES, WHEEL_TELEMETRY
from rw_ros.model import ParameterError
from rw_ros.model.wheel.parameters import TELEMETRY_RATES, WHEEL, whole_ratio
from rw_ros.params.loader import read_params_file

REPO = Path(__file__).resolve().parents[2]
HIL = REPO / 'config' / 'wheel_hil_1khz.yaml'


def test_every_rated_topic_has_its_parameter_and_no_other() -> None:
    """The interface's table of rated topics and the wheel's parameters name the same set; the
    topics a controller and spacecraft_node read every cycle have no rate of their own."""
    assert set(TOPIC_RATES) <= set(WHEEL_TELEMETRY)
    assert sorted(TOPIC_RATES.values()) == sorted(f'telemetry.{n}' for n in TELEMETRY_RATES)
    assert sorted(n for n in WHEEL.specs if n.startswith('telemetry.')) == sorted(
        TOPIC_RATES.values())
    assert not {'joint_states', 'momentum', 'reaction_torque', 'wrench'} & set(TOPIC_RATES)
    for name in TOPIC_RATES.values():
        assert name in WHEEL.runtime


def test_defaults_are_publish_rate_at_any_rate() -> None:
    """Without a rate every topic goes at publish_rate, whatever publish_rate is (ROS sees the
    resolved value), so a file written before the rates behaves as before."""
    for publish in (100.0, 1000.0, 0.5):
        c = WHEEL.from_flat({'publish_rate': publish, 'physics_rate': 1000.0})
        flat = WHEEL.to_flat(c)
        for name in TELEMETRY_RATES:
            assert c.topic_divisor(name) == 1
            assert flat[f'telemetry.{name}'] == publish


@pytest.mark.parametrize(('publish', 'rate', 'divisor'), [
    (100.0, 100.0, 1), (100.0, 10.0, 10), (100.0, 1.0, 100), (1000.0, 10.0, 100),
    (1000.0, 0.5, 2000), (100.0, 100.0 / 3.0, 3), (30.0, 10, 3)])
def test_divisors_accepted(publish: float, rate: float, divisor: int) -> None:
    c = WHEEL.from_flat({'publish_rate': publish, 'physics_rate': 3000.0,
                         'telemetry.status_rate': rate})
    assert c.topic_divisor('status_rate') == divisor
    assert c.topic_rate('status_rate') == float(rate)
    assert WHEEL.to_flat(c)['telemetry.status_rate'] == float(rate)


@pytest.mark.parametrize(('rate', 'allowed'), [
    (30.0, 'a divisor of publish_rate = 100.0 Hz'), (200.0, 'a divisor of publish_rate'),
    (100.1, 'a divisor'), (5e-324, 'a divisor'), (0.0, '> 0.0'), (-10.0, '> 0.0'),
    (float('nan'), '> 0.0'),
    ('fast', 'a double')])
@pytest.mark.parametrize('name', TELEMETRY_RATES)
def test_other_values_refused_by_name(name: str, rate: object, allowed: str) -> None:
    """At start and as a run-time change: the parameter, the value and what is allowed."""
    full = f'telemetry.{name}'
    with pytest.raises(ParameterError) as start:
        WHEEL.from_flat({'publish_rate': 100.0, full: rate}, source='f.yaml')
    running = WHEEL.from_flat({'publish_rate': 100.0})
    with pytest.raises(ParameterError) as change:
        WHEEL.replace(running, {full: rate})
    for err in (start.value, change.value):
        assert err.name == full
        assert f"'{full}' = {rate!r}" in str(err)
        assert allowed in str(err)
    if allowed.startswith('a divisor'):
        assert 'e.g. 100.0, 10.0, 1.0' in str(start.value)


def test_a_valid_change_changes_only_the_rate() -> None:
    before = WHEEL.from_flat({'publish_rate': 1000.0})
    after = WHEEL.replace(before, {'telemetry.temperature_rate': 1.0})
    assert after.topic_divisor('temperature_rate') == 1000
    assert after.topic_divisor('status_rate') == 1
    changed = {k for k, v in WHEEL.to_flat(after).items() if WHEEL.to_flat(before)[k] != v}
    assert changed == {'telemetry.temperature_rate'}


def test_whole_ratio_is_the_rule_of_physics_rate_too() -> None:
    """One rule for "a whole multiple": physics_rate over publish_rate, publish_rate over a
    topic's rate."""
    assert whole_ratio(1000.0, 100.0) == 10
    assert whole_ratio(100.0, 100.0 / 3.0) == 3
    assert whole_ratio(100.0, 30.0) is None
    assert whole_ratio(100.0, 200.0) is None
    with pytest.raises(ParameterError, match="'physics_rate'"):
        WHEEL.from_flat({'publish_rate': 300.0})


def test_the_shipped_hil_profile() -> None:
    """config/wheel_hil_1khz.yaml: a 1 kHz wheel that sends at 1 kHz what a controller reads
    and the rest at what a human reads."""
    c = WHEEL.from_flat(read_params_file(HIL, '/wheel_node'), source=str(HIL))
    assert c.publish_rate == 1000.0
    assert {n: c.topic_rate(n) for n in TELEMETRY_RATES} == {
        'status_rate': 10.0, 'imbalance_rate': 10.0, 'temperature_rate': 1.0,
        'truth_rate': 10.0}
