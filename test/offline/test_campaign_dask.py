"""Campaigns on real Dask clusters (issue 24): one or two workers or a cluster by address give
the same table; a failed run is recorded; a killed campaign resumes without re-running what
finished; Ctrl-C stops it with what finished saved; rerun and report read the table back.

Every cluster is shut down in its test or fixture, and every process a test starts is checked
gone (psutil: the children it had) before the test ends.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pyarrow.compute as pc
import pyarrow.parquet as pq
import pytest
import yaml

from rw_ros.cli import main
from rw_ros.offline.campaign import engine, table
from rw_ros.offline.campaign.spec import load_campaign

REPO = Path(__file__).resolve().parents[2]
PYRAMID = REPO / 'config' / 'closed_loop.yaml'
RUNS = 6
DISPERSIONS = [
    {'node': '/spacecraft_node', 'parameter': 'inertia', 'index': [0, 4, 8],
     'distribution': 'normal', 'std': 0.05, 'apply': 'scale'},
    {'node': 'wheels', 'per_wheel': True, 'parameter': 'wheel.axis',
     'distribution': 'rotation', 'std_deg': 0.2},
    # one value in three is refused by the wheel's table (friction below zero): a failed run
    {'node': '/rw2/wheel_node', 'parameter': 'friction.coulomb', 'distribution': 'choice',
     'values': [0.002, 0.0015, -1.0]},
    {'node': 'wheels', 'distribution': 'failure', 'fault': 'seized', 'probability': 0.5,
     'time': [0.1, 0.4]},
    # torque noise on: each run's own noise seeds (the table's <wheel>.random_seed) matter
    {'node': 'wheels', 'parameter': 'motor.torque_noise', 'distribution': 'uniform',
     'low': 1e-4, 'high': 3e-4},
]


def campaign_file(folder: Path, duration: float = 0.5) -> Path:
    path = folder / 'campaign.yaml'
    path.write_text(yaml.safe_dump({'params_file': str(PYRAMID), 'duration': duration,
                                    'seed': 7, 'runs': RUNS, 'dispersions': DISPERSIONS}),
                    encoding='utf-8')
    return path


def rows_of(out: Path) -> str:
    """The table as text, floats exact (repr; NaN equals NaN)."""
    return repr(pq.read_table(out / table.TABLE).to_pylist())


def gone(procs: list[psutil.Process], timeout_s: float = 60.0) -> list[psutil.Process]:
    """Wait for the processes to end (an unreaped zombie is gone); those still alive, killed."""
    multiprocessing.active_children()  # reaps this process's ended children

    def over(p: psutil.Process) -> bool:
        try:
            return p.status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    deadline = time.monotonic() + timeout_s
    alive = [p for p in procs if not over(p)]
    while alive and time.monotonic() < deadline:
        time.sleep(0.1)
        alive = [p for p in alive if not over(p)]
    for p in alive:
        p.kill()
    return alive


@pytest.fixture(autouse=True)
def no_process_left():
    """Every process a test started (a command's own cluster, a killed campaign's workers) has
    ended when it ends."""
    before = set(_workers())
    yield
    assert gone(list(set(_workers()) - before)) == []


@pytest.fixture(scope='module')
def two_workers():
    """The engine's local cluster of two worker processes: its scheduler's address and its
    client; shut down after the module."""
    before = set(_workers())
    with engine.dask_client(2) as client:
        client.wait_for_workers(2)
        yield client.scheduler.address, client
    assert gone(list(set(_workers()) - before)) == []


def _workers() -> list[psutil.Process]:
    """This process's children but multiprocessing's resource tracker (the standard library's,
    started once, with the first worker process, for the whole session)."""
    return [p for p in psutil.Process().children(recursive=True)
            if 'multiprocessing.resource_tracker' not in ' '.join(p.cmdline())]


def test_one_two_workers_and_a_cluster_by_address_give_the_same_table(
        tmp_path: Path, two_workers) -> None:
    address, client = two_workers
    path = campaign_file(tmp_path)
    # two workers: the engine on the fixture's cluster
    spec = load_campaign(path, 0.01)
    two = tmp_path / 'two'
    calls: list[tuple] = []
    tally = engine.run_campaign(spec, list(range(RUNS)), two, client,
                                lambda *a: calls.append(a))
    table.combine(two)
    assert (tally.done, tally.total) == (RUNS, RUNS)
    # progress after every batch: runs done (rising to all), failed, of all, a rate
    assert [c[0] for c in calls] == sorted({c[0] for c in calls}) and calls[-1][0] == RUNS
    assert calls[-1][1:3] == (tally.failed, RUNS) and all(c[3] > 0.0 for c in calls)
    workers = {ws for ws in client.run(os.getpid).values()}
    assert len(workers) == 2
    # one worker: the command's own embedded cluster
    one = tmp_path / 'one'
    environ = dict(os.environ)
    assert main(['campaign', str(path), '--workers', '1', '--out', str(one)]) == 0
    assert dict(os.environ) == environ, 'the workers\' environment (OMP_NUM_THREADS) left here'
    # by address: the command sends the runs to the fixture's scheduler
    by_address = tmp_path / 'address'
    assert main(['campaign', str(path), '--scheduler', address,
                 '--out', str(by_address)]) == 0
    assert rows_of(one) == rows_of(two) == rows_of(by_address)
    rows = pq.read_table(one / table.TABLE).to_pylist()
    assert [r['run_id'] for r in rows] == list(range(RUNS))
    # a failed run is recorded with its error; the others ran
    failed = [r for r in rows if r['failed']]
    assert failed and len(failed) < RUNS
    assert all(r['rw2.friction.coulomb'] == -1.0 and 'friction.coulomb' in r['error']
               for r in failed)
    assert all(math.isfinite(r['final_error_deg']) and r['error'] == ''
               for r in rows if not r['failed'])
    assert {r['wheels.fault.seized.wheel'] for r in rows} - {''}, 'no failure drawn'
    seeds = [r[f'rw{i}.random_seed'] for r in rows for i in range(1, 5)]
    assert len(set(seeds)) == len(seeds), 'every run and wheel its own noise seed'


def test_rerun_replays_a_run_as_the_campaign_ran_it(tmp_path: Path, two_workers,
                                                    capsys: pytest.CaptureFixture) -> None:
    address, _ = two_workers
    path = campaign_file(tmp_path)
    out = tmp_path / 'c'
    assert main(['campaign', str(path), '--scheduler', address,
                 '--out', str(out)]) == 0
    rows = pq.read_table(out / table.TABLE).to_pylist()
    seized = next(r for r in rows if r['wheels.fault.seized.wheel'] and not r['failed'])
    csv = tmp_path / 'run.csv'
    assert main(['campaign', 'rerun', str(out), str(seized['run_id']), '--out', str(csv)]) == 0
    header, *lines = csv.read_text(encoding='utf-8').splitlines()
    last = dict(zip(header.split(','), lines[-1].split(','), strict=True))
    assert float(last['error_deg']) == seized['final_error_deg']  # its noise seeds too
    wheel = seized['wheels.fault.seized.wheel'].strip('/')
    assert float(last[f'{wheel}_speed']) == 0.0  # the failed wheel seized in the replay too
    # a bag of the same run, read back: the last imu attitude is the CSV's, to the last digit
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.closed_loop import loop_columns

    bag = tmp_path / 'run_bag'
    assert main(['campaign', 'rerun', str(out), str(seized['run_id']), '--out', str(bag)]) == 0
    columns = loop_columns(open_bag(bag).messages)
    assert [columns[q][-1] for q in ('qx', 'qy', 'qz', 'qw')] == [
        float(last[q]) for q in ('qx', 'qy', 'qz', 'qw')]
    assert columns[f'{wheel}_speed'][-1] == 0.0
    # a table whose noise seed is not the one the run draws is refused, not replayed otherwise
    whole = pq.read_table(out / table.TABLE)
    k = whole.column_names.index('rw1.random_seed')
    pq.write_table(whole.set_column(k, 'rw1.random_seed', pc.add(whole.column(k), 1)),
                   out / table.TABLE)
    capsys.readouterr()
    assert main(['campaign', 'rerun', str(out), str(seized['run_id']), '--out',
                 str(tmp_path / 'other.csv')]) == 2
    assert 'rw1.random_seed is' in capsys.readouterr().err
    assert not (tmp_path / 'other.csv').exists()
    pq.write_table(whole, out / table.TABLE)
    assert main(['campaign', 'report', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'p50' in text and 'p95' in text and 'p99.7' in text and 'failed run' in text
    assert 'random_seed' not in text  # a noise seed is no driver of a figure
    assert (out / 'report.png').stat().st_size > 10_000


def _start(path: Path, out: Path, runs: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, '-m', 'rw_ros.cli', 'campaign', str(path), '--runs', str(runs),
         '--workers', '1', '--out', str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True)


def _wait_for_parts(proc: subprocess.Popen, out: Path, n: int, timeout_s: float = 120.0) -> None:
    """Until the campaign has written `n` parts (the handshake: its own output files)."""
    deadline = time.monotonic() + timeout_s
    while len(list((out / table.PARTS).glob('part-*.parquet'))
              if (out / table.PARTS).is_dir() else []) < n:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, 'no part written'
        time.sleep(0.05)


def test_a_killed_campaign_resumes_without_rerunning_what_finished(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = campaign_file(tmp_path, duration=1.0)
    out, runs = tmp_path / 'c', 40
    proc = _start(path, out, runs)
    try:
        _wait_for_parts(proc, out, 2)
        children = psutil.Process(proc.pid).children(recursive=True)
        proc.kill()  # SIGKILL: no handler, no clean-up, the worst case
        proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert gone(children) == [], 'workers left behind by a killed campaign'
    finished = table.finished_ids(out)
    assert 0 < len(finished) < runs
    before = {r['run_id']: r for p in sorted((out / table.PARTS).glob('part-*.parquet'))
              for r in pq.read_table(p).to_pylist()}
    asked: list[list[int]] = []
    real = engine.run_campaign

    def counting(spec, run_ids, *args, **kw):
        asked.append(list(run_ids))
        return real(spec, run_ids, *args, **kw)

    monkeypatch.setattr(engine, 'run_campaign', counting)
    assert main(['campaign', str(path), '--runs', str(runs), '--workers', '2', '--out',
                 str(out), '--resume']) == 0
    assert asked == [sorted(set(range(runs)) - finished)]
    rows = pq.read_table(out / table.TABLE).to_pylist()
    assert [r['run_id'] for r in rows] == list(range(runs))
    assert all(repr(rows[k]) == repr(before[k]) for k in before)
    assert not (out / table.PARTS).exists()


def test_ctrl_c_ends_the_campaign_with_what_finished_saved(tmp_path: Path) -> None:
    path = campaign_file(tmp_path, duration=1.0)
    out, runs = tmp_path / 'c', 40
    proc = _start(path, out, runs)
    try:
        _wait_for_parts(proc, out, 1)
        children = psutil.Process(proc.pid).children(recursive=True)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert 'interrupted' in err and '--resume' in err and 'Traceback' not in err, err
    assert gone(children) == []
    rows = pq.read_table(out / table.TABLE).to_pylist()
    assert 0 < len(rows) < runs
    assert main(['campaign', str(path), '--runs', str(runs), '--out', str(out)]) != 0
