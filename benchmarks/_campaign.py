"""Part 7 of the benchmarks: a Monte Carlo campaign on Dask against the same runs back to back.

`campaign(ctx)` returns a `Part`; `python benchmarks/_campaign.py [RUNS] [DURATION_S]` runs it
alone and prints its table (the machine is shared: the figures are ratios to a same-run
baseline).
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from dataclasses import dataclass, replace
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


@dataclass
class Timed:
    """One campaign on a local cluster: its start (the cluster up, its workers registered),
    the workers' warm-up (imports, first calls), the runs' wall time, the seconds the runs took
    in the workers, and the rows."""

    start_s: float
    warm_s: float
    wall_s: float
    run_s: float
    rows: list


def _timed_campaign(spec, run_ids: list[int], workers: int, out: Path) -> Timed:
    """The runs on a local cluster of `workers`, the start and warm-up timed apart."""
    from rw_ros.offline.campaign import table
    from rw_ros.offline.campaign.engine import dask_client, run_campaign

    t0 = time.monotonic()
    with dask_client(workers) as client:
        client.wait_for_workers(workers)
        t1 = time.monotonic()
        client.run(_warm, spec)
        t2 = time.monotonic()
        tally = run_campaign(spec, run_ids, out, client)
        wall = time.monotonic() - t2
    return Timed(t1 - t0, t2 - t1, wall, tally.run_s, table.combine(out).to_pylist())


def _pair_half(spec, run_ids: list[int]) -> tuple[float, float]:
    """In a plain process: `run_ids` back to back; its monotonic start and end (one clock
    for every process of the machine)."""
    from rw_ros.offline.campaign.engine import run_serially

    t0 = time.monotonic()
    run_serially(spec, run_ids)
    return t0, time.monotonic()


def _pair(spec, run_ids: list[int]) -> float:
    """Wall s of the runs split in two halves, each back to back in its own plain process
    (spawned and warmed untimed; no Dask): what two processes get of this machine at best."""
    import multiprocessing

    with multiprocessing.get_context('spawn').Pool(2) as pool:
        pool.map(_warm, [spec, spec], chunksize=1)  # the imports in each process, untimed
        halves = [run_ids[0::2], run_ids[1::2]]
        spans = pool.starmap(_pair_half, [(spec, h) for h in halves], chunksize=1)
    return max(end for _, end in spans) - min(start for start, _ in spans)


def campaign(ctx: object = None, runs: int = 32, duration_s: float = 20.0) -> Part:
    """Throughput on two workers against one process running the same runs back to back, the
    cluster's start apart, the machine's own two-process ceiling, and the engine's overhead
    per run (one worker against its runs' own time and against the same runs back to back)."""
    from rw_ros.cli.loop import LOOP_SETTLE_DEG
    from rw_ros.offline.campaign.engine import run_serially
    from rw_ros.offline.campaign.spec import load_campaign

    part = Part('7. Monte Carlo campaign on Dask',
                f'config/campaign_pyramid.yaml, {runs} runs of {duration_s:g} s each. Baseline: '
                'the same runs back to back in this process (`run_serially`, no Dask, warmed by '
                'a short run), before and after the rest: their mean. The campaign: '
                '`run_campaign` on an embedded LocalCluster, two worker processes for the '
                'throughput, one for the engine\'s overhead. A '
                'campaign\'s throughput is a steady state (hundreds of runs): the throughput '
                'rows time the runs only, from the first submitted to the last written; the '
                'cluster\'s start (processes up, workers registered) and the workers\' '
                'warm-up (imports and first calls: one 0.1 s run each) are a one-off per '
                'campaign, timed apart in their own row. "Two plain processes" is the same '
                'runs split in halves over two spawned, warmed processes without Dask: what '
                'two processes get of this machine at best.')
    spec = replace(load_campaign(CAMPAIGN, LOOP_SETTLE_DEG), duration_s=duration_s)
    ids = list(range(runs))
    run_serially(replace(spec, duration_s=0.1), ids[:1])  # imports and caches, as _warm
    load_before = os.getloadavg()[0]
    # The baseline twice, before and after the rest: the machine is shared, and its load can
    # change in the minutes this part takes; their mean stands against the rest, and a change
    # between the two is named in the notes.
    t0 = time.monotonic()
    serial = run_serially(spec, ids)
    before_s = time.monotonic() - t0
    with tempfile.TemporaryDirectory(prefix='rw_ros_campaign_bench_') as tmp:
        two = _timed_campaign(spec, ids, 2, Path(tmp) / 'two')
        pair_s = _pair(spec, ids)
        one = _timed_campaign(spec, ids, 1, Path(tmp) / 'one')
    t0 = time.monotonic()
    run_serially(spec, ids)
    after_s = time.monotonic() - t0
    serial_s = (before_s + after_s) / 2.0
    drift = after_s / before_s - 1.0
    part.notes.append(f'Baseline {before_s:.1f} s before the campaigns and {after_s:.1f} s after '
                      f'({drift * 100.0:+.0f} %); load average {load_before:.1f} before, '
                      f'{os.getloadavg()[0]:.1f} after.'
                      + (' The load changed during the part: its ratios are not reliable.'
                         if abs(drift) > 0.10 else ''))
    same = repr(two.rows) == repr(one.rows) == repr(sorted(serial, key=lambda r: r['run_id']))
    per_run_s = serial_s / runs
    part.rows.append(Row(
        'throughput, two workers (steady state: start and warm-up not timed, next row)',
        target='at least 1.8× one process', figure=f'{runs / two.wall_s:.2f} runs/s '
        f'({two.wall_s:.1f} s)', baseline=f'{runs / serial_s:.2f} runs/s ({serial_s:.1f} s)',
        ratio=ratio(serial_s, two.wall_s), verdict=verdict(serial_s / two.wall_s >= 1.8),
        note=('tables identical' if same else 'TABLES DIFFER')
        + f'; a run took {two.run_s / runs:.2f} s in a worker, {per_run_s:.2f} s back to back'))
    fixed_s = two.start_s + two.warm_s
    part.rows.append(Row(
        'cluster start and warm-up, two workers (one-off per campaign)',
        figure=f'{fixed_s:.1f} s ({two.start_s:.1f} s start, {two.warm_s:.1f} s warm-up)',
        baseline=f'{per_run_s:.2f} s per run back to back',
        ratio=ratio(fixed_s, per_run_s),
        note=f'with it, these {runs} runs: {ratio(serial_s, two.wall_s + fixed_s)} one '
        f'process; one worker\'s: {one.start_s + one.warm_s:.1f} s'))
    part.rows.append(Row(
        'two plain processes, no Dask (the machine\'s ceiling)',
        figure=f'{runs / pair_s:.2f} runs/s ({pair_s:.1f} s)',
        baseline=f'{runs / serial_s:.2f} runs/s ({serial_s:.1f} s)', ratio=ratio(serial_s, pair_s),
        note=f'two workers reach {ratio(pair_s, two.wall_s)} of it'))
    # The engine's share: the campaign's wall time less what the runs took in the worker, per
    # run, against a run's own time there (the worker's speed, not this process's: on a
    # loaded machine two processes run at different speeds)
    overhead = (one.wall_s - one.run_s) / one.run_s
    per_run_ms = (one.wall_s - one.run_s) / runs * 1e3
    part.rows.append(Row('engine overhead per run, one worker, against its runs in the worker',
                         target='under 5 % of a run',
                         figure=f'{overhead * 100.0:.1f} % ({per_run_ms:.0f} ms per run)',
                         baseline=f'{one.run_s / runs:.2f} s per run in the worker',
                         ratio=ratio(one.wall_s, one.run_s), verdict=verdict(overhead < 0.05)))
    # And against this process: what a campaign on one worker costs over the same runs back to
    # back (the engine and the worker's own slower runs alike)
    against = one.wall_s / serial_s - 1.0
    part.rows.append(Row('overhead per run, one worker, against back to back',
                         target='under 5 % of a run',
                         figure=f'{against * 100.0:+.1f} % ({one.wall_s / runs:.2f} s per run)',
                         baseline=f'{per_run_s:.2f} s per run back to back',
                         ratio=ratio(one.wall_s, serial_s), verdict=verdict(against < 0.05)))
    return part


if __name__ == '__main__':
    from _harness import render_part

    args = [float(a) for a in sys.argv[1:]]
    print(render_part(campaign(None, int(args[0]) if args else 32,
                               args[1] if len(args) > 1 else 20.0)))
