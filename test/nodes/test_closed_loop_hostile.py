"""The closed loop under hostile messages (issue 19): the audit's cases and a fuzz, live.

One loop of real processes (three wheels, the spacecraft, the controller) on the paced /clock,
shared by the module: each test injects its messages, then lets the loop run on and asserts
that every node still publishes, every output is finite, the refusals are counted and the
status says so. The in-process rules (bounds, stamps, files, CLI) are in test_hostile_inputs.py.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator, Sequence
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import QuaternionStamped, Vector3Stamped, WrenchStamped
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from loop_helpers import (
    CONTROLLER_STATUS,
    LEVELS,
    RUN_WAIT_S,
    WHEELS,
    Loop,
    loop_yaml,
    model_time_s,
)
from node_helpers import wait_for
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from rw_ros.interface.closed_loop import SPACECRAFT_TELEMETRY
from rw_ros.interface.telemetry import TOPIC_RATES, WHEEL_TELEMETRY
from rw_ros.model.spacecraft import (
    MAX_BODY_RATE_RAD_S,
    MAX_EXTERNAL_TORQUE_NM,
    MAX_QUATERNION_COMPONENT,
    MAX_WHEEL_MOMENTUM_NMS,
    MAX_WHEEL_SPEED_RAD_S,
    MAX_WHEEL_TORQUE_NM,
)
from rw_ros.nodes.conversions import message_class, time_from_ns
from rw_ros.nodes.spacecraft_node import CLOCK_START_NS

S = 1_000_000_000
HOSTILE = 'hostile'
"""The frame_id of every message a test injects: the probe hears its own, and leaves them out."""
# Subscribers of each topic: the nodes' and the probe's own (it listens to imu, status, torque
# and /clock); /clock: three wheels, the spacecraft's and the controller's time sources, probe.
CONTROLLER_STATUS_TOPIC = '/attitude_controller_node/status'
"""The controller's `~/status`, which the pacing spacecraft and the probe listen to."""
LISTENERS = {'/imu': 2, CONTROLLER_STATUS_TOPIC: 2, '/control_torque': 2, '/clock': 6,
             **{f'{ns}/{topic}': n for ns in WHEELS
                for topic, n in (('momentum', 3), ('joint_states', 2), ('wrench', 2),
                                 ('cmd/torque', 2))}}
# The outputs checked finite after every injection, besides imu, control_torque, attitude_error
# and the commands: each wheel's telemetry sent every cycle, the spacecraft's other topics.
OUTPUTS = {**{f'{ns}/{topic}': kind for ns in WHEELS for topic, kind in WHEEL_TELEMETRY.items()
              if topic not in TOPIC_RATES},
           **{f'/{topic}': kind for topic, kind in SPACECRAFT_TELEMETRY.items() if topic != 'imu'}}


class HostileLoop(Loop):
    """The live loop, its model time and statuses read from the nodes' messages only."""

    def spacecraft_imu(self) -> list[Imu]:
        return [m for m in super().spacecraft_imu() if m.header.frame_id != HOSTILE]

    def model_time(self) -> float:
        return max((model_time_s(m) for m in self.spacecraft_imu()[-5:]), default=-1.0)


@pytest.fixture(scope='module')
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Loop]:
    lp = HostileLoop(tmp_path_factory.mktemp('hostile'), loop_yaml())
    lp.torque = lp.probe.collect('/control_torque', Vector3Stamped, depth=10000)
    lp.error = lp.probe.collect('/attitude_error', Vector3Stamped, depth=10000)
    lp.commands = {ns: lp.probe.collect(f'{ns}/cmd/torque', Float64, depth=10000)
                   for ns in WHEELS}
    lp.outputs = {t: lp.probe.collect(t, message_class(kind), depth=10000)
                  for t, kind in OUTPUTS.items()}
    lp.checked = dict.fromkeys(OUTPUTS, 0)  # the outputs checked finite so far, per topic
    lp.injected = dict.fromkeys(WHEELS, 0)  # non-finite commands the fuzz sent, per wheel
    lp.pubs = {}
    try:
        lp.start_all()
        lp.run_until(1.0)
        yield lp
    finally:
        statuses = lp.close()
    assert statuses == dict.fromkeys(statuses, 0), statuses


# ------------------------------------------------------------------------------ helpers
def now_ns(lp: Loop) -> int:
    """The paced clock's latest time the probe has seen, ns."""
    return CLOCK_START_NS + round(lp.model_time() * 1e9)


def send(lp: Loop, topic: str, msgs: Sequence[Any]) -> None:
    """Publish messages on a topic once its node subscribers are matched."""
    pub = lp.pubs.get(topic)
    if pub is None:
        reliable = topic != '/clock'
        pub = lp.pubs[topic] = lp.probe.publisher(topic, type(msgs[0]), reliable=reliable)
        assert wait_for(lambda: pub.get_subscription_count() >= LISTENERS.get(topic, 1)), topic
        time.sleep(0.2)  # matched both ways: the node's side too
    for msg in msgs:
        pub.publish(msg)


def node_statuses(lp: Loop, name: str) -> list[dict[str, str]]:
    """Every status of a node (`name`) so far: its values, level, message and stamp."""
    out = []
    for msg in lp.status.snapshot():
        if msg.header.frame_id == HOSTILE:
            continue
        for s in msg.status:
            if s.name == name:
                values = {kv.key: kv.value for kv in s.values}
                values.update(level=LEVELS[s.level], message=s.message,
                              t=str(model_time_s(msg)))
                out.append(values)
    return out


def controller(lp: Loop) -> list[dict[str, str]]:
    """The controller's statuses so far."""
    return node_statuses(lp, CONTROLLER_STATUS[0])


def refused(lp: Loop) -> tuple[int, int]:
    """(spacecraft, controller) refused_inputs in their latest status."""
    sc, ctl = lp.spacecraft_status(), controller(lp)
    return (int(sc[-1]['refused_inputs']) if sc else 0,
            int(ctl[-1]['refused_inputs']) if ctl else 0)


def counted(lp: Loop, before: tuple[int, int], more: tuple[int, int] | list[int]) -> bool:
    """Whether (spacecraft, controller) refused_inputs reach `before` + `more` (bounded wait)."""
    return bool(wait_for(lambda: all(a >= b + m for a, b, m in zip(refused(lp), before, more,
                                                                     strict=True)), 30.0))


def run_on(lp: Loop, model_s: float = 1.0) -> float:
    """Let the loop run `model_s` further; that every node still publishes (the spacecraft's
    imu, the controller's torque and commands) and every output since is finite."""
    start = lp.model_time()
    n_torque = len(lp.torque.snapshot())
    n_cmd = {ns: len(c.snapshot()) for ns, c in lp.commands.items()}
    n_out = {t: len(c.snapshot()) for t, c in lp.outputs.items()}
    lp.run_until(start + model_s)
    assert wait_for(lambda: len(lp.torque.snapshot()) > n_torque + 2, RUN_WAIT_S), lp.logs()
    assert wait_for(lambda: all(len(c.snapshot()) > n_cmd[ns]
                                for ns, c in lp.commands.items()), RUN_WAIT_S), lp.logs()

    def silent() -> list[str]:
        return [t for t, c in lp.outputs.items() if len(c.snapshot()) <= n_out[t]]
    assert wait_for(lambda: not silent(), RUN_WAIT_S), silent()
    assert all(CLOCK_START_NS < m.header.stamp.sec * S + m.header.stamp.nanosec
               < CLOCK_START_NS + (start + 60.0) * S for m in lp.torque.snapshot()[n_torque:]
               if m.header.frame_id != HOSTILE)
    sc = lp.spacecraft_status()[-1]
    assert sc['wheels_timed_out'] == '' and sc['physics_errors'] == '0', sc
    assert_finite(lp)
    return start


def floats_of(msg: Any) -> Iterator[float]:
    """Every float of a message, its nested messages and arrays included (not the stamp)."""
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, float):
            yield value
        elif hasattr(value, 'get_fields_and_field_types'):
            yield from floats_of(value)
        elif not isinstance(value, str):
            try:
                yield from (float(v) for v in value if isinstance(v, float))
            except TypeError:  # not a sequence: an integer
                pass


def assert_finite(lp: Loop) -> None:
    """Every imu, control torque, attitude error and wheel command so far is finite (but the
    non-finite commands the fuzz sent itself), and every output of `OUTPUTS` since the last
    check."""
    for m in lp.spacecraft_imu():
        q, w = m.orientation, m.angular_velocity
        assert all(math.isfinite(v) for v in (q.x, q.y, q.z, q.w, w.x, w.y, w.z)), m
    for m in [*lp.torque.snapshot(), *lp.error.snapshot()]:
        if m.header.frame_id == HOSTILE:
            continue
        assert all(math.isfinite(v) for v in (m.vector.x, m.vector.y, m.vector.z)), m
    for ns, c in lp.commands.items():  # Float64 has no frame_id: the fuzz's own are counted
        assert sum(not math.isfinite(m.data) for m in c.snapshot()) <= lp.injected[ns], ns
    for topic, c in lp.outputs.items():
        msgs = c.snapshot()
        for m in msgs[lp.checked[topic]:]:
            if m.header.frame_id != HOSTILE:
                assert all(math.isfinite(v) for v in floats_of(m)), (topic, m)
        lp.checked[topic] = len(msgs)


def said(statuses: list[dict[str, str]], kind: str, since_s: float) -> dict[str, str] | None:
    """The first status after model time `since_s` that reports `kind` refused, not OK."""
    return next((s for s in statuses if float(s['t']) >= since_s and s['level'] != 'OK'
                 and kind in s.get('refused_recently', '')), None)


def vector(stamp_ns: int, x: float, y: float = 0.0, z: float = 0.0) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp, msg.header.frame_id = time_from_ns(stamp_ns), HOSTILE
    msg.vector.x, msg.vector.y, msg.vector.z = float(x), float(y), float(z)
    return msg


def imu(stamp_ns: int, q: Sequence[float] = (0.0, 0.0, 0.0, 1.0),
        rate: Sequence[float] = (0.0, 0.0, 0.0)) -> Imu:
    msg = Imu()
    msg.header.stamp, msg.header.frame_id = time_from_ns(stamp_ns), HOSTILE
    o = msg.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in q)
    w = msg.angular_velocity
    w.x, w.y, w.z = (float(v) for v in rate)
    return msg


def wrench(stamp_ns: int, x: float) -> WrenchStamped:
    msg = WrenchStamped()
    msg.header.stamp, msg.header.frame_id = time_from_ns(stamp_ns), HOSTILE
    msg.wrench.torque.x = float(x)
    return msg


def joints(stamp_ns: int, speed: float) -> JointState:
    msg = JointState(name=['wheel'], position=[0.0], velocity=[float(speed)])
    msg.header.stamp, msg.header.frame_id = time_from_ns(stamp_ns), HOSTILE
    return msg


def target(q: Sequence[float]) -> QuaternionStamped:
    msg = QuaternionStamped()
    msg.header.frame_id = HOSTILE
    msg.quaternion.x, msg.quaternion.y, msg.quaternion.z, msg.quaternion.w = (float(v)
                                                                              for v in q)
    return msg


def clock(sec: int, nanosec: int = 0) -> Clock:
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    return msg


# ------------------------------------------------------------------------------ the audit's cases
def test_a_future_stamped_imu_is_refused_and_the_controller_goes_on(live: Loop) -> None:
    """Point 1: an imu stamped now + 1e6 s was taken as the newest and stopped the loop."""
    before = refused(live)[1]
    t = live.model_time()
    send(live, '/imu', [imu(now_ns(live) + 1_000_000 * S)])
    run_on(live, 2.0)
    assert counted(live, (0, before), (0, 1))
    assert said(controller(live), 'imu', t), controller(live)[-3:]
    # The loop goes on: the controller hears the wheels again (the bug stopped it for good, every
    # status after it "wheels missing"). Not the last status alone: a late tick on a fast-paced
    # loop can run before the wheels' telemetry of its time has come in.
    n = len(controller(live))
    if controller(live)[-1]['wheels_missing']:
        run_on(live, 1.0)
    assert wait_for(lambda: any(s['wheels_missing'] == '' for s in controller(live)[n - 1:]),
                    30.0), controller(live)[-3:]


def test_an_impostor_wheel_pair_cannot_take_over_a_track(live: Loop) -> None:
    """Point 2: a /rw1 pair stamped +1000 s made model time jump and refused the real /rw1."""
    before = refused(live)[0]
    t = live.model_time()
    stamp = now_ns(live) + 1000 * S
    send(live, '/rw1/wrench', [wrench(stamp, 0.01)])
    send(live, '/rw1/momentum', [vector(stamp, 0.1)])
    run_on(live, 2.0)
    assert live.model_time() < t + 100.0  # no jump to the impostor's time
    assert counted(live, (before, 0), (2, 0))
    assert '/rw1' in live.spacecraft_status()[-1]['wheels_heard'].split(',')
    assert said(live.spacecraft_status(), '/rw1/wrench', t)


def test_a_huge_external_torque_is_refused_and_the_state_stays_finite(live: Loop) -> None:
    """Point 3: a finite 1e300 N·m made the body NaN for good, with status OK."""
    before = refused(live)[0]
    t = live.model_time()
    send(live, '/external_torque', [vector(0, 1e300, -1e300, 1e300),
                                    vector(0, MAX_EXTERNAL_TORQUE_NM * 2)])
    run_on(live, 1.0)
    assert counted(live, (before, 0), (2, 0))
    assert said(live.spacecraft_status(), 'external_torque', t)


def test_absurd_imu_rates_are_refused_and_the_commands_stay_finite(live: Loop) -> None:
    """Point 4: imu rates of 1e200 or 1e308 gave NaN control torques and commands."""
    before = refused(live)[1]
    stamp = now_ns(live)
    send(live, '/imu', [imu(stamp, rate=(1e200, 0.0, 0.0)), imu(stamp, rate=(1e308, 1e308, 0))])
    run_on(live, 1.0)
    assert counted(live, (0, before), (0, 2))


def test_an_absurd_target_is_refused_on_the_topic_and_as_a_parameter(live: Loop) -> None:
    """Point 5: [1e308, 1e308, 0, 0] was accepted, and every callback then failed."""
    before = refused(live)[1]
    t = live.model_time()
    send(live, '/target_attitude', [target((1e308, 1e308, 0.0, 0.0))])
    (result,) = live.probe.set_parameters('/attitude_controller_node',
                                          {'target_attitude': [1e308, 1e308, 0.0, 0.0]})
    assert not result.successful and 'target_attitude' in result.reason, result.reason
    run_on(live, 1.0)
    assert counted(live, (0, before), (0, 1))
    assert said(controller(live), 'target_attitude', t)
    assert all('callback' not in s.get('refused_recently', '') for s in controller(live))


def test_absurd_wheel_speeds_are_refused(live: Loop) -> None:
    """Point 8: joint_states of 1e300 rad/s were taken by the controller without a flag."""
    before = refused(live)[1]
    send(live, '/rw1/joint_states', [joints(now_ns(live), 1e300),
                                     joints(now_ns(live), MAX_WHEEL_SPEED_RAD_S * 10)])
    run_on(live, 1.0)
    assert counted(live, (0, before), (0, 2))


def test_a_negative_clock_is_a_refused_clock_not_a_callback_error(live: Loop) -> None:
    """Point 9: rclpy's time source raised on a negative /clock: counted as callback errors."""
    t = live.model_time()
    # best effort, depth 1 at rclpy's time source: sent a few times, over some time
    for _ in range(10):
        send(live, '/clock', [clock(-1), clock(-2**31)])
        time.sleep(0.05)
    run_on(live, 1.0)
    for statuses in (live.spacecraft_status(), controller(live)):
        assert said(statuses, 'clock', t), statuses[-2:]
        assert all('callback' not in s.get('refused_recently', '') for s in statuses)


# ------------------------------------------------------------------------------ the fuzz
FLOATS = st.one_of(st.sampled_from([0.0, -0.0, 1e-3, -0.5, 1.0, math.nan, math.inf, -math.inf,
                                    1e200, -1e300, 1e308, 5e4, 2e6]),
                   st.floats(-10.0, 10.0))
STAMPS = st.sampled_from(['now', 'zero', 'past', 'future', 'far', 'max'])
TOPICS = ('/imu', '/target_attitude', '/rw1/momentum', '/rw2/joint_states', '/rw3/wrench',
          '/external_torque', '/control_torque', CONTROLLER_STATUS_TOPIC, '/clock',
          # the wheels' own inputs: under the ideal model current and speed commands are
          # refused whatever their value; cmd/torque is the controller's too (the probe records
          # it, and counts the non-finite ones the fuzz sends)
          '/rw1/cmd/torque', '/rw2/cmd/current', '/rw3/cmd/speed', '/rw1/bus_voltage')


def _stamp(lp: Loop, which: str) -> int:
    now = now_ns(lp)
    return {'now': now, 'zero': 0, 'past': 1, 'future': now + 1000 * S,
            'far': now + 1_000_000 * S, 'max': (2**31 - 1) * S}[which]


def _bad(values: Sequence[float], bound: float) -> bool:
    return not all(math.isfinite(v) and abs(v) <= bound for v in values)


def _bad_quaternion(q: Sequence[float]) -> bool:
    return _bad(q, MAX_QUATERNION_COMPONENT) or math.fsum(v * v for v in q) < 1e-18


def _message(lp: Loop, topic: str, stamp: str, v: Sequence[float]) -> tuple[Any, int, int]:
    """(message, refusals certain at the spacecraft, at the controller): value refusals only,
    whatever the timing; stamps may or may not be refused depending on what was applied."""
    t = _stamp(lp, stamp)
    if topic == '/imu':
        q, rate = v[:4], v[4:7]
        return imu(t, q, rate), 0, int(_bad_quaternion(q) or _bad(rate, MAX_BODY_RATE_RAD_S))
    if topic == '/target_attitude':
        return target(v[:4]), 0, int(_bad_quaternion(v[:4]))
    if topic == '/rw1/momentum':
        bad = int(_bad(v[:3], MAX_WHEEL_MOMENTUM_NMS))
        return vector(t, *v[:3]), bad, bad
    if topic == '/rw2/joint_states':
        return joints(t, v[0]), 0, int(_bad(v[:1], MAX_WHEEL_SPEED_RAD_S))
    if topic == '/rw3/wrench':
        return wrench(t, v[0]), int(_bad(v[:1], MAX_WHEEL_TORQUE_NM)), 0
    if topic == '/external_torque':
        return vector(t, *v[:3]), int(_bad(v[:3], MAX_EXTERNAL_TORQUE_NM)), 0
    if topic == '/control_torque':
        return vector(t, *v[:3]), 0, 0
    if topic == '/rw1/cmd/torque':
        lp.injected['/rw1'] += not math.isfinite(v[0])
    if topic.startswith(('/rw1/cmd', '/rw2/cmd', '/rw3/cmd', '/rw1/bus')):  # counted elsewhere
        return Float64(data=float(v[0])), 0, 0
    if topic == CONTROLLER_STATUS_TOPIC:
        status = DiagnosticStatus(name=CONTROLLER_STATUS[0], values=[
            KeyValue(key='next_tick_ns', value=str(_stamp(lp, stamp) + round(v[0])
                                                   if math.isfinite(v[0]) else 'nan'))])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp, msg.header.frame_id = time_from_ns(t), HOSTILE
        return msg, 0, 0
    sec = -1 if v[0] != v[0] or v[0] < 0 else 0  # /clock: only invalid times (see below)
    return clock(sec, 0 if sec else 2**32 - 1), 0, 0


@settings(max_examples=8, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(burst=st.lists(st.tuples(st.sampled_from(TOPICS), STAMPS, st.lists(FLOATS, min_size=7,
                                                                          max_size=7)),
                      min_size=1, max_size=8))
def test_fuzz_every_subscribed_topic(live: Loop, burst: list[Any]) -> None:
    """Bursts on every topic the three nodes subscribe to, /clock with invalid times only (a
    valid far one is a clock jump, which the nodes follow by design): after each, every node
    publishes, all is finite, and every refusal a value makes certain on a reliable topic is
    counted (the wheels' best-effort commands are counted in test_wheel_node_hostile)."""
    before = refused(live)
    certain = [0, 0]
    for topic, stamp, values in burst:
        msg, sc, ctl = _message(live, topic, stamp, values)
        send(live, topic, [msg])
        certain[0] += sc
        certain[1] += ctl
    run_on(live, 0.5)
    assert counted(live, before, certain), (before, refused(live), certain, burst)
    for statuses in (live.spacecraft_status(), controller(live)):
        assert all('callback' not in s.get('refused_recently', '') for s in statuses)
