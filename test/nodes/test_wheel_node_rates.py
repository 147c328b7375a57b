"""wheel_node's per-topic rates through real processes: a down-rated topic on the grid of
publish_rate, refused rates at start and at run time, a rate changed while running."""

from __future__ import annotations

import functools
from collections.abc import Iterator
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from node_helpers import (
    Collector,
    HeldClock,
    Probe,
    WheelProcess,
    exit_statuses,
    stamp_ns,
    status_values,
    wait_for,
    write_params,
)
from sensor_msgs.msg import JointState, Temperature

from rw_ros.files.gaps import StampTally
from rw_ros.nodes.conversions import cycle_offset_ns

NS = '/t_rates'
FQN = f'{NS}/wheel_node'
RATE = 100.0
PERIOD_NS = 10_000_000
VALUES = {'model': 'near_ideal', 'publish_rate': RATE, 'physics_rate': 1000.0,
          'telemetry.status_rate': RATE / 10, 'telemetry.temperature_rate': RATE / 100}
TOPICS = {'joint_states': JointState, 'status': DiagnosticArray, 'temperature': Temperature,
          'truth/joint_states': JointState, 'imbalance': WrenchStamped}


class Rated:
    """The running wheel, its clock and the probe's collectors of its topics."""

    def __init__(self, probe: Probe, proc: WheelProcess, clock: HeldClock,
                 topics: dict[str, Collector]) -> None:
        self.probe, self.proc, self.clock, self.topics = probe, proc, clock, topics
        self.t0_ns = clock.now_ns  # cycle 0's stamp: the first /clock

    def cycles(self, topic: str) -> list[int]:
        """The cycle index of every message of `topic` so far, from its stamp (exact grid)."""
        out = []
        for msg in self.topics[topic].snapshot():
            k = round((stamp_ns(msg) - self.t0_ns) / PERIOD_NS)
            assert stamp_ns(msg) == self.t0_ns + cycle_offset_ns(k, RATE), 'off the grid'
            out.append(k)
        return out

    def run_to(self, last: int) -> None:
        """Tick the clock to cycle `last` and wait until every topic has delivered up to it."""
        self.clock.advance((last - self.cycles('joint_states')[-1]) * PERIOD_NS * 1e-9)
        assert self.clock.hold(lambda: self.cycles('joint_states')[-1] == last), \
            self.proc.output()


@pytest.fixture(scope='module')
def rated(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Rated]:
    """A 100 Hz wheel with status at 10 Hz and temperature at 1 Hz, on a clock the test holds,
    heard from cycle 0 (as test_wheel_node_start: time begins once the wheel has matched the
    probe's readers on its own side)."""
    tmp = tmp_path_factory.mktemp('rates')
    params = write_params(tmp, 'wheel.yaml', VALUES)
    probe = Probe('test_wheel_node_rates_probe')
    topics = {t: probe.collect(f'{NS}/{t}', kind) for t, kind in TOPICS.items()}
    clock = HeldClock(probe)
    proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={NS}',
                         '-p', 'use_sim_time:=true'], tmp / 'node.log')
    try:
        assert wait_for(lambda: clock.subscribers() >= 1
                        and all(c.matched() for c in topics.values())), proc.output()
        probe.known_to(FQN)
        assert clock.hold(lambda: all(c.snapshot() for c in topics.values())), proc.output()
        yield Rated(probe, proc, clock, topics)
    finally:
        clock.stop()
        code = proc.stop()
        probe.close()
    assert code == 0, proc.output()


def test_a_down_rated_topic_is_on_the_grid_once_per_divisor(rated: Rated) -> None:
    """status_rate = publish_rate / 10: exactly one status per 10 telemetry periods, stamped
    as that cycle's joint_states and carrying that cycle's state; temperature once per 100;
    the topics left at their default rate every cycle."""
    rated.run_to(100)
    assert wait_for(lambda: rated.cycles('status')[-1] == 100), rated.cycles('status')
    assert wait_for(lambda: rated.cycles('imbalance')[-1] == 100)
    assert wait_for(lambda: rated.cycles('truth/joint_states')[-1] == 100)
    assert rated.cycles('joint_states') == list(range(101))
    assert rated.cycles('imbalance') == list(range(101))
    assert rated.cycles('truth/joint_states') == list(range(101))
    assert rated.cycles('status') == list(range(0, 101, 10))
    assert rated.cycles('temperature') == [0, 100]
    for k, msg in zip(rated.cycles('status'), rated.topics['status'].snapshot(), strict=True):
        assert float(status_values(msg)['model_time_s']) == pytest.approx(k / RATE, abs=1e-12)
    assert 'status at 10 Hz' in rated.proc.output()  # the start line says so


def test_the_gap_report_proves_no_gap_on_a_down_rated_topic(rated: Rated) -> None:
    """The recorder's tally finds each topic's own period from its stamps: a topic at a tenth
    of publish_rate is on its grid of 100 ms, not 90 % missing."""
    rated.run_to(max(100, rated.cycles('joint_states')[-1]))
    for topic, period_ms in (('status', 100.0), ('joint_states', 10.0)):
        tally = StampTally()
        for msg in rated.topics[topic].snapshot():
            tally.add(stamp_ns(msg))
        assert tally.gaps()[:2] == (0, 0), tally.summary()
        assert tally.period_ns() == pytest.approx(period_ms * 1e6, abs=1.0), tally.summary()
        assert tally.summary().endswith('no gap'), tally.summary()


@pytest.mark.parametrize('value', [30.0, 0.0, -10.0, 200.0, 100.0 / 7.5])
def test_a_refused_rate_at_run_time_leaves_the_node_going(rated: Rated, value: float) -> None:
    """Not a divisor, zero, negative, above publish_rate: refused with the parameter and the
    value named; the rate in force stays, and the node goes on at it."""
    [r] = rated.probe.set_parameters(FQN, {'telemetry.status_rate': value})
    assert not r.successful
    assert 'telemetry.status_rate' in r.reason and repr(value) in r.reason, r.reason
    [got] = rated.probe.get_parameters(FQN, ['telemetry.status_rate'])
    assert got.double_value == RATE / 10
    last = rated.cycles('joint_states')[-1]
    rated.run_to(last + 20)
    assert wait_for(lambda: rated.cycles('status')[-1] >= last + 11)
    assert [k for k in rated.cycles('status') if k > last] == [
        k for k in range(last + 1, last + 21) if k % 10 == 0]


def test_a_rate_changed_at_run_time_applies_at_the_next_boundary(rated: Rated) -> None:
    """A change made while time stands at cycle K applies at the end of cycle K + 1 (the cycle
    it arrives in): from then on status comes every other cycle of the same grid."""
    last = rated.cycles('joint_states')[-1]
    [r] = rated.probe.set_parameters(FQN, {'telemetry.status_rate': RATE / 2})
    assert r.successful, r.reason
    rated.run_to(last + 30)
    assert wait_for(lambda: rated.cycles('status')[-1] >= last + 29)
    assert [k for k in rated.cycles('status') if k > last] == [
        k for k in range(last + 1, last + 31) if k % 2 == 0]
    [r] = rated.probe.set_parameters(FQN, {'telemetry.status_rate': RATE})
    assert r.successful, r.reason


# name: (the rates in the file, texts the one FATAL line must contain)
BAD: dict[str, tuple[dict[str, Any], tuple[str, ...], tuple[str, ...]]] = {
    'not_a_divisor': ({'telemetry.status_rate': 30.0},
                      ("'telemetry.status_rate'", '30.0', 'a divisor of publish_rate = 100.0'),
                      ()),
    'zero': ({'telemetry.temperature_rate': 0.0},
             ("'telemetry.temperature_rate'", '= 0.0', '> 0.0'), ()),
    'negative': ({'telemetry.imbalance_rate': -10.0},
                 ("'telemetry.imbalance_rate'", '-10.0', '> 0.0'), ()),
    'above_publish_rate': ({'telemetry.truth_rate': 1000.0},
                           ("'telemetry.truth_rate'", '1000.0', 'a divisor'), ()),
    'against_a_lower_publish_rate': ({'telemetry.status_rate': 10.0, 'publish_rate': 25.0},
                                     ("'telemetry.status_rate'", '10.0', '= 25.0 Hz'), ()),
    'override': ({}, ("'telemetry.status_rate'", '7.0', 'a divisor'),
                 ('-p', 'telemetry.status_rate:=7.0')),
}


@pytest.fixture(scope='module')
def refusals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str]]:
    tmp = tmp_path_factory.mktemp('bad_rates')

    def start(i: int, name: str, values: dict[str, Any], extra: tuple[str, ...]) -> WheelProcess:
        path = write_params(tmp, f'{name}.yaml', {'publish_rate': RATE, **values})
        return WheelProcess(['--params-file', str(path), '-r', f'__ns:=/bad_rate{i}', *extra],
                            tmp / f'{name}.log')
    return exit_statuses({name: functools.partial(start, i, name, values, extra)
                          for i, (name, (values, _, extra)) in enumerate(BAD.items())})


@pytest.mark.parametrize('case', sorted(BAD))
def test_a_refused_rate_at_start(refusals: dict[str, tuple[int, str]], case: str) -> None:
    code, output = refusals[case]
    assert code == 1, output
    fatal = [line for line in output.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1 and 'refusing to start' in fatal[0], output
    for text in BAD[case][1]:
        assert text in fatal[0], fatal[0]
