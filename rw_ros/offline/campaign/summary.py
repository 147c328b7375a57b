"""What a design review asks of a campaign's table: percentiles, the value that drives a figure,
the worst runs (`rw-ros campaign report`).

Percentiles are of the runs that ran (failed runs are listed apart); a run that never settled
counts with an infinite settle time, so it moves the upper percentiles as it should. They are
sample values (numpy's `inverted_cdf`: the smallest run whose share at or below it reaches the
percentile), never interpolated, so p99.7 of 200 runs is the worst run, not a number between.

The most influential dispersed value of a figure is the drawn column with the largest Spearman
rank correlation |ρ| with it over the runs that ran: rank based, so a monotonic effect counts
whatever its shape, and a never-settled run (inf) ranks last instead of breaking a mean. A
failure's time becomes a 0/1 column `<label>.happened` for this (no failure: NaN time).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.stats import spearmanr

from rw_ros.offline.campaign.draws import NOISE_SEED
from rw_ros.offline.campaign.figures import FIGURES, STATUS, WHEEL_FIGURES

PERCENTILES = (50.0, 95.0, 99.7)
KEY_FIGURES = ('settle_time_s', 'final_error_deg')
"""The figures a review reads first: their percentiles, histograms and drivers."""


@dataclass(frozen=True)
class Driver:
    """A drawn column and its Spearman rank correlation with a figure."""

    column: str
    rho: float


def drawn_columns(columns: list[str]) -> list[str]:
    """The columns of drawn values in a campaign table (neither ids, figures nor status)."""
    return [c for c in columns if c not in ('run_id', 'seed', *FIGURES, *STATUS)
            and not (c.count('.') == 1 and c.split('.')[1] in WHEEL_FIGURES)]


def numeric_draws(table: dict[str, list[Any]]) -> dict[str, NDArray[np.float64]]:
    """The drawn values as float columns: numbers as they are, a failure's time as happened;
    not the noise seeds (a seed is no quantity: its rank says nothing of its effect)."""
    out: dict[str, NDArray[np.float64]] = {}
    for c in drawn_columns(list(table)):
        values = table[c]
        if c.endswith(f'.{NOISE_SEED}'):
            continue
        if c.endswith('.time_s'):
            times = np.array(values, dtype=float)
            out[f'{c.removesuffix(".time_s")}.happened'] = np.isfinite(times).astype(float)
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            out[c] = np.array(values, dtype=float)
    return out


def percentiles(values: NDArray[np.float64]) -> dict[float, float]:
    """PERCENTILES of the values, each a sample value (inf stays inf); NaN if there is none."""
    values = values[~np.isnan(values)]
    if len(values) == 0:
        return dict.fromkeys(PERCENTILES, math.nan)
    found = np.percentile(values, PERCENTILES, method='inverted_cdf')
    return {p: float(v) for p, v in zip(PERCENTILES, found, strict=True)}


def drivers(figure: NDArray[np.float64], draws: dict[str, NDArray[np.float64]]
            ) -> list[Driver]:
    """The drawn columns by |Spearman ρ| with the figure, largest first (constant ones left
    out; runs with a NaN in either left out of that pair)."""
    found = []
    for name, x in draws.items():
        keep = ~np.isnan(x) & ~np.isnan(figure)
        if keep.sum() < 3 or np.ptp(x[keep]) == 0.0 or len(set(figure[keep])) < 2:
            continue
        rho = float(spearmanr(x[keep], figure[keep]).statistic)
        if math.isfinite(rho):
            found.append(Driver(name, rho))
    return sorted(found, key=lambda d: -abs(d.rho))


@dataclass(frozen=True)
class Summary:
    """A campaign table summarised: counts, percentiles and drivers of KEY_FIGURES, worst runs."""

    runs: int
    failed: list[tuple[int, str]]  # (run id, error text)
    unsettled: int
    percentiles: dict[str, dict[float, float]]
    drivers: dict[str, list[Driver]]
    worst: list[dict[str, Any]]  # the rows of the worst runs, worst first


def summarise(table: dict[str, list[Any]], worst: int = 5) -> Summary:
    """Summarise a campaign table (column -> values, as `pyarrow.Table.to_pydict` gives)."""
    failed_flags = np.array(table['failed'], dtype=bool)
    ran = ~failed_flags
    draws = {k: v[ran] for k, v in numeric_draws(table).items()}
    pct, drv = {}, {}
    for f in KEY_FIGURES:
        values = np.array(table[f], dtype=float)[ran]
        pct[f] = percentiles(values)
        drv[f] = drivers(values, draws)
    rows = [dict(zip(table, values, strict=True)) for values in zip(*table.values(),
                                                                    strict=True)]
    ok = [r for r in rows if not r['failed']]
    # worst first: the runs that never settled (largest final error first), then the settled
    # ones by settle time, latest first
    ok.sort(key=lambda r: (r['settled'], -r['settle_time_s'] if r['settled']
                           else -r['final_error_deg']))
    failed = [(r['run_id'], r['error']) for r in rows if r['failed']]
    return Summary(len(rows), failed, sum(not r['settled'] for r in ok), pct, drv, ok[:worst])
