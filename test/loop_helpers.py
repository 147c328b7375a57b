"""The live closed loop's test spacecraft: its params file, the statuses' names, `Loop` (the nodes
of one loop as processes and a probe listening to them). Shared by the live closed-loop tests.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from node_helpers import (
    CONTROLLER_MODULE,
    NODE_MODULE,
    SPACECRAFT_MODULE,
    Probe,
    WheelProcess,
    stop_processes,
    wait_for,
)
from rosgraph_msgs.msg import Clock
from scipy.spatial.transform import Rotation
from sensor_msgs.msg import Imu

from rw_ros.nodes.spacecraft_node import CLOCK_START_NS

RUN_WAIT_S = 240.0
"""Wall-time bound of one live run (generous: the machine is shared and slow)."""

AXIS = (1.0, 1.0, 1.0)
ANGLE_DEG = 30.0
TARGET = tuple(float(x) for x in Rotation.from_rotvec(
    [a / math.sqrt(3.0) * math.radians(ANGLE_DEG) for a in AXIS]).as_quat())
WHEELS = ('/rw1', '/rw2', '/rw3')
# The statuses' names and units, "<node>: <component>" as wheel_node's (doc/interface.md)
SPACECRAFT_STATUS = ('/spacecraft_node: spacecraft', '/')
CONTROLLER_STATUS = ('/attitude_controller_node: attitude controller', '/')
# each node's status on its own `~/status` topic
STATUS_TOPICS = ('/spacecraft_node/status', '/attitude_controller_node/status')
LEVELS = {DiagnosticStatus.OK: 'OK', DiagnosticStatus.WARN: 'WARN',
          DiagnosticStatus.ERROR: 'ERROR', DiagnosticStatus.STALE: 'STALE'}

# Three orthogonal ideal wheels on a 10 kg·m² body; K = 4 N·m and P = sqrt(K J) N·m·s make each
# axis critically damped at sqrt(K / 4J) = 0.32 rad/s. Telemetry at 20 Hz keeps the number of
# periods (each a round trip between six processes) small.
LOOP_YAML = """\
/**/wheel_node:
  ros__parameters:
    model: ideal
    publish_rate: 20.0
    physics_rate: 1000.0
    wheel:
      inertia: 0.031
      max_torque: 0.5
/rw1/wheel_node:
  ros__parameters:
    wheel:
      axis: [1.0, 0.0, 0.0]
/rw2/wheel_node:
  ros__parameters:
    wheel:
      axis: [0.0, 1.0, 0.0]
/rw3/wheel_node:
  ros__parameters:
    wheel:
      axis: [0.0, 0.0, 1.0]
/spacecraft_node:
  ros__parameters:
    inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
    wheels: ['/rw1', '/rw2', '/rw3']
    publish_rate: 20.0
    wheel_timeout: {timeout}
    clock:
      publish: true
      speed: 1.0e-9
/attitude_controller_node:
  ros__parameters:
    wheels: ['/rw1', '/rw2', '/rw3']
    wheel_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    wheel_max_torque: [0.5, 0.5, 0.5]
    inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
    gains:
      k: 4.0
      p: 6.324555320336759
    control_rate: 10.0
    target_attitude: [{target}]
"""


def loop_yaml(timeout_s: float = 15.0) -> str:
    """The test spacecraft's params file text.

    wheel_timeout is wall time: a wheel process on a shared 2-core machine has been seen to stall
    for over 3 s (CI, one period in 1200 timed out), and the tests here check the pacing's
    bookkeeping, not how fast a process answers, so it is generous.
    """
    return LOOP_YAML.format(timeout=repr(timeout_s), target=', '.join(repr(x) for x in TARGET))


def error_deg(msg: Imu) -> float:
    """Principal angle between the imu's attitude and the target, degrees."""
    q = msg.orientation
    body = Rotation.from_quat([q.x, q.y, q.z, q.w])
    return math.degrees((Rotation.from_quat(TARGET).inv() * body).magnitude())


def model_time_s(msg: Any) -> float:
    """Model time of a stamped message on the paced clock, s."""
    stamp = msg.header.stamp
    return (stamp.sec * 1_000_000_000 + stamp.nanosec - CLOCK_START_NS) * 1e-9


class Statuses:
    """The statuses of the spacecraft and the controller, each heard on its own topic."""

    def __init__(self, topics: list[Any]) -> None:
        self.topics = topics

    def snapshot(self) -> list[DiagnosticArray]:
        """Every status heard so far, topic after topic (each in the order it came)."""
        return [m for t in self.topics for m in t.snapshot()]


class Loop:
    """The nodes of one closed loop, each its own process, and a probe listening to them."""

    def __init__(self, tmp_path: Path, yaml_text: str) -> None:
        self.dir = tmp_path
        self.params = tmp_path / 'loop.yaml'
        self.params.write_text(yaml_text, encoding='utf-8')
        self.probe = Probe('loop_probe')
        self.imu = self.probe.collect('/imu', Imu, depth=10000)
        self.status = Statuses([self.probe.collect(t, DiagnosticArray, depth=10000)
                                for t in STATUS_TOPICS])
        self.clock = self.probe.collect('/clock', Clock, depth=10, reliable=False)
        self.procs: dict[str, WheelProcess] = {}

    def start(self, label: str, module: str, namespace: str = '/',
              sim_time: bool = True) -> WheelProcess:
        """Start one node of the loop (again, if it was started before)."""
        log = self.dir / f'{label.strip("/").replace("/", "_")}.{time.monotonic_ns()}.log'
        args = ['-r', f'__ns:={namespace}', '--params-file', str(self.params)]
        proc = WheelProcess(args + (['-p', 'use_sim_time:=true'] if sim_time else []), log,
                            module=module)
        self.procs[label] = proc
        return proc

    def start_all(self, sim_time: bool = True) -> None:
        """Every wheel, then the spacecraft and the controller.

        The file's clock holds at its start (clock.speed 1e-9) until the probe hears the
        spacecraft; then it is released to 0.0, as fast as the nodes answer.
        """
        for ns in WHEELS:
            self.start(ns, NODE_MODULE, ns, sim_time)
        self.start('spacecraft', SPACECRAFT_MODULE, sim_time=sim_time)
        self.start('controller', CONTROLLER_MODULE, sim_time=sim_time)
        if sim_time:
            assert wait_for(lambda: self.imu.snapshot() and self.status.snapshot(), RUN_WAIT_S), \
                self.logs()
            (result,) = self.probe.set_parameters('/spacecraft_node', {'clock.speed': 0.0})
            assert result.successful, result.reason

    def model_time(self) -> float:
        """The latest model time of the spacecraft's imu, s (-1 before the first)."""
        return max((model_time_s(m) for m in self.imu.snapshot()[-5:]), default=-1.0)

    def spacecraft_imu(self) -> list[Imu]:
        """The spacecraft's imu messages so far (not those a test sent, stamped 0)."""
        return [m for m in self.imu.snapshot() if model_time_s(m) >= 0.0]

    def run_until(self, t_s: float) -> None:
        """Wait until the body has been integrated to t_s of model time."""
        reached = wait_for(lambda: self.model_time() >= t_s, RUN_WAIT_S, interval=0.2)
        assert reached, f'model time {self.model_time():.2f} s of {t_s} s\n{self.logs()}'

    def spacecraft_status(self) -> list[dict[str, str]]:
        """Every status of the spacecraft so far, with its model time (`t`) and level."""
        out = []
        for msg in self.status.snapshot():
            for s in msg.status:
                if s.name == SPACECRAFT_STATUS[0]:
                    assert s.hardware_id == SPACECRAFT_STATUS[1]
                    values = {kv.key: kv.value for kv in s.values}
                    values['t'] = str(model_time_s(msg))
                    values['level'] = LEVELS[s.level]
                    out.append(values)
        return out

    def errors(self) -> list[tuple[float, float]]:
        """(model time s, error deg) of every imu so far."""
        return [(model_time_s(m), error_deg(m)) for m in self.spacecraft_imu()]

    def logs(self) -> str:
        """The last lines of every node's output."""
        return '\n'.join(f'--- {k}\n' + '\n'.join(p.output().splitlines()[-8:])
                         for k, p in self.procs.items())

    def close(self) -> dict[str, int]:
        """Stop every node, then the probe; the exit status of each node."""
        statuses = stop_processes(self.procs.values())
        self.probe.close()
        return {k: statuses[p] for k, p in self.procs.items()}
