"""The seed paper's Fig. 4 from a ``rw-ros simulate`` CSV: speed, momentum, torques, imbalance.

Uses matplotlib's object API (``matplotlib.figure.Figure`` with the Agg canvas): no pyplot, no
global state, no display needed. `figure_from_columns` returns the Figure, so tests can inspect
its axes before anything is saved.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rw_ros.simulate import REQUIRED_COLUMNS

RAD_S_PER_RPM = 2.0 * math.pi / 60.0

Columns = Mapping[str, np.ndarray]
"""Column name -> 1-D float array, one entry per row."""

PANEL_LABELS = (
    'wheel speed [rad/s]',
    'angular momentum [N·m·s]',
    'reaction torque [N·m]',
    'imbalance force [N]',
    'imbalance torque [N·m]',
)
"""The y labels of the five panels, top to bottom; the shared x label is TIME_LABEL."""

TIME_LABEL = 'time [s]'


class PlotError(ValueError):
    """An input that cannot be plotted: unreadable, or missing the columns the figure needs."""


def read_csv_columns(path: str | Path) -> dict[str, np.ndarray]:
    """Read the numeric columns of a simulate CSV; refuse one without the required columns."""
    path = Path(path)
    try:
        with path.open(newline='', encoding='utf-8') as f:
            reader = csv.reader(f)
            header = next(reader, None)
            records = list(reader)
    except OSError as exc:
        raise PlotError(f'cannot read {str(path)!r}: {exc.strerror}') from None
    except UnicodeDecodeError:
        raise PlotError(f'{str(path)!r}: not a text CSV') from None
    if not header:
        raise PlotError(f'{str(path)!r}: empty file, expected a CSV written by rw-ros simulate')
    missing = [c for c in REQUIRED_COLUMNS if c not in header]
    if missing:
        raise PlotError(f'{str(path)!r}: lacks column(s) {", ".join(missing)}; expected a CSV '
                        'written by rw-ros simulate')
    if not records:
        raise PlotError(f'{str(path)!r}: no data rows')
    columns: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        try:
            columns[name] = np.array([float(r[i]) for r in records], dtype=np.float64)
        except (IndexError, ValueError):
            if name in REQUIRED_COLUMNS:
                raise PlotError(f'{str(path)!r}: column {name!r} holds a value that is not a '
                                'number') from None
    return columns


def spin_axis(columns: Columns) -> np.ndarray:
    """Unit spin axis in the body frame, from the largest momentum sample (z if all are zero)."""
    h = np.column_stack([columns[f'momentum_{a}'] for a in 'xyz'])
    norms = np.linalg.norm(h, axis=1)
    k = int(np.argmax(norms))
    if norms[k] == 0.0:
        return np.array([0.0, 0.0, 1.0])
    axis = h[k] / norms[k]
    # Sign so that the speed and the momentum along the axis agree.
    speed = columns['speed'][k]
    return -axis if speed < 0.0 else axis


def _along(columns: Columns, prefix: str, axis: np.ndarray) -> np.ndarray:
    """Component of a vector column group along `axis`."""
    return sum(columns[f'{prefix}_{a}'] * axis[i] for i, a in enumerate('xyz'))


def figure_from_columns(columns: Columns, title: str = '') -> Figure:
    """Build the Fig. 4 layout: five stacked panels against a shared time axis."""
    t_s = columns['time']
    axis = spin_axis(columns)
    axis_text = '[' + ', '.join(f'{c:.3g}' for c in axis) + ']'
    fig = Figure(figsize=(8.0, 11.0), dpi=100, layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplots(5, 1, sharex=True)
    ax_w, ax_h, ax_t, ax_f, ax_d = axes

    ax_w.plot(t_s, columns['speed'], color='C0')
    ax_w.set_title('Wheel speed')
    rpm = ax_w.secondary_yaxis('right', functions=(lambda w: w / RAD_S_PER_RPM,
                                                   lambda n: n * RAD_S_PER_RPM))
    rpm.set_ylabel('[rpm]')

    ax_h.plot(t_s, _along(columns, 'momentum', axis), color='C1')
    ax_h.set_title(f'Angular momentum along the spin axis {axis_text}')

    ax_t.plot(t_s[1:], _along(columns, 'reaction_torque', axis)[1:], color='C2')
    ax_t.set_title('Reaction torque on the spacecraft along the spin axis '
                   '(average over each sample interval)')

    for ax, prefix, what in ((ax_f, 'imbalance_force', 'Static-imbalance force'),
                             (ax_d, 'imbalance_torque', 'Dynamic-imbalance torque (incl. r × F)')):
        vectors = [columns[f'{prefix}_{a}'] for a in 'xyz']
        for i, a in enumerate('xyz'):
            if i < 2 or np.any(vectors[i] != 0.0):  # z stays zero for a wheel along z
                ax.plot(t_s, vectors[i], color=f'C{3 + i}', linewidth=0.5, alpha=0.6, label=a)
        ax.plot(t_s, np.sqrt(sum(v * v for v in vectors)), color='k', linewidth=1.2,
                label='magnitude')
        ax.set_title(f'{what}, body-frame components (instantaneous)')
        ax.legend(loc='upper right', ncols=4, fontsize='small')

    for ax, label in zip(axes, PANEL_LABELS, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.4)
    ax_d.set_xlabel(TIME_LABEL)
    ax_d.set_xlim(float(t_s[0]), float(t_s[-1]) if t_s[-1] > t_s[0] else float(t_s[0]) + 1.0)
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig: Figure, path: str | Path) -> Path:
    """Write a Figure as PNG (parent folders created) and return the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, format='png')
    return path


def plot_csv(csv_path: str | Path, png_path: str | Path, title: str | None = None) -> Path:
    """Draw the Fig. 4 layout of a simulate CSV into a PNG and return its path."""
    columns = read_csv_columns(csv_path)
    fig = figure_from_columns(columns, Path(csv_path).name if title is None else title)
    return save_figure(fig, png_path)
