"""Tests of rw_ros.plot: the Fig. 4 panels, their labels and data, and a real PNG file."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import numpy as np
import pytest

from rw_ros.model import config_from_flat
from rw_ros.plot import (
    PANEL_LABELS,
    TIME_LABEL,
    PlotError,
    figure_from_columns,
    plot_csv,
    read_csv_columns,
    spin_axis,
)
from rw_ros.simulate import REQUIRED_COLUMNS, Profile, simulate, write_csv

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
README_IMAGE = 'test/data/seed_2015_fig4.png'


@pytest.fixture(scope='module')
def run_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short proposed-model run with imbalance and a reversal, about a tilted axis."""
    config = config_from_flat({
        'model': 'proposed', 'wheel.inertia': 0.031, 'friction.coulomb': 0.002,
        'imbalance.static': 15e-6, 'imbalance.dynamic': 4e-6, 'wheel.axis': [0.0, 0.6, 0.8],
    })
    profile = Profile('torque', (0.0, 1.0), (0.05, -0.05))
    path = tmp_path_factory.mktemp('plot') / 'run.csv'
    write_csv(simulate(config, profile, 3.0), path)
    return path


def test_figure_has_the_five_fig4_panels_sharing_time(run_csv: Path) -> None:
    columns = read_csv_columns(run_csv)
    fig = figure_from_columns(columns)
    axes = fig.axes
    assert [ax.get_ylabel() for ax in axes] == list(PANEL_LABELS)
    assert axes[-1].get_xlabel() == TIME_LABEL
    for ax in axes:
        assert ax.get_title(), 'every panel has a title'
        assert ax.get_shared_x_axes().joined(ax, axes[0])
        assert re.search(r'\[.+\]', ax.get_ylabel()), 'unit in brackets'
    for label in PANEL_LABELS:
        assert re.search(r'\[(rad/s|N·m·s|N·m|N)\]$', label)


def test_panels_plot_the_runs_data(run_csv: Path) -> None:
    columns = read_csv_columns(run_csv)
    ax_w, ax_h, ax_t, ax_f, ax_d = figure_from_columns(columns).axes
    t = columns['time']
    x, y = ax_w.lines[0].get_data()
    np.testing.assert_array_equal(x, t)
    np.testing.assert_array_equal(y, columns['speed'])
    axis = np.array([0.0, 0.6, 0.8])
    h_along = sum(columns[f'momentum_{a}'] * axis[i] for i, a in enumerate('xyz'))
    np.testing.assert_allclose(ax_h.lines[0].get_ydata(), h_along, rtol=1e-12, atol=1e-15)
    # Reaction torque from row 1 on (row 0 has no interval); −τ along the axis while spinning up.
    tau = ax_t.lines[0].get_ydata()
    assert len(tau) == len(t) - 1
    np.testing.assert_allclose(tau[:90], -(0.05 - 0.002), rtol=1e-9)
    # Imbalance: the magnitude line is U ω² (wheel at the origin).
    for ax, u in ((ax_f, 15e-6), (ax_d, 4e-6)):
        magnitude = [ln for ln in ax.lines if ln.get_label() == 'magnitude'][0]
        np.testing.assert_allclose(magnitude.get_ydata(), u * columns['speed'] ** 2, rtol=1e-9,
                                   atol=1e-18)


def test_speed_panel_has_an_rpm_axis(run_csv: Path) -> None:
    ax_w = figure_from_columns(read_csv_columns(run_csv)).axes[0]
    labels = [child.get_ylabel() for child in ax_w.child_axes]
    assert labels == ['[rpm]']


def test_spin_axis_follows_the_speed_sign() -> None:
    columns = {'speed': np.array([0.0, -2.0]), 'momentum_x': np.array([0.0, 0.0]),
               'momentum_y': np.array([0.0, 0.0]), 'momentum_z': np.array([0.0, -0.062])}
    np.testing.assert_array_equal(spin_axis(columns), [0.0, 0.0, 1.0])


def test_plot_csv_writes_a_png_of_the_figure_size(run_csv: Path, tmp_path: Path) -> None:
    png = plot_csv(run_csv, tmp_path / 'sub' / 'fig4.png')
    data = png.read_bytes()
    assert data.startswith(PNG_SIGNATURE)
    assert data[12:16] == b'IHDR'
    width, height = struct.unpack('>II', data[16:24])
    assert (width, height) == (800, 1100)


def test_csv_without_the_required_columns_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'bad.csv'
    path.write_text('time,speed\n0.0,1.0\n', encoding='utf-8')
    with pytest.raises(PlotError, match='momentum_x'):
        read_csv_columns(path)


def test_missing_or_empty_csv_is_refused(tmp_path: Path) -> None:
    with pytest.raises(PlotError, match='cannot read'):
        read_csv_columns(tmp_path / 'none.csv')
    (tmp_path / 'empty.csv').write_text('', encoding='utf-8')
    with pytest.raises(PlotError, match='empty'):
        read_csv_columns(tmp_path / 'empty.csv')
    (tmp_path / 'header.csv').write_text(','.join(REQUIRED_COLUMNS) + '\n', encoding='utf-8')
    with pytest.raises(PlotError, match='no data rows'):
        read_csv_columns(tmp_path / 'header.csv')


def test_readme_embeds_the_committed_fig4_image(repo_root: Path) -> None:
    readme = (repo_root / 'README.md').read_text(encoding='utf-8')
    assert f']({README_IMAGE})' in readme
    assert (repo_root / README_IMAGE).read_bytes().startswith(PNG_SIGNATURE)
