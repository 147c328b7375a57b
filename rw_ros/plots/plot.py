"""Plots of a wheel run from a CSV or a bag: Fig. 4 of the seed paper, the closed loop, spectra.

A CSV of ``rw-ros simulate`` and a bag (``rw-ros record``, ``ros2 bag record``, ``rw-ros
simulate --out DIR``) give the same columns (`rw_ros.interface.telemetry.wheel_columns`), so they
draw the same figures; so do a CSV of ``rw-ros loop`` and a bag holding ``imu``
(`rw_ros.interface.closed_loop.loop_columns`) for the closed loop
(`rw_ros.plots.loop.loop_figure`).
Uses matplotlib's object API (``matplotlib.figure.Figure`` with the Agg canvas): no pyplot, no
global state, no display needed. `figure_from_columns` returns the Figure, so tests can inspect its
axes before anything is saved.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rw_ros.files.bags import BagError, open_bag
from rw_ros.files.paths import is_bag
from rw_ros.interface.closed_loop import BODY_COLUMNS, ERROR_COLUMN, current_name, loop_columns
from rw_ros.interface.telemetry import REQUIRED_COLUMNS, TelemetryError, wheel_columns
from rw_ros.params.input_files import read_text
from rw_ros.plots.loop import loop_figure
from rw_ros.plots.spectrum import amplitude_spectrum, is_sweep, waterfall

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

TEMPERATURE_LABEL = 'bearing temperature [°C]'
"""The y label of the sixth panel, drawn when the temperature changes (thermal.enable)."""

TIME_LABEL = 'time [s]'

FIGURE_COLUMNS = ('speed', *(f'{p}_{a}' for p in ('momentum', 'reaction_torque', 'imbalance_force',
                                                  'imbalance_torque') for a in 'xyz'))
"""The columns the Fig. 4 layout draws (besides time)."""
SPECTRUM_COLUMNS = tuple(f'wrench_{p}_{a}' for p in ('force', 'torque') for a in 'xyz')
"""What the spectrum figure needs besides FIGURE_COLUMNS."""


class PlotError(ValueError):
    """An input that cannot be plotted: unreadable, or missing the columns the figure needs."""


LOOP_REQUIRED = BODY_COLUMNS[:BODY_COLUMNS.index(ERROR_COLUMN) + 1]
"""The columns that mark a CSV of `rw-ros loop` (besides its per-wheel ones)."""


def read_csv_columns(path: str | Path,
                     required: tuple[str, ...] = REQUIRED_COLUMNS) -> dict[str, np.ndarray]:
    """Read the numeric columns of a simulate CSV (or with `required`, a loop CSV); refuse one
    without the required columns."""
    path = Path(path)
    header, records = _read_csv(path)
    missing = [c for c in required if c not in header]
    if missing:
        raise PlotError(f'{str(path)!r}: lacks column(s) {", ".join(missing)}; expected a CSV '
                        'written by rw-ros simulate or rw-ros loop')
    if not records:
        raise PlotError(f'{str(path)!r}: no data rows')
    columns: dict[str, np.ndarray] = {}
    for i, name in enumerate(header):
        try:
            columns[name] = np.array([float(r[i]) for r in records], dtype=np.float64)
        except (IndexError, ValueError):
            if name in required:
                raise PlotError(f'{str(path)!r}: column {name!r} holds a value that is not a '
                                'number') from None
    return columns


def _read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    """(header, records) of a CSV; PlotError if it cannot be read or is empty."""
    reader = csv.reader(io.StringIO(read_text(path, 'CSV', PlotError), newline=''))
    header = next(reader, None)
    records = list(reader)
    if not header:
        raise PlotError(f'{str(path)!r}: empty file, expected a CSV written by rw-ros simulate '
                        'or rw-ros loop')
    return header, records


def is_loop_csv(path: str | Path) -> bool:
    """Whether a CSV's header has `rw-ros loop`'s columns (an unreadable file: False)."""
    try:
        header, _ = _read_csv(Path(path))
    except PlotError:
        return False
    return all(c in header for c in LOOP_REQUIRED)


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


def _sent(t_s: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows where a column has a value: a topic the wheel sent below publish_rate
    (telemetry.*_rate) is NaN between its messages, and a line through NaNs draws nothing."""
    keep = np.isfinite(values)
    return (t_s, values) if keep.all() else (t_s[keep], values[keep])


def figure_from_columns(columns: Columns, title: str = '') -> Figure:
    """Build the Fig. 4 layout: five stacked panels against a shared time axis, and the bearing
    temperature (°C) below them when it changes over the run (thermal drag on)."""
    t_s = columns['time']
    axis = spin_axis(columns)
    axis_text = '[' + ', '.join(f'{c:.3g}' for c in axis) + ']'
    temperature = columns.get('temperature')
    thermal = temperature is not None and bool(np.nanmax(temperature) > np.nanmin(temperature))
    fig = Figure(figsize=(8.0, 13.0 if thermal else 11.0), dpi=100, layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplots(6 if thermal else 5, 1, sharex=True)
    ax_w, ax_h, ax_t, ax_f, ax_d = axes[:5]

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
                ax.plot(*_sent(t_s, vectors[i]), color=f'C{3 + i}', linewidth=0.5, alpha=0.6,
                        label=a)
        ax.plot(*_sent(t_s, np.sqrt(sum(v * v for v in vectors))), color='k', linewidth=1.2,
                label='magnitude')
        ax.set_title(f'{what}, body-frame components (instantaneous)')
        ax.legend(loc='upper right', ncols=4, fontsize='small')

    if thermal:
        axes[5].plot(*_sent(t_s, temperature), color='C6')
        axes[5].set_title('Bearing temperature (thermal drag: the viscous drag falls as it warms)')
    labels = (*PANEL_LABELS, TEMPERATURE_LABEL) if thermal else PANEL_LABELS
    for ax, label in zip(axes, labels, strict=True):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.4)
    axes[-1].set_xlabel(TIME_LABEL)
    axes[-1].set_xlim(float(t_s[0]), float(t_s[-1]) if t_s[-1] > t_s[0] else float(t_s[0]) + 1.0)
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


def wheel_label(namespace: str) -> str:
    """File-name part of a wheel namespace ('/rw1' -> 'rw1', '' or '/' -> 'wheel')."""
    return namespace.strip('/').replace('/', '_') or 'wheel'


def _sibling(png: Path, part: str) -> Path:
    return png.with_name(f'{png.stem}_{part}{png.suffix or ".png"}')


def plot_input(source: str | Path, png_path: str | Path, title: str | None = None,
               wheel: str | None = None, spectrum: bool = False) -> list[Path]:
    """Draw every figure of a CSV or bag; return the PNGs written (all figures built first).

    A bag gives a Fig. 4 per wheel (``png_path`` itself for one wheel, else ``<stem>_<wheel>``),
    the closed loop when it holds ``imu`` (``<stem>_loop``), and with ``spectrum`` a spectrum
    figure per wheel (``<stem>[_<wheel>]_spectrum``); a CSV of ``rw-ros loop`` (known by its
    columns) the closed loop, the same figure. Raises PlotError with one line.
    """
    source, png = Path(source), Path(png_path)
    name = source.name if title is None else title
    figures: list[tuple[Figure, Path]] = []
    if is_bag(source):
        try:
            bag = open_bag(source)
        except BagError as exc:
            raise PlotError(str(exc)) from None
        wheels = bag.wheels()
        if not wheels:
            raise PlotError(f'{str(source)!r}: no wheel topics in the bag (expected '
                            '<ns>/joint_states and <ns>/momentum or <ns>/status)')
        if wheel is not None:
            wanted = '' if wheel.rstrip('/') == '' else '/' + wheel.strip('/')
            if wanted not in wheels:
                raise PlotError(f'{str(source)!r}: no wheel {wheel!r} in the bag (wheels: '
                                f'{", ".join(w or "/" for w in wheels)})')
            wheels = [wanted]
        for ns in wheels:
            try:
                columns = wheel_columns(bag.messages, ns,
                                        FIGURE_COLUMNS + SPECTRUM_COLUMNS * spectrum)
            except (BagError, TelemetryError) as exc:
                raise PlotError(f'{str(source)!r}: {exc}') from None
            label = wheel_label(ns)
            out = png if len(wheels) == 1 else _sibling(png, label)
            figures.append((figure_from_columns(columns, f'{name}: {ns or "/"}'), out))
            if spectrum:
                figures.append((spectrum_figure(columns, f'{name}: {ns or "/"}'),
                                _sibling(out, 'spectrum')))
        if bag.has_closed_loop() and wheel is None:
            try:
                columns = loop_columns(bag.messages)
            except (BagError, TelemetryError) as exc:
                raise PlotError(f'{str(source)!r}: {exc}') from None
            figures.append((loop_figure(columns, f'{name}: closed loop'), _sibling(png, 'loop')))
    elif is_loop_csv(source):
        columns = {current_name(c): v for c, v in read_csv_columns(source, LOOP_REQUIRED).items()}
        figures.append((loop_figure(columns, f'{name}: closed loop'), png))
    else:
        columns = read_csv_columns(source)
        figures.append((figure_from_columns(columns, name), png))
        if spectrum:
            figures.append((spectrum_figure(columns, name), _sibling(png, 'spectrum')))
    return [save_figure(fig, path) for fig, path in figures]


# ---------------------------------------------------------------------------------- spectra
SPECTRUM_SIGNALS = (
    ('imbalance_force', 'Static-imbalance force (instantaneous)', 'N'),
    ('imbalance_torque', 'Dynamic-imbalance torque incl. r × F (instantaneous)', 'N·m'),
    ('wrench_force', 'Wrench force on the spacecraft (period average)', 'N'),
    ('wrench_torque', 'Wrench torque on the spacecraft (period average)', 'N·m'),
)
"""(column prefix, title, unit) of the spectrum panels, top to bottom."""


def sample_rate_hz(columns: Columns) -> float:
    """Sample rate of the rows from the median time step, Hz."""
    dt = np.diff(columns['time'])
    if dt.size == 0 or not np.median(dt) > 0.0:
        raise PlotError('a spectrum needs at least two rows at increasing times')
    return float(1.0 / np.median(dt))


def spectrum_figure(columns: Columns, title: str = '') -> Figure:
    """Welch amplitude spectra of imbalance and wrench (x, y, z); a waterfall for a sweep."""
    fs = sample_rate_hz(columns)
    speed = columns['speed']
    if len(speed) < 16:
        raise PlotError(f'{len(speed)} rows: a spectrum needs at least 16')
    present = [s for s in SPECTRUM_SIGNALS if all(
        np.all(np.isfinite(columns.get(f'{s[0]}_{a}', [math.nan]))) for a in 'xyz')]
    sweep = is_sweep(speed) and any(p[0] == 'wrench_torque' for p in present)
    if not present:
        raise PlotError('no imbalance or wrench values at every row: nothing for a spectrum')
    fig = Figure(figsize=(9.0, 3.0 * (len(present) + sweep) + 1.0), dpi=100,
                 layout='constrained')
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(present) + sweep, 1))
    f_rot = float(np.mean(np.abs(speed))) / (2.0 * math.pi)
    described = ''
    for ax, (prefix, what, unit) in zip(axes, present, strict=False):
        data = np.vstack([columns[f'{prefix}_{a}'] for a in 'xyz'])
        spec = amplitude_spectrum(data, fs)
        described = spec.describe()
        for i, a in enumerate('xyz'):
            if np.any(spec.amplitude[i] > 0.0):
                ax.semilogy(spec.freq_hz, spec.amplitude[i], color=f'C{3 + i}', linewidth=0.8,
                            label=a)
        if not sweep and f_rot > 0.0:
            ax.axvline(f_rot, color='k', linestyle=':', linewidth=0.8,
                       label=f'rotation {f_rot:.3g} Hz')
        ax.set_title(what)
        ax.set_ylabel(f'amplitude [{unit}]')
        ax.set_xlabel('frequency [Hz]')
        ax.grid(True, which='both', alpha=0.3)
        if ax.lines:
            ax.legend(loc='upper right', fontsize='small', ncols=4)
    if sweep:
        _waterfall_panel(axes[-1], columns, fs)
    fig.suptitle(f'{title}\n{described}' if title else described, fontsize='medium')
    return fig


def _waterfall_panel(ax: object, columns: Columns, fs: float) -> None:
    """Waterfall of the wrench torque (x, y, z root-sum-squared) against wheel speed."""
    data = np.vstack([columns[f'wrench_torque_{a}'] for a in 'xyz'])
    wf = waterfall(data, columns['speed'], fs)
    rpm = np.abs(wf.speed_rad_s) / RAD_S_PER_RPM
    order = np.argsort(rpm)
    level = 20.0 * np.log10(np.maximum(wf.amplitude[order], 1e-30))
    top = float(np.max(level))
    mesh = ax.pcolormesh(wf.freq_hz, rpm[order], level, shading='nearest', cmap='viridis',
                         vmin=top - 120.0, vmax=top)
    ax.figure.colorbar(mesh, ax=ax, label='amplitude [dB re 1 N·m]')
    ax.set_title(f'Waterfall, wrench torque: {wf.describe()}', fontsize='medium')
    ax.set_xlabel('frequency [Hz]')
    ax.set_ylabel('wheel speed [rpm]')
