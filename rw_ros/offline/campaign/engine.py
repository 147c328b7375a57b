"""A campaign's runs on Dask (dask.distributed): an embedded local cluster, or one by address.

Each run is one task, `run_one(spec, run_id)` in a worker process (the closed loop in-process,
no subprocess per run). Results come back as they finish; each batch of finished runs is written
at once as a Parquet part (`rw_ros.offline.campaign.table`), so a campaign stopped by a signal
or killed keeps every run that had come back, and `--resume` runs only the others. The table is
sorted by run id and every run draws from (seed, run id) alone, so the table is the same whatever
the number of workers, their order or the cluster.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rw_ros.offline.campaign.draws import draw_run
from rw_ros.offline.campaign.figures import figure_columns, run_one, template_row, timed_run
from rw_ros.offline.campaign.spec import CampaignSpec
from rw_ros.offline.campaign.table import schema_of, write_part

Progress = Callable[[int, int, int, float], None]
"""`progress(done, failed, total, runs_per_s)`, after every batch of finished runs."""
LOCAL_HTTP = '127.0.0.1:0'
"""Where a local cluster's scheduler serves HTTP: any free port of this host."""


class CampaignError(ValueError):
    """A campaign that cannot run where it was sent (no scheduler at the address)."""


@dataclass
class Tally:
    """How a campaign went: runs finished (failed among them) out of the runs asked for, the
    wall time, and the seconds the runs took in their workers (the rest is the engine's)."""

    total: int
    done: int = 0
    failed: int = 0
    wall_s: float = 0.0
    run_s: float = 0.0


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Any]:
    """A dask.distributed Client: of the cluster at `scheduler` (tcp://host:8786), else of an
    embedded LocalCluster with `workers` worker processes (default: one per core), one thread
    each (a run holds the GIL). Closed, and the local cluster shut down, on leaving."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout='10s')
        except (OSError, TimeoutError, ValueError) as exc:
            raise CampaignError(f'--scheduler {scheduler!r}: no Dask scheduler answers there '
                                f'({type(exc).__name__}: {exc})') from None
        with client:
            yield client
        return
    n = workers if workers is not None else (os.cpu_count() or 1)
    # The workers start with SIGINT ignored: a Ctrl-C at the terminal reaches the whole process
    # group, and the campaign's own process is the one to stop them (closing the cluster).
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    # Dask's nanny sets its workers' environment (OMP_NUM_THREADS=1, MALLOC_TRIM_THRESHOLD_,
    # PYTHONHASHSEED...) in this process's os.environ before it spawns them, and leaves it:
    # this process and whatever it starts afterwards would inherit it (GNU nproc then counts
    # one core). It is put back once the workers are up, and again at the end (a respawn).
    environ = dict(os.environ)
    try:
        # Its HTTP server (dashboard or not) on a free port: 8787 may be another cluster's.
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=LOCAL_HTTP, silence_logs=logging.ERROR)
    finally:
        signal.signal(signal.SIGINT, previous)
        restore_environ(environ)
    try:
        with Client(cluster) as client:
            yield client
    finally:
        cluster.close()
        restore_environ(environ)


def restore_environ(environ: dict[str, str]) -> None:
    """Make os.environ `environ` again: the variables added since removed, the changed reset."""
    for name in set(os.environ) - set(environ):
        del os.environ[name]
    os.environ.update(environ)


INTERRUPT_NOISE = ('distributed', 'tornado.application', 'asyncio')
"""Loggers that report, with a traceback, the connections a Ctrl-C closes mid-message."""


def run_campaign(spec: CampaignSpec, run_ids: Sequence[int], out_dir: Path, client: Any,
                 progress: Progress | None = None) -> Tally:
    """Run `run_ids` on the client's cluster; every finished batch is written to `out_dir` as
    a part as soon as it is back. A KeyboardInterrupt cancels what has not finished (and
    propagates): what is written stays."""
    from distributed import as_completed

    tally = Tally(len(run_ids))
    if not run_ids:
        return tally
    schema = schema_of(template_row(spec))
    start = time.monotonic()
    shared = client.scatter(spec, broadcast=True)
    futures = [client.submit(timed_run, shared, k, pure=False, retries=0) for k in run_ids]
    ids = {f.key: k for f, k in zip(futures, run_ids, strict=True)}
    try:
        for batch in as_completed(futures, with_results=True, raise_errors=False).batches():
            rows = [_row(spec, ids[f.key], result) for f, result in batch]
            tally.run_s += sum(result[1] for _, result in batch if isinstance(result, tuple))
            write_part(out_dir, rows, schema)
            tally.done += len(rows)
            tally.failed += sum(r['failed'] for r in rows)
            tally.wall_s = time.monotonic() - start
            if progress is not None:
                progress(tally.done, tally.failed, tally.total, tally.done / tally.wall_s)
    except KeyboardInterrupt:
        # Stopping drops results on their way and closes connections mid-message: Dask logs
        # each as an error, with a traceback, though nothing is lost that was written; so does
        # tornado for as_completed's own tasks still gathering a result (tornado.application).
        for name in INTERRUPT_NOISE:
            logging.getLogger(name).setLevel(logging.CRITICAL)
        raise
    finally:
        client.cancel(futures)
        tally.wall_s = time.monotonic() - start
    return tally


def _row(spec: CampaignSpec, run_id: int, result: Any) -> dict[str, Any]:
    """A finished task's row; a task that raised in Dask itself (its worker lost, a result
    that would not unpickle) is recorded as a failed run, with Dask's error."""
    if isinstance(result, tuple):
        return result[0]
    row = template_row(spec)  # every column, of its type
    row.update(draw_run(spec, run_id).values)
    row.update({k: float('nan') for k in figure_columns(spec) if k != 'settled'})
    row.update({'run_id': run_id, 'failed': True,
                'error': f'{type(result).__name__}: {result}'})
    return row


def run_serially(spec: CampaignSpec, run_ids: Sequence[int]) -> list[dict[str, Any]]:
    """The same runs back to back in this process, without Dask (the benchmarks' baseline)."""
    return [run_one(spec, k) for k in run_ids]
