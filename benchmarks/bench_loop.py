"""Speed of the offline closed loop (`rw-ros loop`) against the wheels alone.

Issue 8's target: four wheels at 1 kHz physics, 100 Hz telemetry, 10 Hz control (the shipped
config/closed_loop.yaml) at least 50× faster than real time. The machine is shared and noisy,
so the run reports CPU time as well as wall time, and times the four wheels alone over the same
cycles (a baseline in the same run: the part of the loop that is the wheels' physics), and the
loop with the wheel core's fast path switched off (every step through the regime walk, the
code before the fast path) as the before-figure of the same run.

    python benchmarks/bench_loop.py [--seconds 300] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from rw_ros.offline.loop import ClosedLoop, load_loop

CONFIG = Path(__file__).resolve().parent.parent / 'config' / 'closed_loop.yaml'


def run_loop(seconds: float, fast: bool = True) -> tuple[float, float, int]:
    """The whole loop, rows at 100 Hz kept in memory; (wall s, CPU s, rows)."""
    loop = ClosedLoop(load_loop(CONFIG))
    if not fast:
        for wheel in loop.wheels:
            wheel._fast_steps = lambda count, jf: 0  # the regime walk for every step
    wall, cpu = time.perf_counter(), time.process_time()
    rows = sum(1 for _ in loop.run(seconds))
    return time.perf_counter() - wall, time.process_time() - cpu, rows


def run_wheels(seconds: float) -> tuple[float, float]:
    """The loop's four wheels alone, the same cycles with a constant command; (wall, CPU) s."""
    loop = ClosedLoop(load_loop(CONFIG))
    for wheel in loop.wheels:
        wheel.set_command('torque', 0.01)
    cycles = round(seconds * 100.0)
    wall, cpu = time.perf_counter(), time.process_time()
    for _ in range(cycles):
        for wheel in loop.wheels:
            wheel.advance(wheel.config.steps_per_publish)
    return time.perf_counter() - wall, time.process_time() - cpu


def main() -> None:
    """Measure and print the loop's real-time factor and the wheels' share of it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=300.0, help='simulated time, s')
    parser.add_argument('--repeat', type=int, default=3, help='runs; the best is reported')
    args = parser.parse_args()
    runs = [(run_loop(args.seconds), run_loop(args.seconds, fast=False))
            for _ in range(args.repeat)]  # interleaved, so that both see the same load
    loop_best = min((r[0] for r in runs), key=lambda r: r[1])
    walk_best = min((r[1] for r in runs), key=lambda r: r[1])
    wheels_best = min((run_wheels(args.seconds) for _ in range(args.repeat)),
                      key=lambda r: r[1])
    wall, cpu, rows = loop_best
    print(f'closed loop, config/closed_loop.yaml (4 wheels, 1 kHz physics, 100 Hz telemetry, '
          f'10 Hz control), {args.seconds:.0f} s simulated, {rows} rows')
    for what, seconds in (('wall', wall), ('CPU', cpu)):
        factor = args.seconds / seconds
        print(f'  {what:4} time {seconds:8.2f} s   real-time factor {factor:6.1f} ×  (target ≥ 50 '
              f'×: {"met" if factor >= 50.0 else "NOT met"})')
    print(f'  without the fast path (regime walk every step): CPU {walk_best[1]:.2f} s '
          f'({args.seconds / walk_best[1]:.1f} ×), wall {walk_best[0]:.2f} s; '
          f'fast path {walk_best[1] / cpu:.2f} × faster on CPU')
    w_wall, w_cpu = wheels_best
    print(f'  the four wheels alone: CPU {w_cpu:.2f} s ({args.seconds / w_cpu:.1f} ×), '
          f'{100.0 * w_cpu / cpu:.0f} % of the loop; the rest (spacecraft, controller, rows) '
          f'{1e6 * (cpu - w_cpu) / (args.seconds * 100.0):.0f} µs per 10 ms cycle')


if __name__ == '__main__':
    main()
