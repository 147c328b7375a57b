"""The closed loop's figure from a `rw-ros loop` CSV: error, body rates, wheel speeds, torques.

matplotlib's object API with the Agg canvas (no pyplot, no display), as rw_ros/plot.py does. The
CSV is the one `rw-ros loop` writes, or the demo's record of the live nodes in the same columns.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

PANEL_LABELS = ('attitude error [deg]', 'body rate [rad/s]', 'wheel speed [rad/s]',
                'wheel motor torque [N·m]')
"""The y labels of the four panels, top to bottom."""

ERROR_FLOOR_DEG = 1e-6
"""Errors below this are drawn at it, so that a log axis can show a zero."""


def read_columns(path: str | Path) -> dict[str, np.ndarray]:
    """Column name -> float array of a CSV with a header row."""
    with Path(path).open(newline='', encoding='utf-8') as f:
        reader = csv.reader(f)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader], dtype=np.float64)
    rows = rows.reshape(-1, len(header))
    return {name: rows[:, i] for i, name in enumerate(header)}


def wheel_names(columns: dict[str, np.ndarray]) -> list[str]:
    """The wheels of a loop CSV, in column order (`rw1` of `rw1_speed`)."""
    return [name[:-len('_speed')] for name in columns if name.endswith('_speed')]


def loop_figure(columns: dict[str, np.ndarray], title: str = '') -> Figure:
    """The four-panel figure of one closed-loop run (time in s on the shared x axis)."""
    t = columns['time']
    fig = Figure(figsize=(9.0, 10.0), layout='constrained')
    axes = fig.subplots(4, 1, sharex=True)
    axes[0].semilogy(t, np.maximum(columns['error_deg'], ERROR_FLOOR_DEG), color='k')
    for axis in 'xyz':
        axes[1].plot(t, columns[f'rate_{axis}'], label=f'ω_{axis}')
    for name in wheel_names(columns):
        axes[2].plot(t, columns[f'{name}_speed'], label=name)
        axes[3].plot(t, columns[f'{name}_motor_torque'], label=name, linewidth=0.8)
    for ax, label in zip(axes, PANEL_LABELS, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, which='both', alpha=0.3)
        if ax is not axes[0]:
            ax.legend(loc='upper right', fontsize='small')
    axes[-1].set_xlabel('time [s]')
    if title:
        fig.suptitle(title)
    return fig


def plot_loop_csv(csv_path: str | Path, png_path: str | Path, title: str = '') -> Path:
    """Draw the figure of a loop CSV into a PNG; its path."""
    fig = loop_figure(read_columns(csv_path), title or Path(csv_path).name)
    png = Path(png_path)
    png.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig).print_png(str(png))
    return png
