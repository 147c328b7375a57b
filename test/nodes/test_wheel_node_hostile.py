"""wheel_node under hostile input (issue 14): floods, /clock abuse, reset storms, bad values.

Through real processes over DDS where the behaviour lives in the node; the pieces of the
runtime that need no process (the counter, the clock rules, the finiteness check) in-process.
"""

from __future__ import annotations

import dataclasses
import math
import re
import time
from collections.abc import Iterator
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from node_helpers import (
    Probe,
    WheelProcess,
    stamp_ns,
    statuses,
    wait_for,
    write_params,
)
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from rw_ros.model.wheel import Wheel
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.nodes.conversions import cycle_offset_ns, time_from_ns
from rw_ros.nodes.runtime import MAX_STAMP_NS, RefusalCounter, SimClock
from rw_ros.nodes.wheel_cycle import non_finite_field, zero_output

PERIOD_NS = 10_000_000  # 100 Hz
SUMMARY = 'refused since the last report'


@pytest.fixture(scope='module')
def probe() -> Iterator[Probe]:
    p = Probe('test_wheel_node_hostile_probe')
    yield p
    p.close()


def _summed(output: str, kind: str) -> int:
    """The refusals of `kind` over every summary line of a node's output."""
    return sum(int(m) for line in output.splitlines() if SUMMARY in line
               for m in re.findall(rf'(\d+) {re.escape(kind)}\b', line))


# ------------------------------------------------------------------------------ point 1
def test_a_flood_of_refused_commands_is_counted_and_summarised(probe: Probe,
                                                               tmp_path: Path) -> None:
    ns = '/t_flood'
    params = write_params(tmp_path, 'p.yaml', {'model': 'ideal'})
    status = probe.collect(f'{ns}/status', DiagnosticArray, depth=5000)
    diagnostics = probe.collect('/diagnostics', DiagnosticArray, depth=100)
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                      tmp_path / 'node.log') as proc:
        assert wait_for(lambda: len(status.snapshot()) > 5), proc.output()
        pub = probe.publisher(f'{ns}/cmd/torque', Float64)
        assert wait_for(lambda: pub.get_subscription_count() == 1)
        t0 = time.monotonic()
        sent = 0
        while time.monotonic() - t0 < 2.0:  # a few thousand NaN commands a second
            for _ in range(20):
                pub.publish(Float64(data=math.nan))
            sent += 20
            time.sleep(0.002)
        # a good one after the flood is applied; the wheel takes commands best effort, and one
        # sample can be lost behind thousands: sent again until a status shows it
        last = wait_for(lambda: (pub.publish(Float64(data=0.001)), next(
            (s for s in reversed(statuses(status)) if s['command'] == '0.001'), None))[1],
            interval=0.2)
        assert last, proc.output()[-2000:]
        refused = int(last['rejected_commands'])
        assert 0 < refused <= sent
        # every refusal counted in the summaries, which come at most once a second
        assert wait_for(lambda: _summed(proc.output(), 'cmd/torque') == refused, 5.0), \
            (refused, proc.output()[-2000:])
        span_s = time.monotonic() - t0
        lines = [x for x in proc.output().splitlines() if SUMMARY in x]
        assert len(lines) <= span_s + 2, lines
        assert 'cmd/torque refused' not in proc.output()  # no line per refusal
        # a wheel that refused input in the last second is never OK on /diagnostics
        assert wait_for(lambda: any(
            ns in st.name and st.level == b'\x01'
            and any(kv.key == 'refused_recently' and 'cmd/torque' in kv.value
                    for kv in st.values)
            for m in diagnostics.snapshot() for st in m.status), 10.0), \
            [(st.name, st.level, st.message) for m in diagnostics.snapshot() for st in m.status]
        got = statuses(status)
    # the loop never fell out of step: stamps and model time advance together
    ks = [round(float(s['model_time_s']) * 100.0) for s in got]
    assert ks == sorted(set(ks)), 'a cycle doubled or out of order'
    assert ks[-1] - ks[0] == (int(got[-1]['stamp_ns']) - int(got[0]['stamp_ns'])) // PERIOD_NS


# ------------------------------------------------------------------------------ point 2
def test_every_published_field_is_checked_for_finiteness() -> None:
    out = Wheel(WheelConfig()).initial_output()
    assert non_finite_field(out) is None
    for f in dataclasses.fields(out):
        value = getattr(out, f.name)
        if isinstance(value, float):
            bad = dataclasses.replace(out, **{f.name: math.inf})
        elif isinstance(value, np.ndarray):
            bad = dataclasses.replace(out, **{f.name: np.array([0.0, math.nan, 0.0])})
        else:
            continue
        assert non_finite_field(bad).startswith(f.name), f.name
        assert non_finite_field(zero_output(bad)) is None


def test_extreme_accepted_values_publish_finite_telemetry(probe: Probe, tmp_path: Path) -> None:
    """The issue's cases at the new bounds: fast, far out, with limits off; all finite."""
    ns = '/t_extreme'
    params = write_params(tmp_path, 'p.yaml', {
        'model': 'proposed', 'wheel.inertia': 1e-9, 'wheel.initial_speed': 1e4,
        'wheel.axis': [1e3, -1e3, 1e3], 'wheel.position': [1e3, 1e3, -1e3],
        'motor.bus_voltage': 1e4, 'motor.resistance': 1e-6, 'imbalance.static': 1.0,
        'imbalance.dynamic': 1.0})
    status = probe.collect(f'{ns}/status', DiagnosticArray)
    wrench = probe.collect(f'{ns}/wrench', WrenchStamped)
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                      tmp_path / 'node.log') as proc:
        assert wait_for(lambda: len(status.snapshot()) > 5 and wrench.last()), proc.output()
        probe.send(f'{ns}/bus_voltage', 1e9)
        probe.send(f'{ns}/cmd/torque', 1e9)
        n = len(status.snapshot())
        assert wait_for(lambda: len(status.snapshot()) > n + 100), proc.output()
        for s in statuses(status):
            assert 'physics_error' not in s['faults'], s
            assert all(math.isfinite(float(s[k])) for k in ('speed_rad_s', 'bus_power_w',
                                                            'motor_torque_nm', 'current_a'))
        for m in wrench.snapshot():
            w = m.wrench
            assert all(math.isfinite(v) for v in (w.force.x, w.force.y, w.force.z, w.torque.x,
                                                  w.torque.y, w.torque.z))


# ------------------------------------------------------------------------------ point 3
def _start_clock(clock: object, t0_ns: int, status: object) -> bool:
    """Publish the first /clock again until the node's cycle 0 arrives (discovery loses some)."""
    def started() -> bool:
        if status.snapshot():
            return True
        clock.publish(Clock(clock=time_from_ns(t0_ns)))
        return False
    return bool(wait_for(started, interval=0.1))


def _clock(sec: int, nanosec: int = 0) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    return msg


def test_clock_rules_in_process() -> None:
    """Invalid times refused and counted; back and far-forward jumps start a new epoch."""
    class Log:
        def __init__(self) -> None:
            self.lines: list[str] = []

        def warning(self, text: str, **kw: object) -> None:
            self.lines.append(text)

    log = Log()
    counter = RefusalCounter(log)
    clock = SimClock(counter, log, jump_limit_ns=10 * 10**9)
    msg = SimpleNamespace
    for sec, nsec in ((-1, 0), (0, 0), (5, 1_000_000_000)):
        clock.on_clock(msg(clock=msg(sec=sec, nanosec=nsec)))
    assert clock.state is None and counter.count('clock') == 3
    clock.on_clock(msg(clock=msg(sec=100, nanosec=0)))
    clock.on_clock(msg(clock=msg(sec=105, nanosec=0)))
    assert clock.state == (105 * 10**9, 0)
    clock.on_clock(msg(clock=msg(sec=104, nanosec=0)))  # back: a new epoch
    assert clock.state == (104 * 10**9, 1) and 'back' in log.lines[-1]
    clock.on_clock(msg(clock=msg(sec=104 + 10, nanosec=0)))  # at the limit: still continuous
    assert clock.state == (114 * 10**9, 1)
    clock.on_clock(msg(clock=msg(sec=10**6, nanosec=0)))  # far forward: a new epoch
    assert clock.state == (10**15, 2) and 'forward' in log.lines[-1]
    clock.on_clock(msg(clock=msg(sec=2**31, nanosec=0)))  # no stamp could carry it
    assert clock.state == (10**15, 2) and counter.count('clock') == 4
    assert '4 clock' in counter.report() and counter.report() is None


def test_clock_abuse_never_stops_freezes_replays_or_wraps(probe: Probe, tmp_path: Path) -> None:
    ns = '/t_clock'
    params = write_params(tmp_path, 'p.yaml', {'model': 'ideal'})
    status = probe.collect(f'{ns}/status', DiagnosticArray, depth=5000)
    clock = probe.publisher('/clock', Clock)
    torque = probe.publisher(f'{ns}/cmd/torque')

    def tick(t_ns: int) -> None:
        clock.publish(Clock(clock=time_from_ns(t_ns)))
        time.sleep(0.003)

    def until(predicate, t_ns: int) -> bool:  # noqa: ANN001
        """Publish t_ns again (the same time: no jump) until predicate holds.

        /clock is best effort: a lost first time after a jump or a lost last one would
        change the grid or the count, and the node must not be blamed for that.
        """
        return bool(wait_for(lambda: predicate() or tick(t_ns), interval=0.1))

    def stamps_after(t_ns: int) -> list[dict[str, str]]:
        return [s for s in statuses(status) if t_ns < int(s['stamp_ns']) < t_a]

    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}', '-p',
                       'use_sim_time:=true'], tmp_path / 'node.log') as proc:
        assert wait_for(lambda: probe.node.count_publishers(f'{ns}/status') == 1
                        and status.matched() and clock.get_subscription_count() >= 1
                        and torque.get_subscription_count() == 1), proc.output()
        # Seen in the graph is not yet matched on the wheel's side: cycle 0 (published once,
        # at the first clock) would be lost to a status reader the wheel has not matched, and
        # the clock stands still after it.
        probe.known_to(f'{ns}/wheel_node')
        # a first clock 0.2 s before the last time an int32-seconds stamp can carry
        t_a = MAX_STAMP_NS - 200_000_000
        assert _start_clock(clock, t_a, status), proc.output()
        for k in range(21):
            tick(t_a + cycle_offset_ns(k, 100.0))
        assert until(lambda: len(status.snapshot()) == 21, t_a + 20 * PERIOD_NS), \
            (len(status.snapshot()), proc.output())
        got = [int(s['stamp_ns']) for s in statuses(status)]
        assert got == [t_a + k * PERIOD_NS for k in range(21)] and max(got) <= MAX_STAMP_NS
        torque.publish(Float64(data=0.0031))
        # invalid clocks: refused, counted, the node runs on
        for i, bad in enumerate((_clock(-5), _clock(7, 1_500_000_000), _clock(0, 0))):
            assert wait_for(lambda i=i, bad=bad: _summed(proc.output(), 'clock') > i
                            or clock.publish(bad), interval=0.25), proc.output()
        assert len(status.snapshot()) == 21  # none of them moved the wheel
        assert proc.proc.poll() is None, proc.output()
        model_before = float(statuses(status)[-1]['model_time_s'])
        # back to 1000 s: a WARN, a new grid from there, flagged; the wheel carries on
        t_b = 1000 * 10**9
        assert until(lambda: 'jumped back' in proc.output(), t_b), proc.output()
        for k in range(1, 21):
            tick(t_b + cycle_offset_ns(k, 100.0))
        assert until(lambda: len([s for s in statuses(status) if int(s['stamp_ns']) < t_a])
                     == 20, t_b + 20 * PERIOD_NS), proc.output()
        after_b = [s for s in statuses(status) if int(s['stamp_ns']) < t_a]
        assert [int(s['stamp_ns']) for s in after_b] == [t_b + k * PERIOD_NS
                                                         for k in range(1, 21)]
        assert 'clock_jump' in after_b[0]['faults'].split(',')
        assert all('clock_jump' not in s['faults'] for s in after_b[1:])
        assert float(after_b[0]['model_time_s']) == pytest.approx(model_before + 0.01)
        # forward by 1e6 s: skipped to, flagged, not replayed
        t_c = t_b + 10**15
        assert until(lambda: 'jumped forward' in proc.output(), t_c), proc.output()
        for k in range(1, 11):
            tick(t_c + cycle_offset_ns(k, 100.0))
        assert until(lambda: len(stamps_after(t_c)) == 10, t_c + 10 * PERIOD_NS), \
            (stamps_after(t_c), proc.output())
        assert len(stamps_after(t_b + 20 * PERIOD_NS)) == 10  # nothing in between
        first_c = stamps_after(t_c)[0]
        assert int(first_c['stamp_ns']) == t_c + PERIOD_NS
        assert 'clock_jump' in first_c['faults'].split(',')
        assert proc.stop() == 0, proc.output()
    assert 'Traceback' not in proc.output()


# ------------------------------------------------------------------------------ point 7
def test_a_reset_storm_is_coalesced_into_one_reset_per_cycle(probe: Probe,
                                                             tmp_path: Path) -> None:
    """200 resets within one (simulated) cycle: every call answered, the wheel reset once."""
    ns = '/t_resets'
    params = write_params(tmp_path, 'p.yaml', {'model': 'ideal'})
    status = probe.collect(f'{ns}/status', DiagnosticArray, depth=5000)
    diag = probe.collect('/diagnostics', DiagnosticArray)
    clock = probe.publisher('/clock', Clock)
    with WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}', '-p',
                       'use_sim_time:=true'], tmp_path / 'node.log') as proc:
        assert wait_for(lambda: probe.node.count_publishers(f'{ns}/status') == 1
                        and clock.get_subscription_count() >= 1), proc.output()
        t0 = 50 * 10**9
        assert _start_clock(clock, t0, status), proc.output()
        for k in range(6):
            clock.publish(Clock(clock=time_from_ns(t0 + cycle_offset_ns(k, 100.0))))
            time.sleep(0.003)
        last = Clock(clock=time_from_ns(t0 + cycle_offset_ns(5, 100.0)))
        # /clock is best effort: the last time is sent again (no jump) until it has arrived
        assert wait_for(lambda: len(status.snapshot()) == 6 or clock.publish(last),
                        interval=0.1), proc.output()
        # the clock stands still: all of them arrive within one cycle, answered one by one
        answers = [probe.reset(f'{ns}/wheel_node') for _ in range(201)]
        assert all(a.success for a in answers)
        assert sum(1 for a in answers if 'already requested' in a.message) == 200
        for k in range(6, 101):  # on to cycle 100, where the diagnostics are published
            clock.publish(Clock(clock=time_from_ns(t0 + cycle_offset_ns(k, 100.0))))
            time.sleep(0.003)
        mine = lambda: [m for m in diag.snapshot()  # noqa: E731
                        if m.status[0].hardware_id == ns]
        last = Clock(clock=time_from_ns(t0 + cycle_offset_ns(100, 100.0)))
        assert wait_for(lambda: mine() or clock.publish(last), interval=0.1), proc.output()
        values = {kv.key: kv.value for kv in mine()[-1].status[0].values}
        assert values['resets_requested'] == '201'
        assert values['resets_applied'] == '1'
        # cycle 100's status may come after the diagnostics (two topics), or its /clock may have
        # been lost (best effort; the diagnostics came at cycle 99): sent again until it arrives
        assert wait_for(lambda: stamp_ns(status.snapshot()[-1]) == t0 + 100 * PERIOD_NS
                        or clock.publish(last), interval=0.1), \
            (stamp_ns(status.snapshot()[-1]), proc.output())
        times = [float(s['model_time_s']) for s in statuses(status)]
        assert sum(1 for a, b in zip(times, times[1:], strict=False) if b < a) == 1, times
