"""The summary figure of a Monte Carlo campaign (`rw-ros campaign report DIR`).

Histograms of settle time and final error; each scattered against its most influential
dispersed value (`rw_ros.offline.campaign.summary`); the worst runs listed. matplotlib's object
API with the Agg canvas, as `rw_ros.plots.plot` does.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rw_ros.offline.campaign.summary import KEY_FIGURES, Summary, numeric_draws

_LABELS = {'settle_time_s': 'settle time [s]', 'final_error_deg': 'final error [deg]'}


def campaign_report_figure(table: dict[str, list[Any]], summary: Summary,
                           title: str = '') -> Figure:
    """Two histograms, two scatters against each figure's driver, and the worst runs."""
    fig = Figure(figsize=(11.0, 9.0), layout='constrained')
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(3, 2, height_ratios=(1.0, 1.0, 0.6))
    ran = ~np.array(table['failed'], dtype=bool)
    draws = numeric_draws(table)
    for col, figure in enumerate(KEY_FIGURES):
        values = np.array(table[figure], dtype=float)[ran]
        finite = values[np.isfinite(values)]
        hist = fig.add_subplot(grid[0, col])
        if len(finite):
            hist.hist(finite, bins=min(30, max(5, len(finite) // 3)), color='tab:blue')
        never = len(values) - len(finite)
        hist.set_xlabel(_LABELS[figure])
        hist.set_ylabel('runs')
        hist.set_title(f'{len(finite)} runs with a finite value'
                       + (f', {never} never settled' if never else ''), fontsize=9)
        for p, v in summary.percentiles[figure].items():
            if math.isfinite(v):
                hist.axvline(v, color='k', ls=':', lw=0.8)
                hist.annotate(f'p{p:g}', (v, 1.0), xycoords=('data', 'axes fraction'),
                              fontsize=7, rotation=90, va='top', ha='right')
        scatter = fig.add_subplot(grid[1, col])
        drivers = summary.drivers[figure]
        if drivers:
            top = drivers[0]
            x = draws[top.column][ran]
            shown = np.isfinite(values)
            scatter.scatter(x[shown], values[shown], s=10, color='tab:orange')
            scatter.set_xlabel(f'{top.column} (Spearman ρ = {top.rho:+.2f})')
        else:
            scatter.text(0.5, 0.5, 'no driver: the figure or the drawn values do not vary',
                         ha='center',
                         transform=scatter.transAxes)
        scatter.set_ylabel(_LABELS[figure])
        for ax in (hist, scatter):
            ax.grid(True, alpha=0.4)
    text = fig.add_subplot(grid[2, :])
    text.axis('off')
    text.text(0.0, 1.0, '\n'.join(['worst runs:', *(worst_line(r) for r in summary.worst)]),
              family='monospace', fontsize=8, va='top', transform=text.transAxes)
    if title:
        fig.suptitle(title)
    return fig


def worst_line(row: dict[str, Any]) -> str:
    """One line of a worst run: id, settle time, final and peak error, saturation."""
    settle = f'{row["settle_time_s"]:.2f} s' if row['settled'] else 'never'
    return (f'run {row["run_id"]:>5}: settled {settle:>10}, final error '
            f'{row["final_error_deg"]:.3g} deg, peak {row["peak_error_deg"]:.3g} deg, '
            f'saturated {row["saturated_s"]:.1f} s')


def write_report_figure(table: dict[str, list[Any]], summary: Summary, path: str | Path,
                        title: str = '') -> Path:
    """Draw the summary figure to a PNG; its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    campaign_report_figure(table, summary, title).savefig(path, dpi=100)
    return path
