"""One campaign run, in the process that runs it: `rw-ros loop`'s core, then its figures of merit.

`run_one(spec, run_id)` draws run `run_id`'s values, runs the dispersed closed loop (`ClosedLoop`,
as `rw-ros loop` does, with the wheels' failures as `WheelEvent`s) and returns the table's row:
run id, seed, every drawn value, then the figures (FIGURES, and per wheel WHEEL_FIGURES). A run
that raises returns its row with `failed` true, its error text, and NaN figures: a failed run is
recorded, and the campaign goes on.
"""

from __future__ import annotations

import math
import time
import traceback
from typing import Any

import numpy as np

from rw_ros.interface.closed_loop import (
    ERROR_COLUMN,
    MOTOR_TORQUE_COLUMN,
    SPEED_COLUMN,
    column_name,
    wheel_column,
)
from rw_ros.offline.campaign.draws import RunDraw, dispersed_setup, draw_run
from rw_ros.offline.campaign.spec import CampaignSpec
from rw_ros.offline.loop import ClosedLoop, settle_time_s

FIGURES = ('settled', 'settle_time_s', 'final_error_deg', 'peak_error_deg', 'saturated_s',
           'momentum_envelope_nms', 'energy_j')
"""The run's figures: whether the error stays below the campaign's threshold to the end, from
when (s; inf: never), the error at the end and the largest (deg), how long any wheel had a drive
limit in force (s), the largest |Σ h| of the wheels (N·m·s, body frame), the electrical energy
all wheels drew from the bus (J, ∫ Σ bus power dt)."""
WHEEL_FIGURES = ('peak_speed_rad_s', 'peak_torque_nm', 'saturated_s')
"""Per wheel, after `<wheel>.`: its largest |speed| (rad/s), |motor torque| (N·m), and how long
a drive limit of its was in force (s)."""
STATUS = ('failed', 'error')
"""Whether the run raised, and its error text ('' if not)."""


def figure_columns(spec: CampaignSpec) -> list[str]:
    """The figures' columns of a campaign's table, in order."""
    wheels = [f'{column_name(ns)}.{f}' for ns in spec.setup.wheels for f in WHEEL_FIGURES]
    return [*FIGURES, *wheels]


def run_one(spec: CampaignSpec, run_id: int) -> dict[str, Any]:
    """Draw and run one campaign run; its table row (a failed run's with its error text)."""
    row: dict[str, Any] = {'run_id': run_id, 'seed': spec.seed}
    try:
        draw = draw_run(spec, run_id)
        row.update(draw.values)
        figures = run_figures(spec, draw)
        error = ''
    except Exception as exc:  # any failure of one run is that run's, recorded in its row
        figures = dict.fromkeys(figure_columns(spec), math.nan)
        figures['settled'] = False
        last = traceback.extract_tb(exc.__traceback__)[-1:]
        where = f' ({last[0].filename.rsplit("/", 1)[-1]}:{last[0].lineno})' if last else ''
        error = f'{type(exc).__name__}: {exc}{where}'
    row.update(figures)
    row.update({'failed': bool(error), 'error': error})
    return row


def timed_run(spec: CampaignSpec, run_id: int) -> tuple[dict[str, Any], float]:
    """`run_one` and the wall seconds it took where it ran (the engine's overhead is the rest)."""
    start = time.perf_counter()
    row = run_one(spec, run_id)
    return row, time.perf_counter() - start


class _Tally:
    """Per wheel cycle: the wheels' limits, momentum and bus power, summed as the run goes."""

    def __init__(self, n_wheels: int, period_s: float) -> None:
        self.period_s = period_s
        self.saturated_s = np.zeros(n_wheels)
        self.any_saturated_s = 0.0
        self.momentum_nms = 0.0
        self.energy_j = 0.0

    def __call__(self, stamp_ns: int, what: str, value: Any) -> None:
        if what != 'wheels' or stamp_ns == 0:  # the initial state is not an interval
            return
        limited = [bool(out.limits) for out in value]
        self.saturated_s += np.array(limited) * self.period_s
        self.any_saturated_s += self.period_s if any(limited) else 0.0
        h = sum(out.momentum_body for out in value)
        self.momentum_nms = max(self.momentum_nms, float(np.linalg.norm(h)))
        self.energy_j += sum(out.bus_power_w for out in value) * self.period_s


def run_figures(spec: CampaignSpec, draw: RunDraw) -> dict[str, Any]:
    """Run the dispersed loop of `draw` for the campaign's duration; its figures."""
    loop = ClosedLoop(dispersed_setup(spec, draw), events=draw.events)
    first = next(iter(loop.setup.wheels.values()))
    tally = _Tally(len(loop.names), 1.0 / first.publish_rate)
    rows = np.array(list(loop.run(spec.duration_s, record=tally)), dtype=np.float64)
    columns = loop.columns
    error = rows[:, columns.index(ERROR_COLUMN)]
    settle = settle_time_s(rows[:, 0], error, spec.settle_threshold_deg)
    figures: dict[str, Any] = {
        'settled': bool(math.isfinite(settle)), 'settle_time_s': settle,
        'final_error_deg': float(error[-1]), 'peak_error_deg': float(error.max()),
        'saturated_s': tally.any_saturated_s, 'momentum_envelope_nms': tally.momentum_nms,
        'energy_j': tally.energy_j}
    for i, ns in enumerate(loop.names):
        name = column_name(ns)
        figures[f'{name}.peak_speed_rad_s'] = float(
            np.abs(rows[:, columns.index(wheel_column(ns, SPEED_COLUMN))]).max())
        figures[f'{name}.peak_torque_nm'] = float(
            np.abs(rows[:, columns.index(wheel_column(ns, MOTOR_TORQUE_COLUMN))]).max())
        figures[f'{name}.saturated_s'] = float(tally.saturated_s[i])
    return figures


def template_row(spec: CampaignSpec) -> dict[str, Any]:
    """A row with every column of the campaign's table, in order, each of its type."""
    figures: dict[str, Any] = dict.fromkeys(figure_columns(spec), math.nan)
    figures['settled'] = False
    return {'run_id': 0, 'seed': spec.seed, **draw_run(spec, 0).values, **figures,
            'failed': False, 'error': ''}
