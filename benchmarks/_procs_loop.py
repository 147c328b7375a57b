"""The floor of the closed loop's cost: bare rclpy processes with the loop's message counts.

Run by `_loop_cost.py`, one process per command (as `_procs.py`'s):

    wheel NS RATE             publishes NS/wrench, NS/momentum, NS/joint_states at RATE Hz on
                              absolute deadlines; subscribes /clock (twice, as wheel_node on sim
                              time), /accel and NS/cmd/torque, as a wheel_node of the loop does
    spacecraft NS...          the floor of spacecraft_node: a bare node subscribing to each
                              wheel's wrench and momentum, control_torque and the controller's
                              status; once every wheel's two messages of a period are in, it
                              publishes imu, angular_momentum, accel, ~/status (13 values) and
                              /clock, each message built anew; /diagnostics once a second
    controller NS...          the floor of attitude_controller_node: a bare node subscribing to
                              imu and each wheel's joint_states and momentum; on every tenth imu
                              it publishes each wheel's cmd/torque, control_torque,
                              attitude_error and ~/status
    pace OUT                  the spacecraft's `periods_published` from /diagnostics (1 Hz), as
                              "wall_s periods" lines appended to OUT: the pace of the loop

"Bare": `rclpy.create_node` with its defaults (parameter services, QoS-event handlers) spun by
SingleThreadedExecutor, the callbacks doing nothing but what makes the counts: the obvious
design with no physics, no checks, no pacing. Every process ends on SIGINT or SIGTERM, status 0.
"""

from __future__ import annotations

import sys
import threading
import time
import warnings

with warnings.catch_warnings():  # a third-party DeprecationWarning of lark (rosidl's parser)
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

import rclpy
from _procs import STOP, start_node  # benchmarks/, this script's folder
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import AccelStamped, Vector3Stamped, WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

RELIABLE = QoSProfile(depth=100, history=HistoryPolicy.KEEP_LAST,
                      reliability=ReliabilityPolicy.RELIABLE)
"""As the loop's nodes publish and subscribe."""
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
"""As wheel_node's /clock subscriptions."""
STATUS_VALUES = 13
"""Key/value pairs in the spacecraft's ~/status (as spacecraft_node's when pacing)."""

def _serve(ex: SingleThreadedExecutor) -> None:
    while not STOP.is_set():
        ex.spin_once(timeout_sec=0.1)


def _spin(node: object, ex: SingleThreadedExecutor) -> None:
    _serve(ex)
    node.destroy_node()
    rclpy.try_shutdown()


def _stamp(msg: object, t_ns: int) -> None:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 1_000_000_000)


def _status(t_ns: int, name: str, n: int) -> DiagnosticArray:
    values = [KeyValue(key=f'key_{i}', value=repr(0.1 * i)) for i in range(n)]
    array = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.OK, name=name,
                                                     message='ok', hardware_id='/',
                                                     values=values)])
    _stamp(array, t_ns)
    return array


def wheel(ns: str, rate: str) -> None:
    """A wheel's three loop topics at `rate` Hz; the loop's subscriptions of a wheel_node."""
    node, ex = start_node('floor_wheel')
    for topic in ('/clock', '/clock'):
        node.create_subscription(Clock, topic, lambda m: None, BEST_EFFORT)
    node.create_subscription(AccelStamped, '/accel', lambda m: None, RELIABLE)
    node.create_subscription(Float64, f'{ns}/cmd/torque', lambda m: None, 10)
    pubs = {'wrench': node.create_publisher(WrenchStamped, f'{ns}/wrench', RELIABLE),
            'momentum': node.create_publisher(Vector3Stamped, f'{ns}/momentum', RELIABLE),
            'joint_states': node.create_publisher(JointState, f'{ns}/joint_states', RELIABLE)}
    spinner = threading.Thread(target=_serve, args=(ex,), daemon=True)
    spinner.start()
    period_ns = round(1e9 / float(rate))
    t0 = time.monotonic_ns()
    k = 0
    while not STOP.is_set():
        delay = (t0 + k * period_ns - time.monotonic_ns()) / 1e9
        if delay > 0:
            time.sleep(delay)
        stamp = 1_000_000_000 + k * period_ns
        js = JointState(name=['wheel'], position=[0.0], velocity=[1.0], effort=[0.0])
        for name, msg in (('wrench', WrenchStamped()), ('momentum', Vector3Stamped()),
                          ('joint_states', js)):
            _stamp(msg, stamp)
            pubs[name].publish(msg)
        k += 1
    spinner.join()  # a node destroyed while the other thread uses it aborts the process
    node.destroy_node()
    rclpy.try_shutdown()


def spacecraft(*wheels: str) -> None:
    """Relay: the five per-period topics once each wheel's wrench and momentum of it are in."""
    node, ex = start_node('floor_spacecraft')
    pubs = {'imu': node.create_publisher(Imu, 'imu', RELIABLE),
            'angular_momentum': node.create_publisher(Vector3Stamped, 'angular_momentum',
                                                      RELIABLE),
            'accel': node.create_publisher(AccelStamped, 'accel', RELIABLE),
            'status': node.create_publisher(DiagnosticArray, '~/status', RELIABLE),
            'clock': node.create_publisher(Clock, '/clock', RELIABLE)}
    diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
    latest: dict[tuple[str, str], int] = {}
    done = [0]

    def on_wheel(key: tuple[str, str]):  # noqa: ANN202
        def cb(msg: object) -> None:
            t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            latest[key] = t
            if len(latest) == 2 * len(wheels) and min(latest.values()) > done[0]:
                done[0] = t
                for name, out in (('imu', Imu()), ('angular_momentum', Vector3Stamped()),
                                  ('accel', AccelStamped())):
                    _stamp(out, t)
                    pubs[name].publish(out)
                pubs['status'].publish(_status(t, 'floor_spacecraft', STATUS_VALUES))
                clock = Clock()
                clock.clock.sec, clock.clock.nanosec = divmod(t, 1_000_000_000)
                pubs['clock'].publish(clock)
        return cb

    for ns in wheels:
        node.create_subscription(WrenchStamped, f'{ns}/wrench', on_wheel((ns, 'w')), RELIABLE)
        node.create_subscription(Vector3Stamped, f'{ns}/momentum', on_wheel((ns, 'm')),
                                 RELIABLE)
    node.create_subscription(Vector3Stamped, 'control_torque', lambda m: None, RELIABLE)
    node.create_subscription(DiagnosticArray, 'floor_controller/status', lambda m: None,
                             RELIABLE)
    node.create_subscription(Vector3Stamped, 'external_torque', lambda m: None, RELIABLE)
    node.create_timer(1.0, lambda: diagnostics.publish(_status(done[0], 'floor', 10)))
    _spin(node, ex)


def controller(*wheels: str) -> None:
    """Every tenth imu: a command per wheel, control_torque, attitude_error and ~/status."""
    node, ex = start_node('floor_controller')
    cmds = [node.create_publisher(Float64, f'{ns}/cmd/torque', RELIABLE) for ns in wheels]
    torque = node.create_publisher(Vector3Stamped, 'control_torque', RELIABLE)
    error = node.create_publisher(Vector3Stamped, 'attitude_error', RELIABLE)
    status = node.create_publisher(DiagnosticArray, '~/status', RELIABLE)
    diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', RELIABLE)
    seen = [0]

    def on_imu(msg: Imu) -> None:
        seen[0] += 1
        if seen[0] % 10:
            return
        t = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for pub in cmds:
            pub.publish(Float64(data=0.0))
        for pub in (torque, error):
            out = Vector3Stamped()
            _stamp(out, t)
            pub.publish(out)
        status.publish(_status(t, 'floor_controller', 11))

    node.create_subscription(Imu, 'imu', on_imu, RELIABLE)
    for ns in wheels:
        node.create_subscription(JointState, f'{ns}/joint_states', lambda m: None, RELIABLE)
        node.create_subscription(Vector3Stamped, f'{ns}/momentum', lambda m: None, RELIABLE)
    node.create_subscription(Vector3Stamped, 'target_attitude', lambda m: None, RELIABLE)
    node.create_timer(1.0, lambda: diagnostics.publish(_status(0, 'floor', 10)))
    _spin(node, ex)


def pace(out: str) -> None:
    """Append (monotonic s, periods published) of every spacecraft diagnostics to `out`."""
    node, ex = start_node('bench_pace_probe')

    def cb(msg: DiagnosticArray) -> None:
        for status in msg.status:
            if status.name.startswith('/spacecraft_node'):
                values = {kv.key: kv.value for kv in status.values}
                if 'periods_published' in values:
                    with open(out, 'a') as f:
                        f.write(f'{time.monotonic():.6f} {values["periods_published"]}\n')

    node.create_subscription(DiagnosticArray, '/diagnostics', cb, RELIABLE)
    _spin(node, ex)


if __name__ == '__main__':
    commands = {'wheel': wheel, 'spacecraft': spacecraft, 'controller': controller,
                'pace': pace}
    commands[sys.argv[1]](*sys.argv[2:])
