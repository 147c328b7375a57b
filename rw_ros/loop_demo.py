"""The closed-loop demo: the same slew offline (`rw-ros loop`) and live through the nodes.

The spacecraft of config/closed_loop.yaml (four wheels in a pyramid, a 90° slew about an oblique
axis) runs twice from one derived params file: offline in this process, and live as separate
processes (the nodes `rw-ros launch` starts) on the spacecraft's paced `/clock` at clock.speed
0.0, recorded by `rw-ros record --use-sim-time` into a bag that
`rw_ros.telemetry.loop_columns` turns into `rw-ros loop`'s columns. The derived file lowers the
telemetry rate to DEMO_RATE_HZ (physics stays at 1 kHz) so that the live run, a round trip
between six processes per period, finishes in seconds of wall time.

Nothing of model time 0 may be lost, though every node publishes its first period once (the
wheels on the first `/clock`, the controller on the first `imu`) and the recorder subscribes
only to topics it has seen a publisher of. So the live run starts in stages: the recorder, the
wheels and the controller (which wait for `/clock` and `imu`) first; the spacecraft once the
recorder has subscribed to all their topics (it prints `+ TOPIC [TYPE]` for each); the clock is
released (clock.speed, held at HELD_SPEED, set to 0.0) once it has subscribed to the
spacecraft's too, which republishes its first state while held.
"""

from __future__ import annotations

import math
import re
import shutil
import sys
import threading
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rw_ros.domain import use_free_domain
from rw_ros.loop import BODY_COLUMNS, WHEEL_COLUMNS, LoopSetup, column_name, load_loop
from rw_ros.telemetry import WHEEL_TELEMETRY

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
    # up, once the recorder has subscribed to every topic, so that no period goes unrecorded.
    spacecraft['clock'] = {'publish': True, 'speed': HELD_SPEED}
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (f'# Derived by rw-ros demo from {source}: telemetry at {DEMO_RATE_HZ:g} Hz, '
              '/clock paced by the spacecraft, held at\n# its start until rw-ros demo sets '
              'clock.speed to 0.0 (as fast as the wheels keep up); wheel_timeout 5 s of wall '
              'time.\n')
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    return path


def coupling_lag_bound_deg(setup: LoopSetup, periods: int = 2) -> float:
    """How far the live loop's attitude error may part from `rw-ros loop`'s, degrees.

    Offline a coupled wheel (`body_accel_topic`) gets each cycle's body acceleration ω̇
    predicted (`rw_ros.loop.BodyCoupling`); live, wheel_node applies the spacecraft's `accel` (ω̇
    over the period just ended) from its arrival: over the next period, or the one after if it
    arrives after the next `/clock` (`periods` = 2). The rotors' inertial momentum then lags by
    Σ I â âᵀ (ω(t) − ω(t − periods·T)), so the body's rate leads by J⁻¹ Σ I â âᵀ · periods·T · ω̇;
    over the slew's rise to max_slew_rate (and its fall) the attitude moves at most by
    ‖J⁻¹ Σ I â âᵀ‖ · periods·T · max_slew_rate before the controller corrects any of it. T is
    the wheels' period (1/publish_rate). 0.0 without coupled wheels.
    """
    rotors = np.zeros((3, 3))
    for c in setup.wheels.values():
        if c.body_accel_topic:
            axis = np.asarray(c.wheel.axis, dtype=np.float64)
            rotors += c.wheel.inertia * np.outer(axis, axis) / (axis @ axis)
    inertia = np.reshape(np.asarray(setup.spacecraft.inertia, dtype=np.float64), (3, 3))
    lead = float(np.linalg.norm(np.linalg.solve(inertia, rotors), 2))
    period_s = 1.0 / next(iter(setup.wheels.values())).publish_rate
    return math.degrees(lead * periods * period_s * setup.controller.max_slew_rate)


def loop_columns(wheels: list[str]) -> tuple[str, ...]:
    """The CSV columns of a loop with these wheels (as `rw-ros loop` writes them)."""
    return BODY_COLUMNS + tuple(f'{column_name(ns)}_{c}' for ns in wheels for c in WHEEL_COLUMNS)


class ClockHelper:
    """A small rclpy node of the demo: follows `/clock` and releases the held clock."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('rw_ros_demo', context=self.context)
        self.clock_ns = 0
        qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)

        def on_clock(msg: Any) -> None:
            self.clock_ns = max(self.clock_ns, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
        self.node.create_subscription(Clock, '/clock', on_clock, qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while not self._stop.is_set() and self.context.ok():
                self.executor.spin_once(timeout_sec=0.05)
        except Exception:  # noqa: BLE001 - ends with the context
            pass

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

    def close(self) -> None:
        """Stop listening: the spinning thread first (shutting the context down under a waiting
        executor can deadlock in rclpy's logging shutdown), then the node and the context."""
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


_ADDED = re.compile(r'^\+ (\S+) \[')


def recorded_topics(log: Path) -> set[str]:
    """The topics `rw-ros record` has subscribed to so far, from its `+ TOPIC [TYPE]` lines."""
    try:
        text = log.read_text(encoding='utf-8', errors='replace')
    except FileNotFoundError:
        return set()
    return {m.group(1) for line in text.splitlines() if (m := _ADDED.match(line))}


def recorder_command(bag_dir: Path) -> list[str]:
    """`rw-ros record --out BAG --use-sim-time` from this Python environment."""
    return [sys.executable, '-m', 'rw_ros.cli', 'record', '--out', str(bag_dir), '--use-sim-time']


def _wait(what: str, done: Any, launches: Iterable[Any], deadline: float, log_dir: Path) -> None:
    """Poll `done()` until true; RuntimeError when a process ends first or the deadline passes."""
    while not done():
        ended = [p.label for launch in launches for p in launch.ended()]
        if ended or time.monotonic() > deadline:
            why = f'{", ".join(ended)} ended' if ended else 'timed out'
            raise RuntimeError(f'waiting for {what}: {why}; logs in {log_dir}')
        time.sleep(0.1)


def run_live(params: Path, duration_s: float, bag_dir: Path,
             log_dir: Path) -> dict[str, np.ndarray]:
    """Run the loop's nodes to duration_s of model time, recorded into bag_dir; its columns.

    The columns are `rw-ros loop`'s (`rw_ros.telemetry.loop_columns` of the bag), rows from
    model time 0 to duration_s. An existing bag_dir is replaced. Raises RuntimeError.
    """
    from rw_ros.bags import open_bag
    from rw_ros.launch_runner import Launch, plan
    from rw_ros.model.attitude import AttitudeController
    from rw_ros.nodes.spacecraft_node import CLOCK_START_NS
    from rw_ros.telemetry import loop_columns as columns_of

    use_free_domain()  # before rclpy starts: the nodes inherit it
    setup = load_loop(params)
    wheels = list(setup.spacecraft.wheels)
    nodes = plan(params)
    first = [n for n in nodes if n.executable != 'spacecraft_node']
    spacecraft = [n for n in nodes if n.executable == 'spacecraft_node']
    mode = setup.controller.command_mode
    first_topics = {f'{ns}/{t}' for ns in wheels for t in (*WHEEL_TELEMETRY, f'cmd/{mode}')}
    first_topics |= {'/control_torque', '/attitude_error'}
    all_topics = first_topics | {'/imu', '/angular_momentum', '/clock'}
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    log = log_dir / 'rw_ros_record.log'
    launches = [Launch([], extra=[('rw_ros_record', recorder_command(bag_dir))],
                       log_dir=log_dir, echo=None),
                Launch(first, log_dir=log_dir, echo=None),
                Launch(spacecraft, log_dir=log_dir, echo=None)]
    period_ns = round(1e9 / setup.spacecraft.publish_rate)
    end_ns = CLOCK_START_NS + round(duration_s * 1e9) + 2 * period_ns
    helper: ClockHelper | None = None
    started: list[Any] = []
    statuses: list[str] = []
    try:
        deadline = time.monotonic() + LIVE_WAIT_S
        for launch in launches[:2]:
            launch.start()
            started.append(launch)
        # after the children have started: no thread of this process while they are forked
        helper = ClockHelper()
        _wait('the recorder to subscribe to the wheels and the controller',
              lambda: first_topics <= recorded_topics(log), started, deadline, log_dir)
        # the spacecraft's start (seconds) gives the wheels time to match the new subscriptions
        helper.close()  # its thread stops while the spacecraft's process is forked
        launches[2].start()
        started.append(launches[2])
        helper = ClockHelper()
        _wait("the recorder to subscribe to the spacecraft's topics",
              lambda: all_topics <= recorded_topics(log), started, deadline, log_dir)
        time.sleep(0.5)  # subscribed there is not yet matched at the spacecraft
        if not helper.release_clock():
            raise RuntimeError('spacecraft_node did not accept clock.speed 0.0')
        _wait(f'{duration_s:g} s of model time', lambda: helper.clock_ns >= end_ns, started,
              deadline, log_dir)
    finally:
        # the nodes first, then the recorder, which writes what it has received and closes
        for launch in reversed(started):
            statuses += launch.failures(launch.stop())
        if helper is not None:
            helper.close()
    if statuses:
        raise RuntimeError(f'{"; ".join(statuses)}; logs in {log_dir}')
    bag = open_bag(bag_dir)
    # the target as the offline loop's controller holds it (normalised), for the same error_deg
    target = AttitudeController(setup.controller).target.as_quat().tolist()
    columns = columns_of(bag.messages, target, wheels)
    keep = columns['time'] <= duration_s + 1e-9
    return {name: values[keep] for name, values in columns.items()}
