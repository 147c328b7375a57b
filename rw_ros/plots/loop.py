"""The closed loop's one figure: attitude error (log axis), body rates, wheel speeds, torques.

Fed by the columns of `rw-ros loop`'s CSV (doc/interface.md) by name, whatever they come from: the
offline loop's rows (`plot_loop`), a loop CSV read back, or a bag of a live run through
`rw_ros.interface.closed_loop.loop_columns`; `rw-ros loop --plot`, `rw-ros plot BAG_OR_CSV` and the
demo draw it. Uses matplotlib's object API (Figure with the Agg canvas), as `rw_ros.plots.plot`
does: no pyplot, no display. `loop_figure` returns the Figure so that tests can inspect its axes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from rw_ros.interface.closed_loop import (
    ERROR_COLUMN,
    MOTOR_TORQUE_COLUMN,
    RATE_COLUMNS,
    SPEED_COLUMN,
    TIME_COLUMN,
    column_wheels,
)

PANEL_LABELS = (
    'attitude error [deg]',
    'body rate [rad/s]',
    'wheel speed [rad/s]',
    'wheel motor torque [N·m]',
)
"""The y labels of the four panels, top to bottom."""

ERROR_FLOOR_DEG = 1e-6
"""Smallest error drawn on the log axis (an exact zero has no logarithm)."""


def by_name(columns: tuple[str, ...], rows: NDArray[np.float64]) -> dict[str, NDArray]:
    """Rows in `columns` order (as `run_loop` returns them) as column name -> values."""
    return {name: rows[:, i] for i, name in enumerate(columns)}


def loop_figure(col: Mapping[str, NDArray[np.float64]], title: str = '',
                settle_deg: float | None = 0.01) -> Figure:
    """The four panels against time from `rw-ros loop`'s columns (name -> values)."""
    wheels = column_wheels(col)
    t = col[TIME_COLUMN]
    fig = Figure(figsize=(10.0, 10.0), layout='constrained')
    axes = fig.subplots(4, 1, sharex=True)
    err = axes[0]
    err.semilogy(t, np.maximum(col[ERROR_COLUMN], ERROR_FLOOR_DEG), color='k', lw=1.0,
                 label='body to target')
    if settle_deg is not None:
        err.axhline(settle_deg, color='tab:red', ls='--', lw=0.8, label=f'{settle_deg:g}°')
    err.legend(loc='upper right')
    for axis, column in zip('xyz', RATE_COLUMNS, strict=True):
        axes[1].plot(t, col[column], lw=1.0, label=f'ω_{axis}')
    axes[1].legend(loc='upper right')
    for name in wheels:
        axes[2].plot(t, col[f'{name}_{SPEED_COLUMN}'], lw=1.0, label=name)
        axes[3].plot(t, col[f'{name}_{MOTOR_TORQUE_COLUMN}'], lw=0.8, label=name)
    for ax in axes[2:]:
        ax.legend(loc='upper right', ncols=max(1, len(wheels)))
    for ax, label in zip(axes, PANEL_LABELS, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, which='both', alpha=0.3)
    axes[-1].set_xlabel('time [s]')
    if title:
        fig.suptitle(title)
    return fig


def plot_loop(columns: tuple[str, ...], rows: NDArray[np.float64], png: str | Path,
              title: str = '') -> Path:
    """Draw the loop's figure into a PNG (folders created); return its path."""
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig = loop_figure(by_name(columns, rows), title)
    FigureCanvasAgg(fig).print_png(str(png))
    return png
