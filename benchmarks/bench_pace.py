"""The paced loop's achieved pace at rest and under a CPU hog of twice the cores (issue 18).

`rw-ros launch config/closed_loop.yaml` as shipped (four wheels, spacecraft, controller: six
processes on the spacecraft's paced /clock at clock.speed 1.0, 100 Hz). A probe node of this
script follows `/clock` and measures the pace, model seconds per wall second, over a window once
the clock runs, with the machine as it is (its load average is given: the machine is shared);
then 2 × cores busy-loop processes start and the same window is measured again. The
spacecraft's pace WARNs during each window are counted from the launch's output. Run by hand:

    .venv/bin/python benchmarks/bench_pace.py [--window S]

It adds its run to benchmarks/RESULTS.md (the earlier runs kept below), exit 0.
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _harness import Part, Row, load_average, machine_lines, ratio, render_results  # noqa: E402
from bench_system import INTRO, RESULTS  # noqa: E402

from rw_ros.live.domain import use_free_domain  # noqa: E402
from rw_ros.resources import config_path  # noqa: E402

HOG = 'while True: pass'
REST = 'without a hog'


class ClockProbe:
    """(wall s, model ns) of every /clock heard, in a thread of this process."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        self.context = Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node('rw_ros_bench_pace', context=self.context)
        self.samples: list[tuple[float, int]] = []
        self.node.create_subscription(
            Clock, '/clock', lambda m: self.samples.append(
                (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)),
            QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def latest_ns(self) -> int:
        """The latest model time heard, ns (0 before the first)."""
        return max((ns for _, ns in self.samples[-20:]), default=0)

    def pace(self, start_s: float, end_s: float) -> float:
        """Model seconds per wall second between two wall times (the clocks heard nearest)."""
        inside = [(w, ns) for w, ns in self.samples if start_s <= w <= end_s]
        if len(inside) < 2:
            return 0.0
        (w0, n0), (w1, n1) = inside[0], max(inside, key=lambda x: x[1])
        return (n1 - n0) * 1e-9 / (w1 - w0) if w1 > w0 else 0.0

    def close(self) -> None:
        """Stop the thread, then the node and the context."""
        self._stop.set()
        self._thread.join(5.0)
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        self.context.try_shutdown()


def measure(window_s: float, log: Path) -> tuple[Part, int]:
    """The part's rows and the launch's exit status."""
    launch = subprocess.Popen([sys.executable, '-m', 'rw_ros.cli', 'launch',
                               str(config_path('closed_loop.yaml'))],
                              stdout=open(log, 'wb'), stderr=subprocess.STDOUT,
                              start_new_session=True)
    probe = ClockProbe()
    hogs: list[subprocess.Popen] = []
    paces, loads, warns = {}, {}, {}
    try:
        deadline = time.monotonic() + 180.0
        while probe.latest_ns() < 3_000_000_000 and time.monotonic() < deadline:  # runs 2 s
            time.sleep(0.2)
        for name in (REST, f'with a CPU hog of {2 * os.cpu_count()} processes'):
            if name != REST:
                hogs = [subprocess.Popen([sys.executable, '-c', HOG])
                        for _ in range(2 * os.cpu_count())]
                time.sleep(2.0)
            before = log.read_text(errors='replace').count('paced clock at')
            start = time.monotonic()
            time.sleep(window_s)
            paces[name] = probe.pace(start, time.monotonic())
            loads[name] = load_average().split()[0]
            warns[name] = log.read_text(errors='replace').count('paced clock at') - before
    finally:
        for h in hogs:
            h.kill()
            h.wait()
        probe.close()
        launch.send_signal(signal.SIGINT)
        status = launch.wait(60.0)
    rest = paces[REST]
    rows = [Row(f'pace {name} (clock.speed 1.0)', target='1.0 (real time)',
                figure=f'{pace:.3f} model s / wall s', baseline=f'{rest:.3f} (no hog)',
                ratio=ratio(pace, rest),
                note=f'{warns[name]} pace WARNs in the window; load average {loads[name]}')
            for name, pace in paces.items()]
    part = Part('Paced loop: pace without and with a CPU hog (issue 18)',
                f'`rw-ros launch config/closed_loop.yaml` as shipped (six processes on the '
                f'paced /clock, clock.speed 1.0, 100 Hz); a probe node of the script follows '
                f'/clock and divides the model time advanced by the wall time over {window_s:g} s '
                f'once the clock runs, first with the machine as it is ("no hog": a shared '
                f'machine, its 1-minute load average in the note), then with 2 × cores '
                f'busy-loop processes beside it (started 2 s before the window). The '
                f'spacecraft\'s pace WARNs (below 0.9 of clock.speed, naming who held the '
                f'clock) are counted from the launch output. '
                f'`benchmarks/bench_pace.py`, run by hand; launch exit status {status}.', rows)
    return part, status


def main() -> int:
    """Measure and add the run to RESULTS.md."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--window', type=float, default=20.0, help='window per measure, s')
    parser.add_argument('--out', type=Path, default=RESULTS, help='results file')
    args = parser.parse_args()
    if 'ROS_DOMAIN_ID' not in os.environ and use_free_domain() is None:
        print('bench_pace: every ROS domain ID is held by another rw_ros process', file=sys.stderr)
        return 0
    tmp = Path(tempfile.mkdtemp(prefix='rw_ros_pace_'))
    started, load_start = datetime.now(timezone.utc), load_average()
    part, _ = measure(args.window, tmp / 'launch.log')
    minutes = (datetime.now(timezone.utc) - started).total_seconds() / 60.0
    title = f'Run of {started:%Y-%m-%d %H:%M} UTC ({minutes:.1f} min): bench_pace.py only'
    old = args.out.read_text(encoding='utf-8') if args.out.exists() else ''
    args.out.write_text(render_results(title, INTRO, machine_lines(load_start, load_average()),
                                       [part], old), encoding='utf-8')
    print(f'bench_pace: wrote {args.out}; the launch log is {tmp / "launch.log"}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
