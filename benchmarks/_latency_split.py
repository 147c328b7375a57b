"""Where a command's latency goes: send → the stamp of the cycle that shows it → its arrival.

Part 2 of `make bench` times a `cmd/torque` step to the first `joint_states` whose effort has
the new sign. This probe does the same and splits each latency at that message's header stamp
(the end of the cycle that shows the command, on the node's system clock, as the sender's
`time.time_ns()`): before it, the command's transport and the wait for the cycle (the physics
step's hold); after it, the node's wake-up, cycle and publish and the telemetry's transport. The
bare echo of `_procs.py` is the floor (its stamp is the moment it echoes).

Cases: wheel_node (config/wheel.yaml) at publish/physics rates 1000/1000, 1000/10000 and
100/1000 Hz from rest (the ±0.02 N·m steps keep the wheel in the Stribeck band, where the core
integrates numerically), 1000/10000 Hz spinning at 50 rad/s, and the echo.

Not part of `make bench` (the leading underscore); a tool for benchmarks/CPU_PROFILE.md.

    python benchmarks/_latency_split.py [--steps 150]
"""

from __future__ import annotations

import argparse
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from _harness import Proc, helper, node_cmd, stop_all  # noqa: E402

from rw_ros.live.domain import use_free_domain  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
CASES = ((1000.0, 1000.0, 0.0), (1000.0, 10000.0, 0.0), (1000.0, 10000.0, 50.0),
         (100.0, 1000.0, 0.0))
"""(publish rate Hz, physics rate Hz, initial speed rad/s) of the wheels probed."""


def step_split(ns: str, steps: int, period_s: float = 1e-3) -> np.ndarray:
    """Torque steps to `ns`; rows of (send, stamp, arrival), system time ns."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    node = rclpy.create_node('latency_split')
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    cmd = node.create_publisher(Float64, f'{ns}/cmd/torque', 10)
    seen: list[tuple[int, int, float]] = []
    node.create_subscription(JointState, f'{ns}/joint_states', lambda m: seen.append(
        (time.time_ns(), m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec,
         m.effort[0])), QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))

    def spin_for(seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ex.spin_once(timeout_sec=0.005)

    deadline = time.monotonic() + 30.0
    while cmd.get_subscription_count() == 0 or not node.count_publishers(f'{ns}/joint_states'):
        ex.spin_once(timeout_sec=0.05)
        if time.monotonic() > deadline:
            raise RuntimeError(f'{ns}: no match within 30 s')
    spin_for(1.5)  # matched here is not yet matched there
    rng, rows = random.Random(1), []
    for i in range(steps + 3):  # the first 3 warm up
        value = 0.02 if i % 2 == 0 else -0.02
        time.sleep(rng.uniform(0.0, period_s))  # a random phase, as _procs.py step
        seen.clear()
        sent = time.time_ns()
        cmd.publish(Float64(data=value))
        got, end = None, time.monotonic() + 1.0
        while got is None and time.monotonic() < end:
            ex.spin_once(timeout_sec=0.01)
            got = next(((a, s) for a, s, e in seen if e * value > 0 and abs(e) > 0.01), None)
        if i >= 3 and got is not None:
            rows.append((sent, got[1], got[0]))
        spin_for(rng.uniform(0.03, 0.06))
    node.destroy_node()
    return np.array(rows, dtype=np.int64)


def line(what: str, rows: np.ndarray) -> str:
    """One result line: p50 of the whole, and p10 / p50 / p90 of each side of the stamp, ms."""
    def q(x: np.ndarray) -> str:
        return '/'.join(f'{np.percentile(x, p):.2f}' for p in (10, 50, 90))
    before, after = (rows[:, 1] - rows[:, 0]) / 1e6, (rows[:, 2] - rows[:, 1]) / 1e6
    total = (rows[:, 2] - rows[:, 0]) / 1e6
    return (f'| {what} | {len(rows)} | {np.median(total):.2f} | {q(before)} | {q(after)} |')


def main() -> int:
    """Probe every case and print a markdown table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=150, help='torque steps per case')
    args = parser.parse_args()
    use_free_domain()
    import rclpy
    rclpy.init()
    tmp = Path(tempfile.mkdtemp(prefix='rw_ros_latency_'))
    print('| target | steps | total p50 ms | send → stamp p10/p50/p90 ms '
          '| stamp → arrival p10/p50/p90 ms |\n|---|---|---|---|---|')
    try:
        for k, (rate, physics, speed) in enumerate(CASES):
            params = tmp / f'case{k}.yaml'
            params.write_text(f'/**:\n  ros__parameters:\n    publish_rate: {rate!r}\n'
                              f'    physics_rate: {physics!r}\n    wheel:\n'
                              f'      initial_speed: {speed!r}\n')
            ns = f'/split{k}'
            proc = Proc(node_cmd('rw_ros.nodes.wheel_node', '--params-file',
                                 str(REPO / 'config' / 'wheel.yaml'), '--params-file',
                                 str(params), '-r', f'__ns:={ns}'), tmp / f'case{k}.log')
            try:
                print(line(f'wheel_node {rate:g} Hz, physics {physics:g} Hz, from '
                           f'{speed:g} rad/s', step_split(ns, args.steps, 1.0 / rate)),
                      flush=True)
            finally:
                proc.stop()
        echo = Proc(helper('echo', '/split_echo'), tmp / 'echo.log')
        try:
            print(line('bare echo', step_split('/split_echo', args.steps)), flush=True)
        finally:
            echo.stop()
    finally:
        stop_all()
        rclpy.shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
