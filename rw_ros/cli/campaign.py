"""`rw-ros campaign`: a Monte Carlo campaign of dispersed closed loops on Dask (issue 24).

    rw-ros campaign FILE [--runs N] [--workers N | --scheduler ADDRESS] [--out DIR] [--resume]
    rw-ros campaign report DIR [--out PNG]
    rw-ros campaign rerun DIR RUN_ID --out OUT.csv|BAG_DIR

FILE: `rw_ros.offline.campaign.spec`; the table and DIR's layout: `rw_ros.offline.campaign.table`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rw_ros.cli.common import INTERRUPTED, duration, error, progress_bar
from rw_ros.cli.loop import LOOP_SETTLE_DEG

DEFAULT_OUT = 'out/campaign'


def add_parser(commands: Any) -> None:
    """Declare `rw-ros campaign` and its arguments."""
    p = commands.add_parser(
        'campaign', help='Monte Carlo campaign of dispersed closed loops on Dask; its report; '
        'one run replayed',
        description='Run a campaign file (a base closed-loop params file, a duration, '
        'dispersions, a seed) on Dask: an embedded local cluster (one worker per core) or '
        '--scheduler. `rw-ros campaign report DIR` summarises a campaign, `rw-ros campaign '
        'rerun DIR RUN_ID --out OUT` replays one run to a CSV or a bag.')
    p.add_argument('target', metavar='FILE|report|rerun',
                   help='the campaign file; or `report DIR`, `rerun DIR RUN_ID`')
    p.add_argument('more', nargs='*', metavar='ARG', help='DIR (report), DIR RUN_ID (rerun)')
    p.add_argument('--runs', type=_count, metavar='N', help='runs (default: the file\'s runs)')
    p.add_argument('--workers', type=_count, metavar='N',
                   help='worker processes of the local cluster (default: one per core)')
    p.add_argument('--scheduler', metavar='ADDRESS',
                   help='an existing Dask cluster (tcp://host:8786) instead of a local one; '
                   'its workers need rw_ros installed')
    p.add_argument('--out', metavar='PATH', help=f'campaign: the output directory (default '
                   f'{DEFAULT_OUT}); report: the figure (default DIR/report.png); rerun: a '
                   'CSV file or a new bag directory')
    p.add_argument('--resume', action='store_true',
                   help='go on with the campaign in --out: run only the runs not finished')
    p.add_argument('--duration', type=duration, metavar='S',
                   help='simulated time of every run, s (default: the file\'s duration)')
    p.set_defaults(handler=run)


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not an integer') from None
    if value < 1:
        raise argparse.ArgumentTypeError(f'{text!r}: expected an integer >= 1')
    return value


def run(args: argparse.Namespace) -> int:
    """`rw-ros campaign` with parsed arguments; the exit status."""
    from rw_ros.offline.campaign.engine import CampaignError
    from rw_ros.offline.loop import LoopError
    from rw_ros.params.errors import ParameterError, ParamsFileError

    try:
        if args.target == 'report':
            from rw_ros.cli.campaign_report import report
            return report(args)
        if args.target == 'rerun':
            from rw_ros.cli.campaign_report import rerun
            return rerun(args)
        return _campaign(args)
    except (ParameterError, ParamsFileError, LoopError, CampaignError) as exc:
        return error('campaign', exc)
    except OSError as exc:
        return error('campaign', f'cannot write {exc.filename!r}: {exc.strerror}')


def _campaign(args: argparse.Namespace) -> int:
    """Run (or resume) the campaign of FILE into --out."""
    import dataclasses

    from rw_ros.offline.campaign import table
    from rw_ros.offline.campaign.spec import load_campaign

    if args.more:
        return error('campaign', f'unexpected arguments {args.more}: rw-ros campaign FILE '
                     '[options], report DIR or rerun DIR RUN_ID')
    if args.workers is not None and args.scheduler is not None:
        return error('campaign', '--workers is for the local cluster: not with --scheduler')
    spec = load_campaign(args.target, LOOP_SETTLE_DEG)
    if args.duration is not None:
        if args.duration <= 0.0:
            return error('campaign', f'--duration {args.duration!r}: expected a positive time')
        spec = dataclasses.replace(spec, duration_s=args.duration)
    from rw_ros.offline.simulate import MAX_ROWS

    cycles = spec.duration_s * max(c.publish_rate for c in spec.setup.wheels.values())
    if cycles > MAX_ROWS:  # as rw-ros loop: every run holds its rows
        return error('campaign', f'duration {spec.duration_s:g} s is {cycles:.0f} wheel cycles '
                     f'a run, over the limit of {MAX_ROWS}')
    runs = args.runs if args.runs is not None else spec.runs
    if runs is None:
        return error('campaign', f'{args.target}: no runs given (a `runs:` key or --runs N)')
    out = Path(args.out or DEFAULT_OUT)
    saved = _save_spec(args, spec, out)
    if saved is not None:
        return saved
    done = table.finished_ids(out)
    todo = [k for k in range(runs) if k not in done]
    print(f'campaign {args.target}: {runs} runs of {spec.duration_s:g} s, seed {spec.seed}; '
          f'{len(done)} finished already, {len(todo)} to run', file=sys.stderr)
    return _execute(args, spec, out, todo, runs)


def _save_spec(args: argparse.Namespace, spec: Any, out: Path) -> int | None:
    """Keep the campaign file and its base params in DIR (a resume checks they are the same);
    an exit status if DIR cannot take this campaign."""
    import yaml

    from rw_ros.offline.campaign import table
    from rw_ros.params.errors import ParamsFileError
    from rw_ros.params.input_files import read_text

    kept = {'campaign': read_text(args.target, 'campaign file', ParamsFileError),
            'params': read_text(spec.params_file, 'params file', ParamsFileError),
            'duration': spec.duration_s}
    saved = out / table.SPEC
    if saved.exists():
        if not args.resume:
            return error('campaign', f'--out {str(out)!r} holds a campaign already: pass '
                         '--resume to go on with it, or another --out')
        before = yaml.safe_load(read_text(saved, 'kept campaign', ParamsFileError))
        if before != kept:
            return error('campaign', f'--resume: {str(out)!r} holds another campaign (its file, '
                         'base params or --duration differ); pass another --out')
        return None
    if args.resume and out.exists() and any(out.iterdir()):
        return error('campaign', f'--resume: {str(out)!r} holds no campaign')
    out.mkdir(parents=True, exist_ok=True)
    (out / table.BASE_PARAMS).write_text(kept['params'], encoding='utf-8')
    tmp = saved.with_suffix('.tmp')
    tmp.write_text(yaml.safe_dump(kept, sort_keys=True, allow_unicode=True), encoding='utf-8')
    tmp.replace(saved)
    return None


def campaign_progress(bar: Any) -> Callable[[int, int, int, float], None]:
    """The engine's progress callback (`engine.Progress`) on `bar`: the runs done of all, the
    failed among them and the rate (runs/s) end its line."""
    def progress(done: int, failed: int, total: int, rate: float) -> None:
        bar.note = f' {done}/{total} runs, {failed} failed, {rate:.2f} runs/s'
        bar(done, total)

    return progress


def _execute(args: argparse.Namespace, spec: Any, out: Path, todo: list[int],
             runs: int) -> int:
    """Run `todo` on Dask with a progress bar; the table combined in DIR in any case."""
    from rw_ros.offline.campaign import table
    from rw_ros.offline.campaign.engine import dask_client, run_campaign

    bar = progress_bar(label='campaign')
    progress = campaign_progress(bar)
    interrupted = False
    try:
        if todo:
            with dask_client(args.workers, args.scheduler) as client:
                tally = run_campaign(spec, todo, out, client, progress)
            print(f'{tally.done} runs in {tally.wall_s:.1f} s ({tally.failed} failed)',
                  file=sys.stderr)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        bar.close()
        whole = table.combine(out)
    n = 0 if whole is None else whole.num_rows
    failed = 0 if whole is None else sum(whole.column('failed').to_pylist())
    where = out / table.TABLE
    if interrupted:
        print(f'rw-ros campaign: interrupted: {n} of {runs} runs in {where}; `--resume` '
              'runs the rest', file=sys.stderr)
        return INTERRUPTED
    print(f'wrote {where} ({n} runs, {failed} failed; rw-ros campaign report {out} '
          'summarises it)')
    return 0
