"""Part 7 of the benchmarks: a Monte Carlo campaign on Dask against the same runs back to back.

`campaign(ctx)` returns a `Part`; `python benchmarks/_campaign.py [RUNS] [DURATION_S]` runs it
alone and prints its table (the machine is shared: the figures are ratios to a same-run
baseline).
"""

from __future__ import annotations

import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _harness import Part, Row, ratio, verdict  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
CAMPAIGN = REPO / 'config' / 'campaign_pyramid.yaml'


def _warm(spec) -> bool:
    """In a worker: one short run, so that the first timed run does not pay for the imports
    and first calls (as the baseline's warm-up run in this process)."""
    from rw_ros.offline.campaign.figures import run_one

    run_one(replace(spec, duration_s=0.1), 0)
    return True


def _timed_campaign(spec, run_ids: list[int], workers: int, out: Path
                    ) -> tuple[float, float, list]:
    """Wall s of the runs on a local cluster of `workers` (started and warmed untimed), the
    seconds the runs took in the workers, and the rows."""
    from rw_ros.offline.campaign import table
    from rw_ros.offline.campaign.engine import dask_client, run_campaign

    with dask_client(workers) as client:
        client.wait_for_workers(workers)
        client.run(_warm, spec)
        t0 = time.monotonic()
        tally = run_campaign(spec, run_ids, out, client)
        wall = time.monotonic() - t0
    return wall, tally.run_s, table.combine(out).to_pylist()


def campaign(ctx: object = None, runs: int = 8, duration_s: float = 20.0) -> Part:
    """Throughput on two workers against one process running the same runs back to back, and
    the engine's overhead per run (one worker against the same)."""
    from rw_ros.cli.loop import LOOP_SETTLE_DEG
    from rw_ros.offline.campaign.engine import run_serially
    from rw_ros.offline.campaign.spec import load_campaign

    part = Part('7. Monte Carlo campaign on Dask',
                f'config/campaign_pyramid.yaml, {runs} runs of {duration_s:g} s each. Baseline: '
                'the same runs back to back in this process (`run_serially`, no Dask). The '
                'campaign: `run_campaign` on an embedded LocalCluster (its start and the '
                'workers\' imports not timed), two worker processes for the throughput, one '
                'for the engine\'s overhead per run (scheduling, pickling, the Parquet parts: '
                'the wall time less the runs\' own time in the worker).')
    spec = replace(load_campaign(CAMPAIGN, LOOP_SETTLE_DEG), duration_s=duration_s)
    ids = list(range(runs))
    run_serially(replace(spec, duration_s=0.1), ids[:1])  # imports and caches, as _warm
    t0 = time.monotonic()
    serial = run_serially(spec, ids)
    serial_s = time.monotonic() - t0
    with tempfile.TemporaryDirectory(prefix='rw_ros_campaign_bench_') as tmp:
        two_s, two_run_s, two_rows = _timed_campaign(spec, ids, 2, Path(tmp) / 'two')
        one_s, one_run_s, one_rows = _timed_campaign(spec, ids, 1, Path(tmp) / 'one')
    same = repr(two_rows) == repr(one_rows) == repr(sorted(serial, key=lambda r: r['run_id']))
    speedup = serial_s / two_s
    part.rows.append(Row('throughput, two workers', target='at least 1.8× one process',
                         figure=f'{runs / two_s:.2f} runs/s ({two_s:.1f} s)',
                         baseline=f'{runs / serial_s:.2f} runs/s ({serial_s:.1f} s)',
                         ratio=ratio(serial_s, two_s), verdict=verdict(speedup >= 1.8),
                         note=('tables identical' if same else 'TABLES DIFFER')
                         + f'; a run took {two_run_s / runs:.2f} s in a worker, '
                         f'{serial_s / runs:.2f} s back to back'))
    # The engine's share: the campaign's wall time less what the runs took in the worker, per
    # run, against a run's own time there (the worker's speed, not this process's: on a
    # loaded machine two processes run at different speeds)
    overhead = (one_s - one_run_s) / one_run_s
    per_run_ms = (one_s - one_run_s) / runs * 1e3
    part.rows.append(Row('engine overhead per run, one worker', target='under 5 % of a run',
                         figure=f'{overhead * 100.0:.1f} % ({per_run_ms:.0f} ms per run)',
                         baseline=f'{one_run_s / runs:.2f} s per run in the worker',
                         ratio=ratio(one_s, one_run_s), verdict=verdict(overhead < 0.05),
                         note=f'one worker against this process: {one_s / serial_s:.2f}× the '
                         'back-to-back wall time'))
    return part


if __name__ == '__main__':
    from _harness import render_part

    args = [float(a) for a in sys.argv[1:]]
    print(render_part(campaign(None, int(args[0]) if args else 8,
                               args[1] if len(args) > 1 else 20.0)))
