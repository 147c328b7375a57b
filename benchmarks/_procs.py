"""The benchmarks' own ROS processes, one per command (run by `_harness.helper`):

    sub OUT TOPIC...          subscribe to JointState topics; arrival time (time.monotonic_ns at
                              the callback) and header stamp of every message; OUT.npz at the end,
                              OUT.count (messages per topic) twice a second
    pub NS RATE               the floor: a bare rclpy publisher of five topics (joint_states,
                              momentum, reaction_torque, imbalance, wrench) on absolute deadlines,
                              stamped t_start + round(k · 1e9 / RATE) like wheel_node (with
                              RW_ROS_CYCLE_PROBE, its cycles' times as the wheel's probe writes)
    echo NS                   the floor of latency: NS/cmd/torque echoed at once as the effort of
                              NS/joint_states
    step NS OUT N INTERVAL    N torque steps on NS/cmd/torque, +/-0.02 N·m, INTERVAL to 2·INTERVAL
                              s apart; the time to the first NS/joint_states showing each; OUT.json
    bare_node                 an rclpy node that only spins (the floor of shutdown)

Every process ends on SIGINT or SIGTERM with exit status 0 after writing its output.
"""

from __future__ import annotations

import json
import random
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

with warnings.catch_warnings():  # a third-party DeprecationWarning of lark (rosidl's parser)
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

import numpy as np
import rclpy
from geometry_msgs.msg import Vector3Stamped, WrenchStamped
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from rw_ros.interface.telemetry import TELEMETRY_QOS, stamp_ns
from rw_ros.nodes.conversions import qos_profile
from rw_ros.nodes.cycle_probe import CycleProbe

QOS = qos_profile(TELEMETRY_QOS)
"""As wheel_node's telemetry."""

STOP = threading.Event()
"""Set by SIGINT or SIGTERM: every process's loop ends on it (`_procs_loop.py`'s too)."""


def _on_signal(signum: int, frame: object) -> None:
    STOP.set()


def start_node(name: str) -> tuple[object, SingleThreadedExecutor]:
    """A bare rclpy node on SingleThreadedExecutor, SIGINT and SIGTERM setting STOP."""
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGINT, _on_signal)
    signal.signal(signal.SIGTERM, _on_signal)
    node = rclpy.create_node(name)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    return node, ex


def _end(node: object) -> None:
    node.destroy_node()
    rclpy.try_shutdown()


def sub(out: str, *topics: str) -> None:
    """Record (stamp, arrival) of every message on `topics` until a signal."""
    node, ex = start_node('bench_sub')
    data: dict[str, tuple[list[int], list[int]]] = {t: ([], []) for t in topics}

    def make(topic: str):  # noqa: ANN202
        stamps, arrivals = data[topic]

        def cb(msg: JointState) -> None:
            arrivals.append(time.monotonic_ns())
            stamps.append(stamp_ns(msg))
        return cb

    quiet = SubscriptionEventCallbacks(use_default_callbacks=False)  # as rw_ros.nodes.runtime's
    for t in topics:  # QUIET_SUBSCRIPTION: the receiver's own cost per message, lower
        node.create_subscription(JointState, t, make(t), QOS, event_callbacks=quiet)
    count = Path(out + '.count')
    next_count = 0.0
    while not STOP.is_set():
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() >= next_count:
            count.write_text(json.dumps({t: len(v[0]) for t, v in data.items()}))
            next_count = time.monotonic() + 0.5
    arrays = {}
    for i, (s, a) in enumerate(data.values()):
        arrays[f's{i}'], arrays[f'a{i}'] = np.array(s, np.int64), np.array(a, np.int64)
    np.savez(out + '.tmp.npz', topics=np.array(topics), **arrays)
    Path(out + '.tmp.npz').rename(out + '.npz')
    _end(node)


def _messages(ns: str) -> dict[str, object]:
    js = JointState(name=['wheel'], position=[0.0], velocity=[0.0], effort=[0.0])
    return {'joint_states': js, 'momentum': Vector3Stamped(),
            'reaction_torque': Vector3Stamped(), 'imbalance': WrenchStamped(),
            'wrench': WrenchStamped()}


def _publish_all(pubs: dict[str, object], msgs: dict[str, object], k: int, stamp: int) -> None:
    sec, nsec = divmod(stamp, 1_000_000_000)
    js = msgs['joint_states']
    js.position[0] = 0.001 * k
    js.velocity[0] = 1.0
    for name, msg in msgs.items():
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
        msg.header.frame_id = 'body'
        pubs[name].publish(msg)


def pub(ns: str, rate: str) -> None:
    """Publish five topics at `rate` Hz on absolute deadlines until a signal."""
    node, _ = start_node('bench_pub')
    rate_hz = float(rate)
    msgs = _messages(ns)
    pubs = {n: node.create_publisher(type(m), f'{ns}/{n}', QOS) for n, m in msgs.items()}
    probe = CycleProbe.from_env()  # the wheel's own probe rows: woke = computed (no physics)
    t0_wall, t0 = time.time_ns(), time.monotonic_ns()
    k = 0
    while not STOP.is_set():
        offset = round(k * 1e9 / rate_hz)
        delay = (t0 + offset - time.monotonic_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        woke = time.monotonic_ns()
        _publish_all(pubs, msgs, k, t0_wall + offset)
        if probe is not None:
            probe.note(t0 + offset, woke, woke, time.monotonic_ns())
        k += 1
    if probe is not None:
        probe.save()
    _end(node)


def echo(ns: str) -> None:
    """Echo each NS/cmd/torque at once as the effort of NS/joint_states."""
    node, ex = start_node('bench_echo')
    out = node.create_publisher(JointState, f'{ns}/joint_states', QOS)

    def cb(msg: Float64) -> None:
        stamp = time.time_ns()
        js = JointState(name=['wheel'], position=[0.0], velocity=[0.0], effort=[msg.data])
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        out.publish(js)
    node.create_subscription(Float64, f'{ns}/cmd/torque', cb, 10)
    while not STOP.is_set():
        ex.spin_once(timeout_sec=0.05)
    _end(node)


def step(ns: str, out: str, n: str, interval: str, phase: str = '0.01') -> None:
    """`n` torque steps; per step the seconds to the first joint_states whose effort shows it."""
    node, ex = start_node('bench_step')
    cmd = node.create_publisher(Float64, f'{ns}/cmd/torque', 10)
    seen: list[tuple[int, float]] = []
    node.create_subscription(JointState, f'{ns}/joint_states',
                             lambda m: seen.append((time.monotonic_ns(), m.effort[0])), QOS)
    result: dict[str, object] = {'latency_s': [], 'timeouts': 0}
    deadline = time.monotonic() + 30.0
    topic = f'{ns}/joint_states'
    while not STOP.is_set() and (cmd.get_subscription_count() == 0
                                 or not node.count_publishers(topic)):
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            result['error'] = f'no subscriber of cmd/torque or no publisher of {topic} within 30 s'
            break
    else:
        time.sleep(1.0)  # matched here is not yet matched there
    rng = random.Random(1)
    for i in range(int(n) + 3 if 'error' not in result else 0):  # the first 3 warm up
        if STOP.is_set():
            break
        value = 0.02 if i % 2 == 0 else -0.02
        # A random phase: the spin loop wakes on each telemetry arrival, so a command sent
        # straight from it keeps one phase to the publisher's cycle (biasing the wait for it).
        # At most `phase` s (one period): what arrives meanwhile waits in the executor, and a
        # longer backlog would delay the callback that times the answer.
        time.sleep(rng.uniform(0.0, float(phase)))
        seen.clear()
        t_send = time.monotonic_ns()
        cmd.publish(Float64(data=value))
        t_end = time.monotonic() + 1.0
        got = None
        while got is None and time.monotonic() < t_end and not STOP.is_set():
            ex.spin_once(timeout_sec=0.01)
            got = next((t for t, e in seen if e * value > 0 and abs(e) > 0.01), None)
        if i >= 3:
            if got is None:
                result['timeouts'] += 1
            else:
                result['latency_s'].append((got - t_send) / 1e9)
        pause = time.monotonic() + rng.uniform(float(interval), 2 * float(interval))
        while time.monotonic() < pause and not STOP.is_set():
            ex.spin_once(timeout_sec=0.005)
    Path(out + '.json').write_text(json.dumps(result))
    _end(node)


def bare_node() -> None:
    """Spin a node that does nothing until a signal."""
    node, ex = start_node('bench_bare')
    print('ready', flush=True)
    while not STOP.is_set():
        ex.spin_once(timeout_sec=0.05)
    _end(node)


if __name__ == '__main__':
    commands = {'sub': sub, 'pub': pub, 'echo': echo, 'step': step, 'bare_node': bare_node}
    commands[sys.argv[1]](*sys.argv[2:])
