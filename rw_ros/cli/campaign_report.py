"""`rw-ros campaign report DIR` and `rw-ros campaign rerun DIR RUN_ID --out OUT`.

A helper of `rw_ros.cli.campaign` (its two sub-verbs), not a verb of its own.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from rw_ros.cli.common import error, progress_bar
from rw_ros.cli.loop import LOOP_SETTLE_DEG


def _table(out: Path) -> Any:
    """The campaign table of DIR (combined, and any parts of a campaign stopped short)."""
    from rw_ros.offline.campaign.table import read_rows
    from rw_ros.params.errors import ParamsFileError

    table = read_rows(out) if out.is_dir() else None
    if table is None:
        raise ParamsFileError(f'{str(out)!r} holds no campaign table (rw-ros campaign FILE '
                              '--out DIR writes one)')
    return table


def report(args: argparse.Namespace) -> int:
    """Print the summary of DIR's table and draw its figure (default DIR/report.png)."""
    from rw_ros.offline.campaign.summary import summarise
    from rw_ros.plots.monte_carlo import worst_line, write_report_figure

    if len(args.more) != 1:
        return error('campaign', 'usage: rw-ros campaign report DIR [--out PNG]')
    out = Path(args.more[0])
    table = _table(out).to_pydict()
    summary = summarise(table)
    for line in summary_lines(str(out), summary):
        print(line)
    for line in [worst_line(r) for r in summary.worst]:
        print(f'  {line}')
    png = write_report_figure(table, summary, args.out or out / 'report.png',
                              title=f'rw_ros campaign: {out.name}')
    print(f'wrote {png}')
    return 0


def summary_lines(name: str, summary: Any) -> list[str]:
    """The text summary: counts, percentiles of the key figures, their drivers."""
    def fmt(v: float) -> str:
        return 'never' if v == math.inf else f'{v:.4g}'

    lines = [f'campaign {name}: {summary.runs} runs, {len(summary.failed)} failed, '
             f'{summary.unsettled} of those that ran never settled']
    for figure, label in (('settle_time_s', 'settle time, s'),
                          ('final_error_deg', 'final error, deg')):
        pct = summary.percentiles[figure]
        lines.append(f'  {label}: ' + ', '.join(f'p{p:g} {fmt(v)}' for p, v in pct.items()))
        top = summary.drivers[figure][:3]
        lines.append('    most influential (Spearman |rho|): ' + (', '.join(
            f'{d.column} {d.rho:+.2f}' for d in top) if top else 'none (no variation)'))
    for run_id, text in summary.failed[:10]:
        lines.append(f'  failed run {run_id}: {text}')
    lines.append('  worst runs:')
    return lines


def rerun(args: argparse.Namespace) -> int:
    """Replay run RUN_ID of DIR into --out (a CSV or a new bag) as the campaign ran it."""
    import dataclasses

    import yaml

    from rw_ros.cli.loop import _is_bag
    from rw_ros.offline.campaign import table
    from rw_ros.offline.campaign.draws import as_recorded, dispersed_setup, draw_run
    from rw_ros.offline.campaign.spec import campaign_of
    from rw_ros.offline.loop import run_loop, write_csv
    from rw_ros.params.errors import ParamsFileError
    from rw_ros.params.input_files import read_text

    if len(args.more) != 2 or not args.more[1].isdigit() or args.out is None:
        return error('campaign', 'usage: rw-ros campaign rerun DIR RUN_ID --out OUT.csv|BAG_DIR')
    out_dir, run_id = Path(args.more[0]), int(args.more[1])
    kept_path = out_dir / table.SPEC
    if not kept_path.exists():  # a FIFO or a directory there: read_text refuses it
        return error('campaign', f'{str(out_dir)!r} holds no campaign ({table.SPEC} missing)')
    kept = yaml.safe_load(read_text(kept_path, 'kept campaign', ParamsFileError))
    spec = campaign_of(yaml.safe_load(kept['campaign']), str(kept_path), out_dir,
                       LOOP_SETTLE_DEG, params_file=out_dir / table.BASE_PARAMS)
    spec = dataclasses.replace(spec, duration_s=kept['duration'])
    draw = draw_run(spec, run_id)
    recorded = table.row_of(out_dir, run_id)
    if recorded is not None:  # the table's draws and noise seeds, checked against this draw
        try:
            draw = as_recorded(draw, recorded)
        except ValueError as exc:
            return error('campaign', f'rerun: run {run_id} of {str(out_dir)!r} cannot be '
                         f'replayed as it ran: {exc} (another version of rw_ros wrote it)')
    setup = dispersed_setup(spec, draw)
    bag = _is_bag(args.out)
    if bag and Path(args.out).exists():
        return error('campaign', f'--out {args.out!r} exists already: a bag is written into a '
                     'new directory (or pass --out FILE.csv)')
    bar = progress_bar(label=f'run {run_id}')
    try:
        if bag:
            from rw_ros.offline.loop_bag import write_loop_bag
            _, rows, count = write_loop_bag(setup, spec.duration_s, args.out, None, bar,
                                            events=draw.events)
        else:
            columns, rows = run_loop(setup, spec.duration_s, None, bar, events=draw.events)
            write_csv(columns, rows, args.out)
    finally:
        bar.close()
    what = f'{count} messages' if bag else f'{len(rows)} rows'
    print(f'wrote {args.out} (run {run_id} of {out_dir}: {what})', file=sys.stderr)
    return 0
