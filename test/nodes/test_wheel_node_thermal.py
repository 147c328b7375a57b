"""wheel_node's bearing temperature and harmonic parameters through real processes (issue 11)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from node_helpers import (
    Probe,
    WheelProcess,
    stamp_ns,
    start_wheel,
    statuses,
    wait_for,
    write_params,
)
from sensor_msgs.msg import Temperature

H = 'imbalance.harmonics.'


@pytest.fixture
def probe() -> Iterator[Probe]:
    p = Probe('thermal_probe')
    yield p
    p.close()


def test_the_temperature_topic_carries_the_status_value(tmp_path: Path, probe: Probe) -> None:
    """A stalled wheel heated by 1.5 A in 2 Ω (τ = 1 s): `temperature` (sensor_msgs/Temperature,
    °C, variance 0) received by another process equals `status`'s temperature_c at every common
    stamp, rises towards T_amb + P R_th, and /diagnostics carries it too."""
    values = {'model': 'proposed', 'friction.coulomb': 0.5, 'friction.static': 1.0,
              'motor.resistance': 2.0, 'thermal.enable': True, 'thermal.heat_capacity': 1.0,
              'thermal.thermal_resistance': 1.0, 'thermal.ambient_temperature_c': 20.0,
              'thermal.initial_temperature_c': 20.0}
    temps = probe.collect('/th/temperature', Temperature)
    status = probe.collect('/th/status', DiagnosticArray)
    diagnostics = probe.collect('/diagnostics', DiagnosticArray)
    with start_wheel(tmp_path, '/th', values) as proc:
        assert wait_for(temps.last), proc.output()
        probe.send('/th/cmd/current', 1.5, reliable=False)
        assert wait_for(lambda: temps.last().temperature > 22.0, 20.0), proc.output()
        assert wait_for(lambda: any(
            kv.key == 'temperature_c' for m in diagnostics.snapshot() for s in m.status
            if s.hardware_id.endswith('/th') for kv in s.values), 20.0), proc.output()
    by_stamp = {int(s['stamp_ns']): s for s in statuses(status)}
    got = temps.snapshot()
    common = [m for m in got if stamp_ns(m) in by_stamp]
    assert len(common) > 50
    for m in common:
        assert m.temperature == float(by_stamp[stamp_ns(m)]['temperature_c'])  # bit for bit
        assert m.variance == 0.0
        assert m.header.frame_id == 'body'
    t = [m.temperature for m in got]
    assert t[0] == 20.0 and max(t) <= 20.0 + 1.5 * 1.5 * 2.0 * 1.0
    assert all(b >= a for a, b in zip(t, t[1:], strict=False))  # heated only: it never falls


def test_harmonics_are_ros_parameters_of_equal_lengths(tmp_path: Path, probe: Probe) -> None:
    """The Masterson preset starts (nested YAML arrays as ROS reads them) and jitters at speed;
    a set's arrays change length only together (atomically), a lone change is refused naming
    the parameter, and imbalance.enable switches the jitter off at run time."""
    preset = Path(__file__).resolve().parents[2] / 'config' / 'presets'
    extra = write_params(tmp_path, 'speed.yaml', {'wheel.initial_speed': 100.0})
    imbalance = probe.collect('/hm/imbalance', WrenchStamped)
    node = '/hm/wheel_node'
    with WheelProcess(['--params-file', str(preset / 'masterson_harmonics.yaml'),
                       '--params-file', str(extra), '-r', '__ns:=/hm'],
                      tmp_path / 'hm.log') as proc:
        assert wait_for(imbalance.last), proc.output()
        assert abs(imbalance.last().wrench.force.x) + abs(imbalance.last().wrench.force.y) > 0.0
        [lone] = probe.set_parameters(node, {f'{H}force_numbers': [2.0]})
        assert not lone.successful
        assert f'{H}force_coefficients' in lone.reason, lone.reason
        [both] = probe.set_parameters(node, {f'{H}force_numbers': [2.0],
                                             f'{H}force_coefficients': [1e-7],
                                             f'{H}force_phases': [0.5]}, atomically=True)
        assert both.successful, both.reason
        values = probe.get_parameters(node, [f'{H}force_numbers'])
        assert list(values[0].double_array_value) == [2.0]
        [off] = probe.set_parameters(node, {'imbalance.enable': False})
        assert off.successful, off.reason
        imbalance.clear()
        assert wait_for(lambda: len(imbalance.snapshot()) > 20, 20.0), proc.output()
        late = imbalance.snapshot()[-5:]
        assert all(m.wrench.force.x == 0.0 and m.wrench.torque.x == 0.0 for m in late)
        assert proc.proc.poll() is None
