"""wheel_node through real processes and DDS: topics, stamps, modes, limits, timeout, reset."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from node_helpers import (
    WAIT_S,
    Collector,
    Probe,
    WheelProcess,
    stamp_ns,
    status_values,
    statuses,
    stop_processes,
    wait_for,
    write_params,
)
from rclpy.qos import ReliabilityPolicy
from sensor_msgs.msg import JointState

from rw_ros.nodes.conversions import NSP_STATUS_KEYS, STATUS_KEYS, cycle_offset_ns

INERTIA = 0.031
RATE = 100.0
PERIOD_NS = 10_000_000
TOPICS = {'joint_states': JointState, 'momentum': Vector3Stamped,
          'reaction_torque': Vector3Stamped, 'imbalance': WrenchStamped, 'wrench': WrenchStamped,
          'status': DiagnosticArray}

NODES = {
    # ideal: closed forms, stamps, frames, refusals of current and speed, NaN and Inf
    '/t_ideal': {'model': 'ideal', 'frame_id': 'sc_body', 'joint_name': 'rw_joint',
                 'wheel.inertia': INERTIA, 'wheel.axis': [0.0, 1.0, 0.0]},
    # near_ideal: Coulomb friction, clipping, the command timeout, run-time parameters
    '/t_near': {'model': 'near_ideal', 'wheel.inertia': INERTIA, 'friction.coulomb': 0.002,
                'wheel.max_torque': 0.02, 'command_timeout': 0.3},
    # proposed: current and speed modes, bus voltage, reset
    '/t_prop': {'model': 'proposed', 'wheel.inertia': INERTIA, 'motor.max_current': 2.0,
                'motor.resistance': 1.0, 'friction.coulomb': 0.002},
}
COLLECTED = {'/t_ideal': tuple(TOPICS), '/t_near': ('status',),
             '/t_prop': ('joint_states', 'status')}
"""The topics the probe collects of each wheel: those its tests read. One Python probe taking
all six of three wheels at 100 Hz fell tens of seconds behind on a loaded machine."""


class Wheel:
    """One running node and the probe's collectors of its topics."""

    def __init__(self, ns: str, proc: WheelProcess, topics: dict[str, Collector]) -> None:
        self.ns = ns
        self.fqn = f'{ns}/wheel_node'
        self.proc = proc
        self.topics = topics

    def status(self) -> list[dict[str, str]]:
        """Every status so far, as dicts with stamp_ns."""
        return statuses(self.topics['status'])

    def latest(self) -> dict[str, str]:
        """The newest status."""
        return status_values(self.topics['status'].last())

    def wait_status(self, predicate, timeout: float = WAIT_S,  # noqa: ANN001
                    since: int | None = None) -> dict[str, str]:
        """The first status after now (or index `since`) satisfying predicate; fails if none."""
        seen = len(self.topics['status'].snapshot()) if since is None else since

        def check() -> dict[str, str] | None:
            for s in statuses(self.topics['status'], seen):
                if predicate(s):
                    return s
            return None
        found = wait_for(check, timeout)
        assert found, f'{self.ns}: no such status; last: {self.latest()}'
        return found

    def wait_reset(self, since: int) -> dict[str, str]:
        """The first status after index `since` whose model time fell (or stood): the first of
        the run after a reset (cycle 1 at rest; a later one if the node, behind its schedule on
        a busy machine, skipped cycles to catch up)."""
        def check() -> dict[str, str] | None:
            got = statuses(self.topics['status'], max(0, since - 1))
            return next((b for a, b in zip(got, got[1:], strict=False)
                         if float(b['model_time_s']) <= float(a['model_time_s'])), None)
        found = wait_for(check)
        assert found, f'{self.ns}: no reset seen; last: {self.latest()}'
        return found

    def t_start_ns(self) -> int:
        """t_start from any status before a reset: stamp minus the offset of its cycle."""
        s = self.status()[0]
        k = round(float(s['model_time_s']) * RATE)
        return int(s['stamp_ns']) - cycle_offset_ns(k, RATE)


@pytest.fixture(scope='module')
def probe() -> Iterator[Probe]:
    p = Probe('test_wheel_node_probe')
    yield p
    p.close()


@pytest.fixture(scope='module')
def wheels(probe: Probe, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Wheel]]:
    tmp = tmp_path_factory.mktemp('wheel_node')
    out: dict[str, Wheel] = {}
    try:
        for ns, values in NODES.items():
            topics = {t: probe.collect(f'{ns}/{t}', TOPICS[t]) for t in COLLECTED[ns]}
            params = write_params(tmp, f'{ns[1:]}.yaml', values)
            proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                                Path(tmp, f'{ns[1:]}.log'))
            out[ns] = Wheel(ns, proc, topics)
        for w in out.values():
            # each topic is matched on its own: wait until every one of them has delivered
            assert wait_for(lambda w=w: all(len(c.snapshot()) > 5 for c in w.topics.values())), \
                f'{w.ns} does not publish on every topic:\n{w.proc.output()}'
        yield out
    finally:
        codes = stop_processes(w.proc for w in out.values())
        for w in out.values():
            assert codes[w.proc] == 0, f'{w.ns} exit status {codes[w.proc]}:\n{w.proc.output()}'


def test_topics_types_and_services(probe: Probe, wheels: dict[str, Wheel]) -> None:
    expected = {f'/t_ideal/{t}': f'{k.__module__.split(".")[0]}/msg/{k.__name__}'
                for t, k in TOPICS.items()}
    expected |= {'/diagnostics': 'diagnostic_msgs/msg/DiagnosticArray'}
    expected |= {f'/t_ideal/{t}': 'std_msgs/msg/Float64'
                 for t in ('cmd/torque', 'cmd/current', 'cmd/speed', 'bus_voltage')}

    def seen() -> bool:
        names = dict(probe.node.get_topic_names_and_types())
        return all(expected[t] in names.get(t, []) for t in expected)
    assert wait_for(seen), dict(probe.node.get_topic_names_and_types())
    services = dict(probe.node.get_service_names_and_types())
    assert services['/t_ideal/wheel_node/reset'] == ['std_srvs/srv/Trigger']
    assert '/t_ideal/wheel_node/set_parameters_atomically' in services
    for t in TOPICS:
        infos = probe.node.get_publishers_info_by_topic(f'/t_ideal/{t}')
        assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.RELIABLE], t
    for t in ('cmd/torque', 'cmd/current', 'cmd/speed', 'bus_voltage'):
        infos = probe.node.get_subscriptions_info_by_topic(f'/t_ideal/{t}')
        # best effort: connects to reliable and best-effort publishers alike
        assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.BEST_EFFORT], t


def test_frames_joint_name_and_status_keys(wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    for topic in TOPICS:
        assert w.topics[topic].last().header.frame_id == 'sc_body', topic
    js = w.topics['joint_states'].last()
    assert list(js.name) == ['rw_joint']
    assert len(js.position) == len(js.velocity) == len(js.effort) == 1
    status = w.topics['status'].last().status[0]
    assert [kv.key for kv in status.values][:len(STATUS_KEYS)] == list(STATUS_KEYS)
    assert not {kv.key for kv in status.values} & set(NSP_STATUS_KEYS)  # no NSP: no NSP keys
    assert status.name == '/t_ideal/wheel_node: wheel'
    assert status.hardware_id == '/t_ideal'
    assert w.latest()['mode'] == 'idle'


def test_stamps_exact_on_every_topic(wheels: dict[str, Wheel]) -> None:
    for w in wheels.values():
        assert wait_for(lambda w=w: len(w.topics['status'].snapshot()) > 50)
        t_start = w.t_start_ns()
        stamps = []
        for s in w.status()[:50]:
            k = round(float(s['model_time_s']) * RATE)
            assert int(s['stamp_ns']) == t_start + cycle_offset_ns(k, RATE)
            stamps.append(int(s['stamp_ns']))
        assert stamps == sorted(set(stamps)), 'a cycle doubled or out of order'
        for topic in w.topics:
            # Every stamp sits on the cycle grid. A sample lost while discovery completes is no
            # error (volatile reliable delivery starts at the match), so no topic is required
            # to hold every cycle that status holds.
            got = [stamp_ns(m) for m in w.topics[topic].snapshot()]
            on_grid = [t_start + cycle_offset_ns(round((s - t_start) / PERIOD_NS), RATE)
                       for s in got]
            assert got == on_grid, topic
            assert got == sorted(set(got)), f'{topic}: a cycle doubled or out of order'


LOST_S = 0.5
"""Time after a send (s, on the statuses' stamps) within which a command shows in the status
once it arrived."""

COMMAND_KEYS = ('mode', 'command', 'command_clipped', 'bus_voltage_v', 'rejected_commands')
"""Status keys that a command received changes (unless the wheel already had it)."""


def _already(status: dict[str, str], topic: str, value: float) -> bool:
    """Whether the wheel already has this command, so that its arrival changes nothing seen."""
    if topic == 'bus_voltage':
        return float(status['bus_voltage_v']) == value
    return status['mode'] == topic.removeprefix('cmd/') and float(status['command']) == value


def _send_until(w: Wheel, probe: Probe, topic: str, value: float, predicate,  # noqa: ANN001
                reliable: bool = True, resend: bool = True) -> dict[str, str]:
    """Send a command (again, if a best-effort sample was lost) until a status shows its effect.

    A sample counts as lost once statuses stamped LOST_S past the send (the wheels here run on
    the system clock, which stamps their cycles) have come and none shows the command arrived
    (COMMAND_KEYS unchanged), never on the probe's wall time alone: on a busy machine statuses
    reach the probe seconds late, so the newest one seen at the send can be seconds old, and a
    command sent again too soon would restart what the test times (a command timeout, say). The
    effect itself may take longer. A wheel catching up under load can take a command later than
    that too: where a second copy would change what is measured, `resend=False` sends once
    (after the handshake) and waits WAIT_S."""
    for _ in range(3 if resend else 1):
        seen = len(w.topics['status'].snapshot())
        before = statuses(w.topics['status'], seen - 1)[-1] if seen else None
        sent_ns = time.time_ns()
        probe.send(f'{w.ns}/{topic}', value, reliable)

        def effect(seen: int = seen, before: dict[str, str] | None = before,
                   sent_ns: int = sent_ns) -> dict[str, str] | str | None:
            new = statuses(w.topics['status'], seen)
            found = next((s for s in new if predicate(s)), None)
            if found is not None:
                return found
            if before is None or not new or _already(before, topic, value) or \
                    int(new[-1]['stamp_ns']) <= sent_ns + LOST_S * 1e9:
                return None
            arrived = any(s[k] != before[k] for s in new for k in COMMAND_KEYS)
            return None if arrived or not resend else 'lost'

        found = wait_for(effect, WAIT_S)
        if isinstance(found, dict):
            return found
        if found is None:
            break
    raise AssertionError(f'{w.ns}: {topic} {value} had no effect; last: {w.latest()}')


def test_speed_after_torque_step_is_the_closed_form(probe: Probe,
                                                    wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    tau = 0.0062  # N·m: 0.2 rad/s² on 0.031 kg·m²
    alpha = tau / INERTIA
    t_start = w.t_start_ns()
    first = _send_until(w, probe, 'cmd/torque', tau, lambda s: s['mode'] == 'torque')
    assert float(first['command']) == tau
    k0 = (int(first['stamp_ns']) - t_start) // PERIOD_NS
    assert wait_for(lambda: len([m for m in w.topics['joint_states'].snapshot()
                                 if stamp_ns(m) > int(first['stamp_ns'])]) >= 30)
    joints = {(stamp_ns(m) - t_start) // PERIOD_NS: m for m in w.topics['joint_states'].snapshot()}
    moms = {(stamp_ns(m) - t_start) // PERIOD_NS: m for m in w.topics['momentum'].snapshot()}
    reacts = {(stamp_ns(m) - t_start) // PERIOD_NS: m for m in w.topics['reaction_torque']
              .snapshot()}
    ks = [k for k in range(k0 + 1, k0 + 30) if k in joints and k - 1 in joints]
    assert len(ks) >= 20
    for k in ks:
        t_k = k * PERIOD_NS * 1e-9
        omega = joints[k].velocity[0]
        # ω(t) = τ (t − t_cmd) / I, where the command took effect at a physics step (1 ms grid)
        t_cmd = t_k - omega / alpha
        assert abs(t_cmd * 1e3 - round(t_cmd * 1e3)) < 1e-6, (k, t_cmd)
        assert omega - joints[k - 1].velocity[0] == pytest.approx(alpha * 0.01, rel=1e-9)
        assert joints[k].effort[0] == pytest.approx(tau, rel=1e-12)
        # H = I ω â with â = body y; reaction torque · period = −ΔH
        if k in moms and k - 1 in moms and k in reacts:
            h, h_prev = moms[k].vector, moms[k - 1].vector
            assert (h.x, h.z) == (0.0, 0.0)
            assert h.y == pytest.approx(INERTIA * omega, rel=1e-12)
            assert reacts[k].vector.y * 0.01 == pytest.approx(-(h.y - h_prev.y), rel=1e-9)


def test_current_and_speed_refused_without_a_motor(probe: Probe,
                                                   wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    before = w.latest()
    rejected = int(before['rejected_commands'])
    probe.send('/t_ideal/cmd/current', 1.0)
    probe.send('/t_ideal/cmd/speed', 10.0)
    after = w.wait_status(lambda s: int(s['rejected_commands']) >= rejected + 2)
    assert int(after['rejected_commands']) == rejected + 2
    assert after['mode'] == before['mode']
    assert after['command'] == before['command']


def test_nan_and_inf_dropped_and_the_node_keeps_publishing(probe: Probe,
                                                           wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    before = w.latest()
    rejected = int(before['rejected_commands'])
    for bad in (math.nan, math.inf, -math.inf):
        probe.send('/t_ideal/cmd/torque', bad)
    after = w.wait_status(lambda s: int(s['rejected_commands']) >= rejected + 3)
    assert int(after['rejected_commands']) == rejected + 3
    assert (after['mode'], after['command']) == (before['mode'], before['command'])
    # still publishing, stamps still on the grid, finite state
    later = w.wait_status(lambda s: int(s['stamp_ns']) >= int(after['stamp_ns']) + 20 * PERIOD_NS)
    assert (int(later['stamp_ns']) - w.t_start_ns()) % PERIOD_NS == 0
    assert math.isfinite(float(later['speed_rad_s']))
    # the refusals are summarised in one line at most once a second, off the physics thread
    assert wait_for(lambda: 'refused since the last report: 3 cmd/torque' in w.proc.output()
                    or 'cmd/torque (last: non-finite' in w.proc.output()), w.proc.output()


def test_clipping_flagged_from_a_best_effort_publisher(probe: Probe,
                                                       wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_near']
    s = _send_until(w, probe, 'cmd/torque', 0.05, lambda s: s['command_clipped'] == 'true',
                    reliable=False)
    assert float(s['command']) == 0.02  # wheel.max_torque
    assert int(s['clipped_commands']) >= 1
    msg = w.topics['status'].last().status[0]
    assert msg.level == DiagnosticStatus.WARN
    s = _send_until(w, probe, 'cmd/torque', -0.01, lambda s: s['command'] == '-0.01')
    assert s['command_clipped'] == 'false'


def test_coulomb_spin_up_and_the_timeout(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_near']
    seen = len(w.topics['status'].snapshot())
    probe.reset(w.fqn)
    w.wait_reset(seen)
    tau, tau_c = 0.01, 0.002
    on = _send_until(w, probe, 'cmd/torque', tau, lambda s: s['mode'] == 'torque', resend=False)
    # the first idle status after `on`, however late the probe took either
    off = w.wait_status(lambda s: s['mode'] == 'idle' and int(s['stamp_ns']) > int(on['stamp_ns']),
                        since=0)
    assert off['faults'] == 'command_timeout'
    assert float(off['command']) == 0.0
    # idle 0.3 s (model time) after the command took effect, to within one cycle
    span_s = float(off['model_time_s']) - float(on['model_time_s'])
    assert 0.3 - 0.011 <= span_s <= 0.3 + 0.011
    # Coulomb spin-up: ω grows by (τ − τ_c) · period / I per full cycle while driven
    driven = [s for s in w.status()
              if int(on['stamp_ns']) <= int(s['stamp_ns']) < int(off['stamp_ns'])]
    steps = [float(b['speed_rad_s']) - float(a['speed_rad_s'])
             for a, b in zip(driven[1:], driven[2:], strict=False)
             if int(b['stamp_ns']) - int(a['stamp_ns']) == PERIOD_NS and b['mode'] == 'torque']
    assert len(steps) >= 10
    for d in steps[:-1]:
        assert d == pytest.approx((tau - tau_c) * 0.01 / INERTIA, rel=1e-9)
    # a new command clears the flag
    s = _send_until(w, probe, 'cmd/torque', 0.0, lambda s: s['mode'] == 'torque')
    assert s['faults'] == ''


def test_current_mode_and_bus_voltage(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_prop']
    s = _send_until(w, probe, 'cmd/current', 1.5, lambda s: s['mode'] == 'current'
                    and float(s['current_a']) == 1.5)
    assert float(s['command']) == 1.5
    s = _send_until(w, probe, 'cmd/current', 5.0, lambda s: s['command_clipped'] == 'true')
    assert float(s['command']) == 2.0 and float(s['current_a']) == 2.0  # motor.max_current
    js = w.topics['joint_states'].last()
    assert js.effort[0] == pytest.approx(0.029 * 2.0, rel=1e-9)
    s = _send_until(w, probe, 'bus_voltage', 24.0, lambda s: s['bus_voltage_v'] == '24.0')
    rejected = int(s['rejected_commands'])
    probe.send('/t_prop/bus_voltage', math.nan)
    s = w.wait_status(lambda s: int(s['rejected_commands']) == rejected + 1)
    assert s['bus_voltage_v'] == '24.0'


def test_speed_mode_reaches_its_set_point(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_prop']
    _send_until(w, probe, 'cmd/speed', 20.0, lambda s: s['mode'] == 'speed')
    s = w.wait_status(lambda s: abs(float(s['speed_rad_s']) - 20.0) < 0.05, timeout=3 * WAIT_S)
    assert s['mode'] == 'speed' and float(s['command']) == 20.0


def test_reset_back_to_the_initial_state(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_prop']
    _send_until(w, probe, 'cmd/torque', 0.02, lambda s: float(s['speed_rad_s']) > 1.0)
    probe.send('/t_prop/cmd/torque', math.inf)
    w.wait_status(lambda s: int(s['rejected_commands']) > 0)
    seen = len(w.topics['status'].snapshot())
    response = probe.reset(w.fqn)
    assert response.success
    s = w.wait_reset(seen)
    assert (s['mode'], s['rejected_commands'], s['clipped_commands']) == ('idle', '0', '0')
    assert float(s['current_a']) == 0.0
    # stamps keep their grid through a reset: no cycle skipped or doubled
    assert (int(s['stamp_ns']) - w.t_start_ns()) % PERIOD_NS == 0


def test_runtime_parameter_change_takes_effect(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    [r] = probe.set_parameters(w.fqn, {'wheel.max_torque': 0.001})
    assert r.successful, r.reason
    s = _send_until(w, probe, 'cmd/torque', 0.005, lambda s: s['command_clipped'] == 'true')
    assert float(s['command']) == 0.001
    [r] = probe.set_parameters(w.fqn, {'wheel.max_torque': 0.0})
    assert r.successful, r.reason
    s = _send_until(w, probe, 'cmd/torque', 0.005, lambda s: s['command'] == '0.005')
    assert s['command_clipped'] == 'false'


def test_runtime_parameters_refused_with_a_reason(probe: Probe, wheels: dict[str, Wheel]) -> None:
    fqn = wheels['/t_near'].fqn
    [r] = probe.set_parameters(fqn, {'wheel.inertia': 1.0})
    assert not r.successful and r.reason  # structural: read-only
    [r] = probe.set_parameters(fqn, {'friction.coulomb': -1.0})
    assert not r.successful
    [r] = probe.set_parameters(fqn, {'friction.coulomb': 1})  # an integer for a double
    assert not r.successful
    # atomically: static below the new Coulomb friction refuses both
    [r] = probe.set_parameters(fqn, {'friction.coulomb': 0.004, 'friction.static': 0.003},
                               atomically=True)
    assert not r.successful and 'friction.static' in r.reason
    [r] = probe.set_parameters(fqn, {'friction.coulomb': 0.004, 'friction.static': 0.005},
                               atomically=True)
    assert r.successful, r.reason


def test_friction_change_applies_at_a_cycle_boundary(probe: Probe,
                                                     wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_near']
    [r] = probe.set_parameters(w.fqn, {'command_timeout': 0.0, 'friction.static': 0.002,
                                       'friction.coulomb': 0.002}, atomically=True)
    assert r.successful, r.reason
    tau = 0.01
    _send_until(w, probe, 'cmd/torque', tau, lambda s: float(s['speed_rad_s']) > 0.5)
    [r] = probe.set_parameters(w.fqn, {'friction.coulomb': 0.006, 'friction.static': 0.006},
                               atomically=True)
    assert r.successful, r.reason
    expected = (tau - 0.006) * 0.01 / INERTIA

    def changed() -> bool:
        ss = w.status()[-12:]
        return len([1 for a, b in zip(ss, ss[1:], strict=False) if abs(float(b['speed_rad_s'])
                    - float(a['speed_rad_s']) - expected) < 1e-12]) >= 5
    assert wait_for(changed), w.status()[-5:]
    # every cycle's speed step is either the old or the new friction's: nothing in between
    ss = [s for s in w.status() if float(s['speed_rad_s']) > 0.5][-40:]
    old = (tau - 0.002) * 0.01 / INERTIA
    for a, b in zip(ss, ss[1:], strict=False):
        if int(b['stamp_ns']) - int(a['stamp_ns']) == PERIOD_NS:
            d = float(b['speed_rad_s']) - float(a['speed_rad_s'])
            assert min(abs(d - old), abs(d - expected)) < 1e-12, d
    probe.send(f'{w.ns}/cmd/torque', 0.0)


def test_diagnostics_at_1_hz(probe: Probe, wheels: dict[str, Wheel]) -> None:
    diag = probe.collect('/diagnostics', DiagnosticArray)

    def two() -> list:
        return [m for m in diag.snapshot() if m.status[0].hardware_id == '/t_prop'][:2]
    got = wait_for(lambda: len(two()) == 2, timeout=WAIT_S) and two()
    assert got
    a, b = got
    assert stamp_ns(b) - stamp_ns(a) == 100 * PERIOD_NS  # every publish_rate cycles: 1 s
    keys = {kv.key: kv.value for kv in b.status[0].values}
    assert set(STATUS_KEYS) <= set(keys)
    assert float(keys['achieved_rate_hz']) > 0.0
    assert float(keys['worst_period_error_ms']) >= 0.0


def test_nothing_a_publisher_sends_stops_the_node(probe: Probe, wheels: dict[str, Wheel]) -> None:
    w = wheels['/t_ideal']
    [r] = probe.set_parameters(w.fqn, {'wheel.max_torque': 0.0})
    assert r.successful, r.reason
    for value in (1e308, -1e308, 5e-324, math.nan):
        probe.send('/t_ideal/cmd/torque', value)
    probe.send('/t_ideal/cmd/speed', 1e308)
    probe.send('/t_ideal/bus_voltage', -1e308)
    probe.send('/t_ideal/cmd/torque', 0.0)
    last = w.wait_status(lambda s: s['command'] == '0.0' and s['mode'] == 'torque')
    later = w.wait_status(lambda s: int(s['stamp_ns']) >= int(last['stamp_ns']) + 50 * PERIOD_NS)
    assert math.isfinite(float(later['speed_rad_s']))
    assert w.proc.proc.poll() is None, w.proc.output()
