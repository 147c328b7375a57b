"""Timing of wheel_node: its 1 kHz loop and its shutdown, as ratios to baselines of the same run.

The machine is shared and noisy, so every figure comes with a baseline measured in the same run:

- loop: wheel_node publishing at 1 kHz (proposed model, config/wheel.yaml) reports on
  /diagnostics, once a second, its achieved rate and worst period error; the baseline is a bare
  Python process sleeping to absolute deadlines at 1 kHz, reporting the same per second. Also
  the node's CPU share, and whether any cycle was skipped or doubled (stamps and model time).
- shutdown: seconds from SIGINT / SIGTERM to exit, against a bare rclpy node spinning (baseline).
- `--flood nan` / `--flood reset`: the loop figures while this process floods the node with NaN
  torque commands or `~/reset` calls, as fast as it can (issue 14: neither may slow the loop).

    python benchmarks/bench_wheel_node.py [--seconds 10] [--rate 1000] [--repeat 3] [--flood KIND]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

with warnings.catch_warnings():  # a third-party DeprecationWarning of lark (rosidl's parser)
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

REPO = Path(__file__).resolve().parent.parent
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

BASELINE_LOOP = r'''
import sys, time
rate, seconds = float(sys.argv[1]), float(sys.argv[2])
period = 1.0 / rate
t0 = time.monotonic()
nxt, last, worst, n, t_rep = t0, t0, 0.0, 0, t0
while True:
    nxt += period
    d = nxt - time.monotonic()
    if d > 0:
        time.sleep(d)
    now = time.monotonic()
    worst = max(worst, abs(now - last - period))
    last = now
    n += 1
    if now - t_rep >= 1.0:
        print(n / (now - t_rep), worst * 1e3, flush=True)
        n, worst, t_rep = 0, 0.0, now
    if now - t0 > seconds:
        break
'''

BASELINE_NODE = r'''
import rclpy
from rclpy.executors import ExternalShutdownException
rclpy.init()
node = rclpy.create_node('bench_baseline')
print('ready', flush=True)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, ExternalShutdownException):
    pass
finally:
    node.destroy_node()
    rclpy.try_shutdown()
'''


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time of a process, s."""
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def baseline_loop(rate_hz: float, seconds: float) -> list[tuple[float, float]]:
    """(rate Hz, worst period error ms) per second of a bare Python absolute-deadline loop."""
    out = subprocess.run([sys.executable, '-c', BASELINE_LOOP, str(rate_hz), str(seconds)],
                         capture_output=True, text=True, check=True).stdout
    return [(float(a), float(b)) for a, b in (line.split() for line in out.splitlines())]


def _flood(node: object, kind: str, stop: threading.Event, sent: list[int]) -> None:
    """Flood /bench with NaN torque commands or reset calls until `stop`; count them in `sent`."""
    if kind == 'nan':
        pub = node.create_publisher(Float64, '/bench/cmd/torque', 10)
        while not stop.is_set():
            for _ in range(20):
                pub.publish(Float64(data=float('nan')))
            sent[0] += 20
            time.sleep(0.001)
        return
    client = node.create_client(Trigger, '/bench/wheel_node/reset')
    client.wait_for_service(timeout_sec=10.0)
    while not stop.is_set():
        futures = [client.call_async(Trigger.Request()) for _ in range(8)]  # service depth 10
        deadline = time.monotonic() + 1.0
        while not all(f.done() for f in futures) and time.monotonic() < deadline:
            time.sleep(0.0005)
        sent[0] += sum(1 for f in futures if f.done())


def node_loop(rate_hz: float, seconds: float, flood: str = 'none') -> dict[str, object]:
    """Run wheel_node at `rate_hz` for `seconds`; its per-second diagnostics, CPU and cycles."""
    tmp = Path(tempfile.mkdtemp(prefix='bench_wheel_node_'))
    params = tmp / 'fast.yaml'
    params.write_text('/**:\n  ros__parameters:\n'
                      f'    publish_rate: {rate_hz!r}\n    physics_rate: {rate_hz!r}\n')
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node('bench_probe', context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    diags: list[tuple[float, float, float]] = []
    model_times: list[tuple[int, float]] = []

    def on_diag(msg: DiagnosticArray) -> None:
        s = msg.status[0]
        if s.hardware_id != '/bench':
            return
        kv = {v.key: v.value for v in s.values}
        diags.append((float(kv['achieved_rate_hz']), float(kv['worst_period_error_ms']),
                      float(kv['model_time_s'])))
        model_times.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                            float(kv['model_time_s'])))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diag,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    spin = threading.Thread(target=lambda: _spin(ex, ctx), daemon=True)
    spin.start()
    proc = subprocess.Popen([sys.executable, '-m', 'rw_ros.nodes.wheel_node', '--ros-args',
                             '--params-file', str(REPO / 'config' / 'wheel.yaml'),
                             '--params-file', str(params), '-r', '__ns:=/bench'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30.0
        while not diags and time.monotonic() < deadline:
            time.sleep(0.05)
        stop, sent = threading.Event(), [0]
        flooder = threading.Thread(target=_flood, args=(node, flood, stop, sent), daemon=True)
        if flood != 'none':
            flooder.start()
        n_diags = len(diags)
        cpu0, t0 = cpu_seconds(proc.pid), time.monotonic()
        time.sleep(seconds)
        cpu = (cpu_seconds(proc.pid) - cpu0) / (time.monotonic() - t0)
        stop.set()
        if flooder.is_alive():
            flooder.join(5.0)
        per_s = sent[0] / (time.monotonic() - t0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(10.0)
        ctx.try_shutdown()
        spin.join(5.0)
    # no cycle skipped or doubled: model time and stamps advance together between reports
    consistent = all(abs((b[0] - a[0]) * 1e-9 - (b[1] - a[1])) < 1e-6
                     for a, b in zip(model_times, model_times[1:], strict=False))
    return {'diags': diags[n_diags + 1:], 'cpu': cpu, 'consistent': consistent,
            'flood_per_s': per_s}


def _spin(ex: SingleThreadedExecutor, ctx: Context) -> None:
    try:
        while ctx.ok():
            ex.spin_once(timeout_sec=0.05)
    except Exception:  # noqa: BLE001 - ends with the context
        pass


def shutdown_time(command: list[str], sig: int, ready: str | None) -> float:
    """Seconds from `sig` to the exit of a process started with `command` (once it is ready)."""
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    try:
        if ready:
            assert proc.stdout is not None
            for line in proc.stdout:
                if ready in line:
                    break
        else:
            time.sleep(2.0)
        time.sleep(0.5)
        t0 = time.monotonic()
        proc.send_signal(sig)
        code = proc.wait(10.0)
        dt = time.monotonic() - t0
        if code != 0:
            raise RuntimeError(f'{command[-1]}: exit status {code} after {sig!r}')
        return dt
    finally:
        if proc.poll() is None:
            proc.kill()


def main() -> None:
    """Measure and print the loop and shutdown figures with their baselines and ratios."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=10.0, help='loop measurement, s')
    parser.add_argument('--rate', type=float, default=1000.0, help='publish rate, Hz')
    parser.add_argument('--repeat', type=int, default=3, help='shutdowns per signal')
    parser.add_argument('--flood', choices=('none', 'nan', 'reset'), default='none',
                        help='flood the node during the loop measurement')
    args = parser.parse_args()

    base = baseline_loop(args.rate, args.seconds)
    got = node_loop(args.rate, args.seconds, args.flood)
    diags = got['diags']
    assert isinstance(diags, list) and diags, 'no /diagnostics from the node'
    b_rate = statistics.median(r for r, _ in base)
    b_worst = statistics.median(w for _, w in base)
    n_rate = statistics.median(r for r, _, _ in diags)
    n_worst = statistics.median(w for _, w, _ in diags)
    print(f'loop at {args.rate:g} Hz over {args.seconds:g} s (median of per-second figures)')
    print(f'  bare sleep loop: rate {b_rate:9.2f} Hz, worst period error {b_worst:6.3f} ms')
    print(f'  wheel_node:      rate {n_rate:9.2f} Hz, worst period error {n_worst:6.3f} ms, '
          f'CPU {100 * float(got["cpu"]):.1f} % of a core')
    print(f'  ratio node/bare: rate {n_rate / b_rate:.4f}, worst period error '
          f'{n_worst / b_worst:.2f}')
    if args.flood == 'reset':  # every reset restarts model time: no check of the cycles
        print('  cycles skipped or doubled: not checked (resets restart model time)')
    else:
        print(f'  cycles skipped or doubled: {"none" if got["consistent"] else "YES"}')
    if args.flood != 'none':
        print(f'  during a flood of {float(got["flood_per_s"]):.0f} {args.flood} per second')

    node_cmd = [sys.executable, '-m', 'rw_ros.nodes.wheel_node', '--ros-args', '--params-file',
                str(REPO / 'config' / 'wheel.yaml'), '-r', '__ns:=/bench_stop']
    bare_cmd = [sys.executable, '-c', BASELINE_NODE]
    print('shutdown, signal to exit (median of', args.repeat, 'runs)')
    for sig in (signal.SIGINT, signal.SIGTERM):
        node_s = statistics.median(shutdown_time(node_cmd, sig, None)
                                   for _ in range(args.repeat))
        bare_s = statistics.median(shutdown_time(bare_cmd, sig, 'ready')
                                   for _ in range(args.repeat))
        print(f'  {sig.name}: wheel_node {node_s * 1e3:7.1f} ms, bare rclpy node '
              f'{bare_s * 1e3:7.1f} ms, ratio {node_s / bare_s:.2f}')


if __name__ == '__main__':
    main()
