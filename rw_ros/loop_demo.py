"""The closed-loop demo: the same slew offline (`rw-ros loop`) and live through the nodes.

The spacecraft of config/closed_loop.yaml (four wheels in a pyramid, a 90° slew about an oblique
axis) runs twice from one derived params file: offline in this process, and live as separate
processes (`rw-ros launch`) on the spacecraft's paced `/clock` at clock.speed 0.0, recorded by an
rclpy subscriber here into the same CSV columns. The derived file lowers the telemetry rate to
DEMO_RATE_HZ (physics stays at 1 kHz) so that the live run, a round trip between six processes
per period, finishes in seconds of wall time.
"""

from __future__ import annotations

import fcntl
import math
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rw_ros.loop import BODY_COLUMNS, WHEEL_COLUMNS, column_name, error_angle_deg, load_loop

DEMO_RATE_HZ = 10.0
"""Telemetry and imu rate of the demo's runs, Hz (the file's 100 Hz, lowered for wall time)."""
HELD_SPEED = 1e-9
"""clock.speed of the derived file: the clock holds at its start until the demo releases it."""
LIVE_WAIT_S = 180.0
"""Longest wall time the live run may take before the demo gives up on it."""


def demo_params(source: str | Path, out: str | Path) -> Path:
    """Write `source` with the demo's rates and a paced clock (speed 0.0); the new file's path."""
    doc = yaml.safe_load(Path(source).read_text(encoding='utf-8'))
    wheels = doc['/**/wheel_node']['ros__parameters']
    wheels['publish_rate'] = DEMO_RATE_HZ
    spacecraft = doc['/spacecraft_node']['ros__parameters']
    spacecraft['publish_rate'] = DEMO_RATE_HZ
    spacecraft['wheel_timeout'] = 5.0  # s of wall time a node may take to answer a period
    # The clock starts (all but) frozen; run_live releases it to 0.0, as fast as the wheels keep
    # up, once its recorder hears every topic, so that no period goes unrecorded.
    spacecraft['clock'] = {'publish': True, 'speed': HELD_SPEED}
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (f'# Derived by rw-ros demo from {source}: telemetry at {DEMO_RATE_HZ:g} Hz, '
              '/clock paced by the spacecraft, held at\n# its start until rw-ros demo sets '
              'clock.speed to 0.0 (as fast as the wheels keep up); wheel_timeout 5 s of wall '
              'time.\n')
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    return path


@dataclass
class _Series:
    """Stamped samples of one topic: stamp ns -> values."""

    values: dict[int, tuple[float, ...]]

    def at(self, stamp: int, hold: bool = False) -> tuple[float, ...] | None:
        """The sample at `stamp`; with `hold`, the latest one at or before it."""
        if not hold:
            return self.values.get(stamp)
        best = max((s for s in self.values if s <= stamp), default=None)
        return None if best is None else self.values[best]


class LiveRecorder:
    """Subscribes to the live loop's topics in its own rclpy context and builds loop CSV rows."""

    def __init__(self, wheels: list[str]) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Vector3Stamped
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import Imu, JointState

        self.wheels = wheels
        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('rw_ros_demo_recorder', context=self.context)
        self._lock = threading.Lock()
        self.series: dict[str, _Series] = {}
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

        def keep(topic: str, msg_type: Any, values) -> None:  # noqa: ANN001
            series = self.series[topic] = _Series({})

            def callback(msg: Any) -> None:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                with self._lock:
                    series.values.setdefault(stamp, tuple(values(msg)))
            self.node.create_subscription(msg_type, topic, callback, qos)

        def vec(m: Any) -> tuple[float, ...]:
            return (m.vector.x, m.vector.y, m.vector.z)

        keep('/imu', Imu, lambda m: (m.orientation.x, m.orientation.y, m.orientation.z,
                                     m.orientation.w, m.angular_velocity.x,
                                     m.angular_velocity.y, m.angular_velocity.z))
        keep('/attitude_error', Vector3Stamped, vec)
        keep('/control_torque', Vector3Stamped, vec)
        keep('/angular_momentum', Vector3Stamped, vec)
        for ns in wheels:
            keep(f'{ns}/joint_states', JointState, lambda m: (m.velocity[0], m.effort[0]))
            keep(f'{ns}/status', DiagnosticArray, lambda m: (float(
                {kv.key: kv.value for kv in m.status[0].values}['command']),))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - ends with the context
            pass

    def matched(self) -> bool:
        """Whether every topic has a publisher (the nodes are up and discovered)."""
        return all(sub.get_publisher_count() > 0 for sub in self.node.subscriptions)

    def release_clock(self, speed: float = 0.0) -> bool:
        """Set spacecraft_node's clock.speed (the standard parameter service); accepted?"""
        from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters

        client = self.node.create_client(SetParameters, '/spacecraft_node/set_parameters')
        if not client.wait_for_service(timeout_sec=30.0):
            return False
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=speed)
        request = SetParameters.Request(parameters=[Parameter(name='clock.speed', value=value)])
        for _ in range(3):  # a response lost to discovery: the request is idempotent
            future = client.call_async(request)
            deadline = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < deadline:
                time.sleep(0.05)
            if future.done():
                return bool(future.result().results[0].successful)
            client.remove_pending_request(future)
        return False

    def latest_stamp(self) -> int:
        """The newest imu stamp heard, ns (0 before the first)."""
        with self._lock:
            return max(self.series['/imu'].values, default=0)

    def close(self) -> None:
        """Stop listening."""
        self.context.try_shutdown()
        self._thread.join(5.0)
        self.node.destroy_node()

    def rows(self, t0_ns: int, target_xyzw: list[float], duration_s: float) -> np.ndarray:
        """One row per imu period from t0_ns to duration_s, in `rw-ros loop`'s columns."""
        with self._lock:
            s = {k: _Series(dict(v.values)) for k, v in self.series.items()}
        out = []
        stamps = sorted(s['/imu'].values)
        period_ns = stamps[1] - stamps[0] if len(stamps) > 1 else 0
        for stamp in stamps:
            t = (stamp - t0_ns) * 1e-9
            if t < 0.0 or t > duration_s + 1e-9:
                continue
            imu = s['/imu'].at(stamp)
            sigma = s['/attitude_error'].at(stamp, hold=True) or (math.nan,) * 3
            torque = s['/control_torque'].at(stamp, hold=True) or (math.nan,) * 3
            momentum = s['/angular_momentum'].at(stamp) or (math.nan,) * 3
            row = [t, *imu, error_angle_deg(target_xyzw, list(imu[:4])), *sigma, *torque,
                   *momentum]
            for ns in self.wheels:
                joints = s[f'{ns}/joint_states'].at(stamp) or (math.nan, math.nan)
                # the command sent at this tick, as rw-ros loop writes it: the one the wheel
                # applied over the next period
                status = s[f'{ns}/status']
                command = status.at(stamp + period_ns) or status.at(stamp, hold=True) or (
                    math.nan,)
                row += [joints[0], command[0], joints[1]]
            out.append(row)
        return np.array(out, dtype=np.float64).reshape(-1, len(BODY_COLUMNS)
                                                       + len(WHEEL_COLUMNS) * len(self.wheels))


def loop_columns(wheels: list[str]) -> tuple[str, ...]:
    """The CSV columns of a loop with these wheels (as `rw-ros loop` writes them)."""
    return BODY_COLUMNS + tuple(f'{column_name(ns)}_{c}' for ns in wheels for c in WHEEL_COLUMNS)


_DOMAIN_LOCK_DIR = Path(tempfile.gettempdir(), 'rw_ros_test_domains')
_domain_lock: Any = None


def claim_domain_id() -> int | None:
    """Keep ROS_DOMAIN_ID if set; else claim one no rw_ros test session or demo holds.

    Two demos, or a demo and a test session, on one domain would hear each other's /clock.
    The locks are those test/conftest.py takes (one file per domain ID 1-101, released by the
    operating system when the process ends). None if every one is held.
    """
    global _domain_lock
    if 'ROS_DOMAIN_ID' in os.environ:
        return int(os.environ['ROS_DOMAIN_ID'])
    _DOMAIN_LOCK_DIR.mkdir(exist_ok=True)
    for i in range(101):
        domain_id = 1 + (os.getpid() + i) % 101
        lock = open(_DOMAIN_LOCK_DIR / f'{domain_id}.lock', 'w')  # noqa: SIM115 - held
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.close()
            continue
        _domain_lock = lock
        os.environ['ROS_DOMAIN_ID'] = str(domain_id)
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        return domain_id
    return None


def run_live(params: Path, duration_s: float, log_dir: Path) -> np.ndarray:
    """Launch the loop's nodes, record until duration_s of model time, stop them; the rows."""
    from rw_ros.launch_runner import Launch, plan
    from rw_ros.nodes.spacecraft_node import CLOCK_START_NS

    claim_domain_id()  # before rclpy starts: the nodes inherit it

    setup = load_loop(params)
    wheels = list(setup.spacecraft.wheels)
    recorder = LiveRecorder(wheels)
    launch = Launch(plan(params), log_dir=log_dir, echo=None)
    end_ns = CLOCK_START_NS + round(duration_s * 1e9)
    failed: list[str] = []
    try:
        launch.start()
        deadline = time.monotonic() + LIVE_WAIT_S
        while not recorder.matched() and time.monotonic() < deadline and not launch.ended():
            time.sleep(0.2)
        time.sleep(1.0)  # matched here is not yet matched at the publisher
        if not recorder.release_clock():
            raise RuntimeError('spacecraft_node did not accept clock.speed 0.0')
        while recorder.latest_stamp() < end_ns and time.monotonic() < deadline:
            if launch.ended():
                break
            time.sleep(0.2)
    finally:
        statuses = launch.stop()
        failed = launch.failures(statuses)
        recorder.close()
    if recorder.latest_stamp() < end_ns:
        reached_s = (recorder.latest_stamp() - CLOCK_START_NS) * 1e-9
        why = '; '.join(failed) or 'too slow'
        raise RuntimeError(f'the live loop reached {reached_s:.1f} s of {duration_s:g} s '
                           f'({why}); logs in {log_dir}')
    target = list(setup.controller.target_attitude)
    return recorder.rows(CLOCK_START_NS, target, duration_s)
