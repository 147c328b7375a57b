"""wheel_node as a ROS user first meets it: the start line, /diagnostics conventions, levels."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_helpers import HeldClock, Probe, WheelProcess, status_values, wait_for, write_params

NS = '/t_start'
FQN = f'{NS}/wheel_node'
RATE = 100.0


@pytest.fixture(scope='module')
def started(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Probe, WheelProcess,
                                                                         Path, dict, HeldClock]]:
    """One wheel with a short command timeout on a clock the test holds, heard from cycle 0.

    The wheel runs on `use_sim_time`, so it publishes nothing before the test's first `/clock`.
    Time begins only once the wheel has matched the probe's readers on its own side
    (`Probe.known_to`): cycle 0's status, published once while time stands still, is then heard.
    The clock stays at its first time until the probe hears it; from then on every report is
    heard, however long discovery took.
    """
    tmp = tmp_path_factory.mktemp('start')
    params = write_params(tmp, 'wheel.yaml', {'model': 'near_ideal', 'wheel.inertia': 0.031,
                                              'wheel.max_torque': 0.02,
                                              'command_timeout': 0.2})
    probe = Probe('test_wheel_node_start_probe')
    topics = {'diag': probe.collect('/diagnostics', DiagnosticArray),
              'status': probe.collect(f'{NS}/status', DiagnosticArray)}  # the last one announced
    clock = HeldClock(probe)
    proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={NS}',
                         '-p', 'use_sim_time:=true'], tmp / 'node.log')
    try:
        assert wait_for(lambda: clock.subscribers() >= 1 and topics['diag'].matched()
                        and topics['status'].matched()), proc.output()
        # Those counts are the probe's side only; cycle 0 is published once while time stands
        # still, so the wheel must have matched the readers on its side before time begins.
        probe.known_to(FQN)
        assert clock.hold(topics['status'].snapshot), proc.output()  # cycle 0, heard
        yield probe, proc, params, topics, clock
    finally:
        clock.stop()
        proc.stop()
        probe.close()


def _ours(diag: list[DiagnosticArray]) -> list[DiagnosticStatus]:
    return [m.status[0] for m in diag if m.status and m.status[0].name == f'{FQN}: wheel']


def test_one_info_line_says_what_started(started: tuple) -> None:
    """Namespace, model, rates, the params file and every topic, in one INFO line."""
    _, proc, params, _, _ = started
    assert wait_for(lambda: 'started in namespace' in proc.output()), proc.output()
    lines = [x for x in proc.output().splitlines() if 'started in namespace' in x]
    assert len(lines) == 1 and '[INFO]' in lines[0], lines
    line = lines[0]
    for text in (f'namespace {NS}:', 'model near_ideal', '100 Hz', '1000 Hz', str(params),
                 f'{NS}/cmd/torque', f'{NS}/cmd/speed', f'{NS}/bus_voltage',
                 f'{NS}/joint_states', f'{NS}/wrench', f'{NS}/status', '/diagnostics',
                 f'{FQN}/reset'):
        assert text in line, (text, line)


def test_first_report_covers_a_second_and_names_the_unit(started: tuple) -> None:
    """The first /diagnostics report counts cycle 1 to 100 over at least a second: its rate is
    at most publish_rate. Name "<node>: wheel"; hardware_id names the unit."""
    _, proc, _, topics, clock = started
    assert _ours(topics['diag'].snapshot()) == []  # nothing before time goes on
    # Cycle 0 was heard after the wheel began counting, so a second of ticks from here on is at
    # least a second of the wheel's own count as well.
    clock.advance(1.0)
    assert clock.hold(lambda: _ours(topics['diag'].snapshot())), proc.output()
    report = _ours(topics['diag'].snapshot())[0]
    values = {kv.key: kv.value for kv in report.values}
    assert values['model_time_s'] == '1.0', values
    assert 0.0 < float(values['achieved_rate_hz']) <= RATE, values['achieved_rate_hz']
    assert report.hardware_id == NS
    assert report.level == DiagnosticStatus.OK and report.message == 'idle'


def test_a_fault_is_an_error_and_a_clipped_command_a_warning(started: tuple) -> None:
    """A clipped torque is WARN; the command timeout that follows is a fault: ERROR."""
    probe, proc, _, topics, clock = started
    clock.run()  # real time from here on
    assert wait_for(lambda: len(topics['status'].snapshot()) > 5), proc.output()

    def level_when(predicate) -> int | None:  # noqa: ANN001
        for msg in topics['status'].snapshot():
            if predicate(status_values(msg)):
                return msg.status[0].level
        return None
    clipped = wait_for(lambda: (probe.send(f'{NS}/cmd/torque', 0.05),
                                level_when(lambda s: s['command_clipped'] == 'true'))[1]
                       is not None)
    assert clipped, proc.output()
    assert level_when(lambda s: s['command_clipped'] == 'true') == DiagnosticStatus.WARN
    assert wait_for(lambda: level_when(lambda s: s['faults'] == 'command_timeout') is not None)
    assert level_when(lambda s: s['faults'] == 'command_timeout') == DiagnosticStatus.ERROR
    status = topics['status'].last().status[0]
    assert status.name == f'{FQN}: wheel'
