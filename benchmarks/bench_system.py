"""The live system measured side by side with same-run baselines; rewrites benchmarks/RESULTS.md.

`make bench` runs this (at most 20 minutes): telemetry seen from another process (1), command
latency (2), cost and a profile (3), scale (4), offline throughput (5), shutdown (6), a Monte
Carlo campaign on Dask against the same runs back to back (7, issue 24), each as a
table of target, figure, baseline, ratio and met / missed. A part that cannot run is reported
as "failed: <why>" and the run goes on; every process it started is stopped at the end, and the
run exits 0. The earlier contents of RESULTS.md are kept under "Previous runs".

    python benchmarks/bench_system.py [--parts 1,2,3,4,5,6,7] [--quick] [--out FILE]

`--quick` shortens every duration (a smoke run: its figures are not the issue's); it writes
`--out` only when given one.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _campaign import campaign  # noqa: E402
from _harness import Part, Row, load_average, machine_lines, render_results, stop_all  # noqa: E402
from _live import Ctx, cost, latency, profile, scale, telemetry  # noqa: E402
from _offline import shutdown, throughput  # noqa: E402

from rw_ros.live.domain import use_free_domain  # noqa: E402

RESULTS = Path(__file__).resolve().parent / 'RESULTS.md'
BUDGET_S = 19 * 60.0
"""The whole run's time budget; parts that would not fit are skipped and say so."""
INTRO = """\
Written by `make bench` (`benchmarks/bench_system.py`); do not edit the newest run by hand. The
machine is shared and noisy, so every figure stands beside a baseline measured in the same run
and their ratio; "met / missed" compares the figure with the issue's target (issue 12), never a
loosened one. The older hand-run benchmarks (`bench_core.py`, `bench_loop.py`,
`bench_wheel_node.py`) are still there to run by hand; their earlier tables are under
"Previous runs"."""

PARTS = [('1', telemetry), ('2', latency), ('3', cost), ('3', profile), ('5', throughput),
         ('6', shutdown), ('7', campaign), ('4', scale)]
"""Run order (scale last: it adds wheels while the budget lasts); the tables are in part order.
The minimum seconds each part needs are in MIN_S."""
MIN_S = {'telemetry': 220.0, 'latency': 60.0, 'cost': 80.0, 'profile': 40.0, 'scale': 200.0,
         'throughput': 40.0, 'shutdown': 90.0, 'campaign': 150.0}


def failed(number: str, fn_name: str, why: str) -> Part:
    """The table of a part that could not run."""
    return Part(f'{number}. {fn_name}: failed', 'The part did not complete.',
                [Row(fn_name, verdict=f'failed: {why}')])


def main() -> int:
    """Run the chosen parts and write RESULTS.md; 0 even when a part fails."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--parts', default='1,2,3,4,5,6,7', help='comma list of part numbers')
    parser.add_argument('--quick', action='store_true', help='short durations (smoke run)')
    parser.add_argument('--out', type=Path, help=f'results file (default {RESULTS.name}, '
                        'none with --quick)')
    args = parser.parse_args()
    out = args.out or (None if args.quick else RESULTS)
    wanted = set(args.parts.split(','))
    if 'ROS_DOMAIN_ID' not in os.environ and use_free_domain() is None:
        print('bench: every ROS domain ID is held by another rw_ros process', file=sys.stderr)
        return 0
    tmp = Path(tempfile.mkdtemp(prefix='rw_ros_bench_'))
    ctx = Ctx(tmp=tmp, deadline=time.monotonic() + BUDGET_S)
    if args.quick:
        ctx.telemetry_s, ctx.cost_s, ctx.scale_s, ctx.loop_rate_s, ctx.steps = 5, 5, 5, 5, 20
    started = datetime.now(timezone.utc)
    load_start = load_average()
    parts: list[Part] = []
    try:
        for number, fn in PARTS:
            if number not in wanted:
                continue
            name = fn.__name__
            if ctx.left() < (10.0 if args.quick else MIN_S[name]):
                parts.append(failed(number, name, 'skipped: too little of the budget left'))
                continue
            t0 = time.monotonic()
            print(f'== part {number}: {name}', flush=True)
            load_before = load_average().split()[0]
            try:
                parts.append(fn(ctx))
                parts[-1].notes.append(f'Load average (1 min) before / after this part: '
                                       f'{load_before} / {load_average().split()[0]}.')
            except Exception as exc:  # noqa: BLE001 - reported in the table, the run goes on
                traceback.print_exc()
                parts.append(failed(number, name, f'{type(exc).__name__}: {exc}'))
            finally:
                stop_all()
            print(f'   {time.monotonic() - t0:.0f} s', flush=True)
    finally:
        stop_all()
    minutes = (datetime.now(timezone.utc) - started).total_seconds() / 60.0
    title = f'Run of {started:%Y-%m-%d %H:%M} UTC ({minutes:.1f} min)'
    parts.sort(key=lambda p: p.title.split(' ', 1)[0])  # '1.', '3.', '3b.', ...
    text = render_results(title, INTRO, machine_lines(load_start, load_average()), parts,
                          out.read_text(encoding='utf-8') if out and out.exists() else '')
    if out:
        out.write_text(text, encoding='utf-8')
        print(f'bench: wrote {out}')
    else:
        print(text)
    shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
