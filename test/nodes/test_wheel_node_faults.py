"""wheel_node's faults and scenario timelines through real processes and DDS (issue 11)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_helpers import Probe, stamp_ns, start_wheel, statuses, wait_for, write_params
from sensor_msgs.msg import JointState

from rw_ros.model.tables import load_config
from rw_ros.model.wheel.inputs import load_scenario
from rw_ros.offline.simulate import simulate_outputs

CAMPAIGN = """\
- {time: 0.0, command: torque, value: 0.02}
- {time: 0.5, fault: friction_factor, value: 3.0}
- {time: 1.0, fault: bus_voltage, value: 0.5}
- {time: 1.5, fault: bus_voltage, clear: true}
- {time: 1.8, command: idle}
"""
CAMPAIGN_PARAMS = {'model': 'proposed', 'friction.coulomb': 0.002, 'friction.viscous': 1e-4,
                   'motor.resistance': 1.0}


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe('faults_probe')
    yield p
    p.close()


def test_a_campaign_gives_the_same_telemetry_on_the_node_and_offline(
        tmp_path: Path, probe: Probe) -> None:
    """One scenario file through wheel_node (scenario_file) and rw-ros simulate (--scenario):
    every status the node published equals the offline run at the same model time.

    The probe may match the node late, so the campaign is replayed from a reset (a reset
    restarts model time and the timeline) once the probe hears the node."""
    scenario = tmp_path / 'campaign.yaml'
    scenario.write_text(CAMPAIGN, encoding='utf-8')
    values = {**CAMPAIGN_PARAMS, 'scenario_file': str(scenario)}
    status = probe.collect('/camp/status', DiagnosticArray)

    def after_reset() -> list[dict[str, str]]:
        got = statuses(status)
        # model time that does not advance is a reset too: one requested at the node's first
        # cycle restarts it at the same 0.0
        drops = [i for i in range(1, len(got))
                 if float(got[i]['model_time_s']) <= float(got[i - 1]['model_time_s'])]
        return got[drops[-1]:] if drops else []

    with start_wheel(tmp_path, '/camp', values) as proc:
        assert wait_for(status.last), proc.output()
        assert probe.reset('/camp/wheel_node').success
        assert wait_for(lambda: any(float(s['model_time_s']) >= 2.5 for s in after_reset())), \
            proc.output()
    config = load_config(write_params(tmp_path, 'offline.yaml', values), '/camp/wheel_node')
    offline = {round(t * 100): out for t, out in simulate_outputs(
        config, [], 2.5, scenario=load_scenario(scenario, config), node_fqn='/camp/wheel_node')}
    seen = set()
    for s in after_reset():
        k = round(float(s['model_time_s']) * 100)
        if k > 250:
            continue
        out = offline[k]
        assert float(s['speed_rad_s']) == out.speed_rad_s, k  # bit for bit
        assert s['faults'] == ','.join(out.faults), k
        assert s['limits'] == ','.join(out.limits), k
        assert float(s['bus_voltage_v']) == out.bus_voltage_v, k
        seen.add(k)
    # the received cycles cover every phase of the campaign
    for k in (40, 70, 120, 160, 200):
        assert k in seen, sorted(seen)[:5]
    assert offline[70].faults == ('bearing_degradation',)
    assert set(offline[120].faults) == {'bearing_degradation', 'bus_undervoltage'}
    assert 'emf' in offline[120].limits


def test_overspeed_latch_and_clear_faults(tmp_path: Path, probe: Probe) -> None:
    """The latch trips to idle, status and /diagnostics (ERROR) name it, commands are refused
    until ~/clear_faults; a bad fault value is refused in one line and the node runs on."""
    ns = '/latch'
    status = probe.collect(f'{ns}/status', DiagnosticArray)
    diagnostics = probe.collect('/diagnostics', DiagnosticArray)
    with start_wheel(tmp_path, ns, {'model': 'ideal', 'fault.overspeed_latch_speed': 5.0}) as proc:
        assert wait_for(status.last), proc.output()
        probe.send(f'{ns}/cmd/torque', 0.31)  # ω = 10 t rad/s
        tripped = wait_for(lambda: next((s for s in statuses(status)
                                         if 'overspeed_latch' in s['faults']), None))
        assert tripped and tripped['mode'] == 'idle', proc.output()
        assert 5.0 < float(tripped['speed_rad_s']) < 5.1

        def error_report() -> bool:
            return any(st.hardware_id == ns and st.level == DiagnosticStatus.ERROR
                       and 'overspeed_latch' in st.message
                       for m in diagnostics.snapshot() for st in m.status)
        assert wait_for(error_report), proc.output()
        probe.send(f'{ns}/cmd/torque', -0.31)
        assert wait_for(lambda: statuses(status, -1)[-1]['rejected_commands'] == '1')
        assert statuses(status, -1)[-1]['mode'] == 'idle'
        # cleared while still above the latch speed, it trips again at the next step
        assert probe.clear_faults(f'{ns}/wheel_node').success
        n = len(statuses(status))
        assert wait_for(lambda: len(statuses(status)) > n + 10)
        assert all('overspeed_latch' in s['faults'] for s in statuses(status, n))
        result = probe.set_parameters(f'{ns}/wheel_node', {'fault.overspeed_latch_speed': 10.0})
        assert result[0].successful
        response = probe.clear_faults(f'{ns}/wheel_node')
        assert response.success and 'overspeed_latch' in response.message
        assert wait_for(lambda: 'overspeed_latch' not in statuses(status, -1)[-1]['faults'])
        probe.send(f'{ns}/cmd/torque', -0.31)
        assert wait_for(lambda: statuses(status, -1)[-1]['mode'] == 'torque')
        result = probe.set_parameters(f'{ns}/wheel_node', {'fault.friction_factor': -1.0})[0]
        assert not result.successful and 'fault.friction_factor' in result.reason
        assert '\n' not in result.reason
        result = probe.set_parameters(f'{ns}/wheel_node', {'fault.command_loss': True})[0]
        assert result.successful
        assert wait_for(lambda: 'command_loss' in statuses(status, -1)[-1]['faults'])
        probe.send(f'{ns}/cmd/torque', 0.0)  # lost: the wheel keeps decelerating
        n = len(statuses(status))
        assert wait_for(lambda: len(statuses(status)) > n + 20)
        assert float(statuses(status, -1)[-1]['command']) == -0.31
        assert proc.proc.poll() is None


def test_joint_states_carry_the_reading_and_truth_the_exact_state(tmp_path: Path,
                                                                  probe: Probe) -> None:
    """Sensor off: joint_states = truth/joint_states; a tachometer bias fault shifts the
    reading only, at the same stamps."""
    ns = '/tacho'
    measured = probe.collect(f'{ns}/joint_states', JointState)
    truth = probe.collect(f'{ns}/truth/joint_states', JointState)
    with start_wheel(tmp_path, ns, {'model': 'ideal', 'wheel.initial_speed': 2.0}) as proc:
        assert wait_for(lambda: len(measured.snapshot()) > 5 and len(truth.snapshot()) > 5), \
            proc.output()
        result = probe.set_parameters(f'{ns}/wheel_node', {'fault.tachometer': 'bias',
                                                           'fault.tachometer_bias': 0.25},
                                      atomically=True)[0]
        assert result.successful, result.reason
        assert wait_for(lambda: any(m.velocity[0] != 2.0 for m in measured.snapshot()))
        n = len(measured.snapshot())
        assert wait_for(lambda: len(measured.snapshot()) > n + 10)
    by_stamp = {stamp_ns(m): m for m in truth.snapshot()}
    pairs = [(m, by_stamp[stamp_ns(m)]) for m in measured.snapshot() if stamp_ns(m) in by_stamp]
    assert len(pairs) > 10
    for m, t in pairs:
        assert t.velocity[0] == 2.0
        assert m.velocity[0] in (2.0, 2.25)  # before the fault, and after it
        assert m.position[0] == t.position[0]
    assert pairs[-1][0].velocity[0] == 2.25
