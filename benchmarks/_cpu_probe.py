"""CPU cost of one wheel_node against a bare rclpy publisher of the same messages, same run.

Each measurement starts a subscriber process on every telemetry topic (reliable, raw bytes, so
that it costs the machine little), then the process under test, waits until the subscriber has
heard every topic, and reads the process's utime + stime from /proc/<pid>/stat over a window of
wall time: CPU % of one core. The machine is shared and noisy, so the wheel and the baseline
alternate within one run and the ratio is reported beside the absolute figures.

- `wheel`: wheel_node with config/wheel.yaml (proposed model), publish_rate = the rate,
  physics_rate 1000 Hz (or the rate if higher).
- `idle`: the same node publishing one message per topic, then nothing (the floor of a node
  with these publishers, its executor and the middleware's own threads).
- `bare`: one rclpy node publishing the same seven message types (and a 1 Hz /diagnostics)
  from a thread sleeping to absolute deadlines, messages built anew each cycle with the stamp
  and a few fields set, the executor spinning in the main thread: the floor of the design.

Not part of `make bench` (the leading underscore); a tool for benchmarks/CPU_PROFILE.md.

    python benchmarks/_cpu_probe.py [--rates 100 1000] [--seconds 20] [--repeat 1]
                                    [--only wheel|bare|idle] [--profile SVG_OR_TXT]
                                    [--other DIR]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from rw_ros.live.domain import claim_domain_id  # noqa: E402

TOPICS = {'joint_states': 'sensor_msgs.msg:JointState',
          'truth/joint_states': 'sensor_msgs.msg:JointState',
          'momentum': 'geometry_msgs.msg:Vector3Stamped',
          'reaction_torque': 'geometry_msgs.msg:Vector3Stamped',
          'imbalance': 'geometry_msgs.msg:WrenchStamped',
          'wrench': 'geometry_msgs.msg:WrenchStamped',
          'status': 'diagnostic_msgs.msg:DiagnosticArray',
          '/diagnostics': 'diagnostic_msgs.msg:DiagnosticArray'}

SUBSCRIBER = r'''
import importlib, signal, sys, time, warnings
warnings.simplefilter('ignore')
import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
topics = dict(a.split('=', 1) for a in sys.argv[1:])
rclpy.init()
node = rclpy.create_node('cpu_probe_listener')
qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
counts = {t: 0 for t in topics}
announced = [False]
def cb(topic):
    def f(_):
        counts[topic] += 1
        if not announced[0] and all(counts.values()):
            announced[0] = True
            print('heard', flush=True)
    return f
subs = []
for topic, kind in topics.items():
    mod, cls = kind.split(':')
    subs.append(node.create_subscription(getattr(importlib.import_module(mod), cls), topic,
                                         cb(topic), qos, raw=True))
signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
print(' '.join(f'{t}={n}' for t, n in counts.items()), flush=True)
'''

BARE = r'''
import signal, sys, threading, time, warnings
warnings.simplefilter('ignore')
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy, HistoryPolicy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3, Vector3Stamped, WrenchStamped
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
rate = float(sys.argv[1])
idle = sys.argv[2:] == ['idle']  # one message per topic, then nothing: the floor of a node
rclpy.init()
node = rclpy.create_node('wheel_node')
qos = QoSProfile(depth=1000, history=HistoryPolicy.KEEP_LAST,
                 reliability=ReliabilityPolicy.RELIABLE)
kinds = {'joint_states': JointState, 'truth/joint_states': JointState,
         'momentum': Vector3Stamped, 'reaction_torque': Vector3Stamped,
         'imbalance': WrenchStamped, 'wrench': WrenchStamped, 'status': DiagnosticArray}
pubs = {t: node.create_publisher(k, t, qos) for t, k in kinds.items()}
diag = node.create_publisher(DiagnosticArray, '/diagnostics', qos)
stop = threading.Event()
def loop():
    period = 1.0 / rate
    t0 = time.monotonic()
    k = 0
    while not stop.is_set():
        k += 1
        d = t0 + k * period - time.monotonic()
        if k > 1 and idle:
            stop.wait()
        while idle and not all(p.get_subscription_count() for p in (*pubs.values(), diag)):
            time.sleep(0.1)
        if d > 0:
            stop.wait(d)
        t = node.get_clock().now().nanoseconds
        h = Header(stamp=Time(sec=t // 10**9, nanosec=t % 10**9), frame_id='body')
        x = float(k)
        js = JointState(header=h, name=['wheel'], position=[x], velocity=[x], effort=[x])
        pubs['joint_states'].publish(js)
        pubs['truth/joint_states'].publish(js)
        pubs['momentum'].publish(Vector3Stamped(header=h, vector=Vector3(x=x, y=x, z=x)))
        pubs['reaction_torque'].publish(Vector3Stamped(header=h, vector=Vector3(x=x, y=x, z=x)))
        for t in ('imbalance', 'wrench'):
            w = WrenchStamped(header=h)
            w.wrench.force = Vector3(x=x, y=x, z=x)
            w.wrench.torque = Vector3(x=x, y=x, z=x)
            pubs[t].publish(w)
        st = DiagnosticStatus(name='wheel', values=[KeyValue(key='mode', value='idle')] * 9)
        pubs['status'].publish(DiagnosticArray(header=h, status=[st]))
        if k % max(1, round(rate)) == 0 or idle:
            diag.publish(DiagnosticArray(header=h, status=[st]))
thread = threading.Thread(target=loop, daemon=True)
executor = SingleThreadedExecutor()
executor.add_node(node)
signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
signal.signal(signal.SIGINT, lambda *_: rclpy.try_shutdown())
thread.start()
try:
    while rclpy.ok():
        executor.spin_once(timeout_sec=0.1)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
stop.set()
'''


OTHER_TREE = ['']  # --other: a checkout of another commit (the code before a change)


def cpu_ticks(pid: int) -> int:
    """utime + stime of a process, clock ticks."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return int(fields[11]) + int(fields[12])


def thread_ticks(pid: int) -> dict[str, int]:
    """utime + stime of each thread of a process by thread name (names summed), clock ticks."""
    ticks: dict[str, int] = {}
    for task in Path(f'/proc/{pid}/task').iterdir():
        try:
            text = (task / 'stat').read_text()
        except OSError:
            continue
        name = text[text.index('(') + 1:text.rindex(')')]
        name = 'main' if task.name == str(pid) else name  # Python threads are all "python"
        fields = text.rsplit(')', 1)[1].split()
        ticks[name] = ticks.get(name, 0) + int(fields[11]) + int(fields[12])
    return ticks


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    if 'ROS_DOMAIN_ID' not in env:
        env['ROS_DOMAIN_ID'] = str(claim_domain_id())
    env['AMENT_PREFIX_PATH'] = sys.prefix
    env.pop('PYTHONPATH', None)
    return env


def _command(which: str, rate: float) -> list[str]:
    """The process of one variant; `wheel` and `other` differ in their working folder only."""
    if which == 'other':
        which = 'wheel'
    if which in ('bare', 'idle'):
        return [sys.executable, '-c', BARE, repr(rate), *(['idle'] if which == 'idle' else [])]
    return [sys.executable, '-m', 'rw_ros.nodes.wheel_node', '--ros-args', '--params-file',
            str(REPO / 'config' / 'wheel.yaml'), '-p', f'publish_rate:={rate!r}',
            '-p', f'physics_rate:={max(1000.0, rate)!r}']


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(5.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def measure(which: str, rate: float, seconds: float, env: dict[str, str],
            profile: str | None = None) -> dict[str, float]:
    """CPU % of one core of `which` at `rate` over `seconds`, with a subscriber attached."""
    listener = subprocess.Popen([sys.executable, '-c', SUBSCRIBER,
                                 *(f'{t}={k}' for t, k in TOPICS.items())],
                                env=env, stdout=subprocess.PIPE, text=True)
    # `python -m` imports rw_ros from the working folder first: `other` runs another tree's.
    cwd = OTHER_TREE[0] if which == 'other' else str(REPO)
    proc = subprocess.Popen(_command(which, rate), env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, cwd=cwd)
    spy = None
    try:
        if listener.stdout.readline().strip() != 'heard':
            raise RuntimeError(f'{which}: the subscriber heard nothing')
        time.sleep(1.0)  # past discovery and start-up
        t0, c0, th0 = time.monotonic(), cpu_ticks(proc.pid), thread_ticks(proc.pid)
        if profile:
            fmt = 'flamegraph' if profile.endswith('.svg') else 'raw'
            spy = subprocess.Popen(['py-spy', 'record', '-p', str(proc.pid), '-o', profile,
                                    '-f', fmt, '-d', str(int(seconds)), '-r', '200',
                                    '--threads', '--nonblocking'],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(seconds)
        t1, c1, th1 = time.monotonic(), cpu_ticks(proc.pid), thread_ticks(proc.pid)
        if proc.poll() is not None:
            raise RuntimeError(f'{which} ended early with status {proc.returncode}')
    finally:
        if spy is not None:
            _, err = spy.communicate(timeout=60)
            if spy.returncode:
                print(f'py-spy: {err.strip()}', file=sys.stderr)
        _stop(proc)
        _stop(listener)
        out = listener.stdout.read().strip()
    scale = 100.0 / os.sysconf('SC_CLK_TCK') / (t1 - t0)
    threads = {name: (n - th0.get(name, 0)) * scale for name, n in th1.items()}
    return {'cpu_pct': (c1 - c0) * scale, 'received': out,
            'threads': ', '.join(f'{name} {pct:.1f}' for name, pct in
                                 sorted(threads.items(), key=lambda x: -x[1]) if pct > 0.0)}


def main() -> int:
    """Alternate wheel and bare at each rate; print the figures and the ratio."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--rates', type=float, nargs='+', default=[100.0, 1000.0])
    parser.add_argument('--seconds', type=float, default=20.0)
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--only', choices=('wheel', 'bare', 'idle'))
    parser.add_argument('--profile', help='py-spy output of the wheel at the last rate')
    parser.add_argument('--other', help='a checkout of another commit: its wheel_node too, '
                        'as "other" (e.g. `git archive COMMIT | tar -x -C DIR`)')
    args = parser.parse_args()
    env = _env()
    os.environ['PATH'] = f'{Path(sys.executable).parent}:{os.environ["PATH"]}'
    whiches = [args.only] if args.only else ['wheel', 'bare']
    if args.other:
        OTHER_TREE[0] = str(Path(args.other).resolve())
        whiches.insert(0, 'other')
    for rate in args.rates:
        figures: dict[str, list[float]] = {w: [] for w in whiches}
        for _ in range(args.repeat):
            for which in whiches:
                profile = args.profile if which == 'wheel' and rate == args.rates[-1] else None
                r = measure(which, rate, args.seconds, env, profile)
                figures[which].append(r['cpu_pct'])
                print(f'{rate:g} Hz {which}: {r["cpu_pct"]:.2f} % ({r["received"]}); '
                      f'threads %: {r["threads"]}', flush=True)
        line = ', '.join(f'{w} median {statistics.median(v):.2f} %' for w, v in figures.items())
        for which in ('other', 'wheel'):
            if which in figures and 'bare' in figures:
                ratio = statistics.median(figures[which]) / statistics.median(figures['bare'])
                line += f', {which}/bare {ratio:.2f}'
        print(f'{rate:g} Hz: {line}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
