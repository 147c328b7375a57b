"""Where `rw-ros loop`'s time goes per wheel cycle, and its floor (issue 23.4).

Runs the closed loop of a params file in this process (`run_loop`, what `rw-ros loop` runs
without its start-up) and times its parts on the same clock: the wheels' `advance` (of it the
fast path's steps, `FastPath.steps`, and the output, `Wheel._output`), the spacecraft's feed and
integration (`ClosedLoop._feed`), the controller's ticks (`ClosedLoop._control`) and the row.
Each part is timed by a wrapper (two clock reads per call), so the parts are shares of the
wrapped run; the whole is also timed unwrapped. The floor beside it: a bare Python loop of one
float update per physics step (part 5's), in this process.

    python benchmarks/_offline_split.py [--params-file config/closed_loop.yaml] [--duration 60]

prints one JSON object: seconds of CPU (unwrapped run), µs per wheel cycle per part, the
bare loop's µs per physics step, and the real-time factor the fast path alone would allow.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from rw_ros.model.wheel.fast_path import FastPath
from rw_ros.model.wheel.wheel import Wheel
from rw_ros.offline.loop import ClosedLoop, load_loop, run_loop

PARTS: tuple[tuple[str, type, str], ...] = (
    ('wheels: advance (all of it)', Wheel, 'advance'),
    ('wheels: fast-path steps', FastPath, 'steps'),
    ('wheels: output', Wheel, '_output'),
    ('spacecraft: feed and integrate', ClosedLoop, '_feed'),
    ('controller: ticks', ClosedLoop, '_control'),
    ('row', ClosedLoop, '_row'),
)


def _timed(fn: Callable[..., Any], name: str, spent: Counter) -> Callable[..., Any]:
    clock = time.perf_counter

    def wrapper(*args: Any, **kwargs: Any) -> Any:
        t0 = clock()
        try:
            return fn(*args, **kwargs)
        finally:
            spent[name] += clock() - t0

    return wrapper


def bare_step_us(steps: int) -> float:
    """µs per step of a bare Python loop of one float update per step (best of three)."""
    best = float('inf')
    for _ in range(3):
        t0 = time.process_time()
        x = 0.0
        for _ in range(steps):
            x += 1e-3
        best = min(best, time.process_time() - t0)
    return best / steps * 1e6


def split(path: str, duration_s: float) -> dict[str, Any]:
    """The loop's CPU s unwrapped, its µs per cycle per part (wrapped), and its floor."""
    setup = load_loop(path)
    cycles = round(duration_s * next(iter(setup.wheels.values())).publish_rate)
    steps = sum(c.steps_per_publish for c in setup.wheels.values()) * cycles
    t0 = time.process_time()
    run_loop(setup, duration_s)
    cpu = time.process_time() - t0
    spent: Counter = Counter()
    originals = [(cls, attr, getattr(cls, attr)) for _, cls, attr in PARTS]
    try:
        for (name, cls, attr), (_, _, fn) in zip(PARTS, originals, strict=True):
            setattr(cls, attr, _timed(fn, name, spent))
        t0 = time.perf_counter()
        run_loop(setup, duration_s)
        wrapped = time.perf_counter() - t0
    finally:
        for cls, attr, fn in originals:
            setattr(cls, attr, fn)
    fast_share = spent['wheels: fast-path steps'] / wrapped
    per_cycle = cpu / cycles * 1e6
    return {
        'params_file': path, 'duration_s': duration_s, 'cycles': cycles, 'steps': steps,
        'cpu_s': cpu, 'real_time_factor': duration_s / cpu,
        'us_per_cycle_total': per_cycle,
        # each part's share of the wrapped run, in µs of the unwrapped one
        'us_per_cycle': {name: spent[name] / wrapped * per_cycle for name, _, _ in PARTS},
        'fast_path_us_per_step': fast_share * cpu / steps * 1e6,
        'fast_path_alone_factor': duration_s / (fast_share * cpu),
        'bare_us_per_step': bare_step_us(steps),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--params-file', default='config/closed_loop.yaml')
    parser.add_argument('--duration', type=float, default=60.0)
    args = parser.parse_args()
    print(json.dumps(split(args.params_file, args.duration)))


if __name__ == '__main__':
    main()
