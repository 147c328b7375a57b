"""Tests of rw_ros.plots.plot: the Fig. 4 panels, their labels and data, and a real PNG file."""

from __future__ import annotations

import re
import struct
from pathlib import Path

import node_helpers  # noqa: F401 - message type support with lark's DeprecationWarnings ignored
import numpy as np
import pytest

from rw_ros.interface.telemetry import REQUIRED_COLUMNS
from rw_ros.model import config_from_flat
from rw_ros.offline.simulate import Profile, simulate, write_csv
from rw_ros.plots.loop import PANEL_LABELS as LOOP_LABELS
from rw_ros.plots.loop import loop_figure
from rw_ros.plots.plot import (
    LOOP_REQUIRED,
    PANEL_LABELS,
    TIME_LABEL,
    PlotError,
    figure_from_columns,
    plot_csv,
    plot_input,
    read_csv_columns,
    spectrum_figure,
    spin_axis,
)
from rw_ros.plots.spectrum import amplitude_spectrum, is_sweep, scalloping_error, waterfall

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


def test_a_thermal_run_adds_the_bearing_temperature_panel(tmp_path: Path) -> None:
    """With thermal drag on, the temperature the CSV carries is drawn in a sixth panel; with it
    off the temperature stays at the reference and the figure keeps its five."""
    from rw_ros.plots.plot import TEMPERATURE_LABEL

    config = config_from_flat({'model': 'proposed', 'thermal.enable': True,
                               'thermal.heat_capacity': 5.0, 'wheel.initial_speed': 300.0})
    path = tmp_path / 'hot.csv'
    write_csv(simulate(config, Profile('torque', (0.0,), (0.05,)), 5.0), path)
    columns = read_csv_columns(path)
    assert columns['temperature'][-1] > columns['temperature'][0]
    axes = figure_from_columns(columns).axes
    assert [ax.get_ylabel() for ax in axes] == [*PANEL_LABELS, TEMPERATURE_LABEL]
    x, y = axes[5].lines[0].get_data()
    np.testing.assert_array_equal(y, columns['temperature'])
    assert axes[5].get_xlabel() == TIME_LABEL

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


# ------------------------------------------------------------------------------ bags and spectra
def _columns(rows: list[dict]) -> dict[str, np.ndarray]:
    return {k: np.array([r[k] for r in rows], dtype=np.float64) for k in REQUIRED_COLUMNS
            + tuple(f'wrench_{w}_{a}' for w in ('force', 'torque') for a in 'xyz')}


def test_spectrum_of_a_constant_speed_peaks_at_rotation_with_u_omega_squared() -> None:
    u_s, u_d, w = 15e-6, 4e-6, 2.0 * np.pi * 23.7
    config = config_from_flat({'model': 'proposed', 'imbalance.static': u_s,
                               'imbalance.dynamic': u_d, 'wheel.initial_speed': w,
                               'publish_rate': 1000.0, 'physics_rate': 1000.0})
    columns = _columns(list(simulate(config, None, 20.0)))
    assert np.ptp(columns['speed']) == 0.0  # no friction: it coasts at exactly w
    fig = spectrum_figure(columns)
    ax_force, ax_torque = fig.axes[:2]
    for ax, expected in ((ax_force, u_s * w * w), (ax_torque, u_d * w * w)):
        f, amplitude = ax.lines[0].get_data()  # the x component
        i = int(np.argmax(amplitude))
        spec = amplitude_spectrum(columns['imbalance_force_x'], 1000.0)
        assert abs(f[i] - w / (2.0 * np.pi)) <= spec.resolution_hz / 2.0
        error = scalloping_error(spec.window, spec.nperseg)
        assert abs(amplitude[i] - expected) <= (error + 1e-3) * expected, (amplitude[i], expected)
    text = fig.get_suptitle()
    assert 'flattop window' in text and 'bin 0.244 Hz' in text and 'amplitude error' in text


def test_waterfall_of_a_sweep_puts_the_ripple_at_n_r_times_rotation() -> None:
    n_r = 36.0
    config = config_from_flat({'model': 'proposed', 'imbalance.static': 15e-6,
                               'imbalance.dynamic': 4e-6, 'motor.ripple': 0.1,
                               'motor.ripple_harmonic': n_r, 'wheel.initial_speed': 30.0,
                               'publish_rate': 1000.0, 'physics_rate': 1000.0})
    columns = _columns(list(simulate(config, Profile.constant('torque', 0.005), 60.0)))
    assert is_sweep(columns['speed'])
    fig = spectrum_figure(columns)
    assert fig.axes[4].get_ylabel() == 'wheel speed [rpm]'
    torque = np.vstack([columns[f'wrench_torque_{a}'] for a in 'xyz'])
    wf = waterfall(torque, columns['speed'], 1000.0)
    bin_hz = wf.freq_hz[1]
    for speed, line in zip(wf.speed_rad_s, wf.amplitude, strict=True):
        f_rot = speed / (2.0 * np.pi)
        above = wf.freq_hz > 2.0 * f_rot  # past the imbalance line at f_rot
        peak = wf.freq_hz[above][np.argmax(line[above])]
        assert abs(peak - n_r * f_rot) <= 1.5 * bin_hz, (speed, peak, n_r * f_rot)
        at_rot = line[np.argmin(abs(wf.freq_hz - f_rot))]
        assert at_rot > 100.0 * np.median(line)  # the imbalance line stands out too


def _two_wheel_loop_bag(path: Path) -> None:
    from geometry_msgs.msg import Vector3Stamped
    from sensor_msgs.msg import Imu

    from rw_ros.files.bags import write_messages
    from rw_ros.nodes.conversions import TelemetryMessages, time_from_ns
    from rw_ros.offline.simulate import simulate_outputs

    config = config_from_flat({'model': 'ideal'})
    records = []
    for ns, torque in (('/rw1', 0.01), ('/rw2', -0.02)):
        builder = TelemetryMessages('body', 'wheel', f'{ns}/wheel_node', ns)
        cmds = Profile.constant('torque', torque).commands()
        for k, (_, out) in enumerate(simulate_outputs(config, cmds, 1.0)):
            for topic, msg in builder.build(out, k * 10_000_000).items():
                records.append((f'{ns}/{topic}', k * 10_000_000, msg))
    for k in range(101):
        imu, err = Imu(), Vector3Stamped()
        imu.header.stamp = err.header.stamp = time_from_ns(k * 10_000_000)
        imu.angular_velocity.z = 1e-3 * k
        err.vector.x = 0.1 * (1.0 - k / 100.0)
        records += [('/imu', k * 10_000_000, imu), ('/attitude_error', k * 10_000_000, err),
                    ('/control_torque', k * 10_000_000, err)]
    write_messages(path, records)


def test_a_bag_gives_a_figure_per_wheel_and_the_closed_loop(tmp_path: Path) -> None:
    bag = tmp_path / 'loop'
    _two_wheel_loop_bag(bag)
    pngs = plot_input(bag, tmp_path / 'p.png')
    assert [p.name for p in pngs] == ['p_rw1.png', 'p_rw2.png', 'p_loop.png']
    assert all(p.read_bytes().startswith(PNG_SIGNATURE) for p in pngs)
    assert plot_input(bag, tmp_path / 'one.png', wheel='/rw2') == [tmp_path / 'one.png']
    with pytest.raises(PlotError, match=r"no wheel '/rw9'.*/rw1, /rw2"):
        plot_input(bag, tmp_path / 'x.png', wheel='/rw9')
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.closed_loop import loop_columns
    fig = loop_figure(loop_columns(open_bag(bag).messages))
    assert [ax.get_ylabel() for ax in fig.axes] == list(LOOP_LABELS)
    t, angle = fig.axes[0].lines[0].get_data()  # no target, no controller status: 4·atan|σ|
    np.testing.assert_allclose(angle[0], np.degrees(4.0 * np.arctan(0.1)))
    t, speed = fig.axes[2].lines[1].get_data()  # /rw2: -0.02 N·m on 0.031 kg·m² for 1 s
    np.testing.assert_allclose(speed[-1], -0.02 / 0.031, rtol=1e-12)


def test_campaign_figure_shades_each_fault(tmp_path: Path) -> None:
    """The campaign figure: three panels, one legend entry per fault span set (issue 11)."""
    from rw_ros.model.wheel.inputs import parse_scenario
    from rw_ros.model.wheel.parameters import WHEEL
    from rw_ros.plots.campaign import campaign_figure, fault_spans

    config = WHEEL.from_flat({'model': 'proposed', 'friction.coulomb': 0.002})
    scenario = parse_scenario([{'time': 0.0, 'command': 'speed', 'value': 10.0},
                               {'time': 1.0, 'fault': 'friction_factor', 'value': 2.0},
                               {'time': 2.0, 'fault': 'friction_factor', 'clear': True}])
    rows = list(simulate(config, None, 3.0, rate_hz=10.0, scenario=scenario))
    spans = fault_spans([r['time'] for r in rows], [r['faults'] for r in rows])
    assert spans == {'bearing_degradation': [(pytest.approx(1.1), pytest.approx(2.1))]}
    fig = campaign_figure(rows)
    assert len(fig.axes) == 3
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert 'bearing_degradation' in labels
    fig.savefig(tmp_path / 'c.png')
    assert (tmp_path / 'c.png').read_bytes().startswith(PNG_SIGNATURE)

# ---------------------------------------------------------------------------------- closed loop
def _line_data(fig: object) -> list[tuple[str, np.ndarray, np.ndarray]]:
    return [(line.get_label(), *(np.asarray(d, dtype=float) for d in line.get_data()))
            for ax in fig.axes for line in ax.get_lines()]


def test_a_bag_and_a_csv_of_one_closed_loop_give_the_same_figure(tmp_path: Path) -> None:
    """`rw-ros plot BAG` and `rw-ros plot LOOP.csv` draw one figure from the same columns:
    `rw-ros loop --out DIR` and `--out FILE.csv` of one run, control at the imu's rate."""
    from rw_ros.cli import main
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.closed_loop import loop_columns
    from rw_ros.live.demo import demo_params
    from rw_ros.resources import config_path

    params = demo_params(config_path('closed_loop.yaml'), tmp_path / 'demo.yaml')  # 10 Hz
    csv_path, bag = tmp_path / 'loop.csv', tmp_path / 'bag'
    for out in (csv_path, bag):
        assert main(['loop', '--params-file', str(params), '--duration', '8',
                     '--out', str(out)]) == 0
    from_bag = loop_columns(open_bag(bag).messages)
    from_csv = read_csv_columns(csv_path, LOOP_REQUIRED)
    assert list(from_bag) == list(from_csv) and len(from_csv) == 18 + 4 * 3
    for name in from_csv:
        # error_deg: the controller's status (scipy's angle) against the CSV's own arithmetic
        tol = 1e-12 if name == 'error_deg' else 0.0
        np.testing.assert_allclose(from_bag[name], from_csv[name], rtol=tol, atol=0.0,
                                   err_msg=name)
    assert np.ptp(from_csv['error_deg']) > 1.0 and np.ptp(from_csv['rw1_command']) > 0.0
    bag_lines, csv_lines = _line_data(loop_figure(from_bag)), _line_data(loop_figure(from_csv))
    assert len(bag_lines) == len(csv_lines) >= 1 + 3 + 4 + 4
    for (label_b, x_b, y_b), (label_c, x_c, y_c) in zip(bag_lines, csv_lines, strict=True):
        assert label_b == label_c
        np.testing.assert_array_equal(x_b, x_c)
        np.testing.assert_allclose(y_b, y_c, rtol=1e-12, atol=0.0)
    # and through rw-ros plot: the bag's closed-loop figure, the loop CSV recognised as one
    assert plot_input(csv_path, tmp_path / 'c.png') == [tmp_path / 'c.png']
    assert tmp_path / 'b_loop.png' in plot_input(bag, tmp_path / 'b.png')


def test_a_loop_csv_without_its_columns_is_refused(tmp_path: Path) -> None:
    bad = tmp_path / 'half.csv'
    bad.write_text('time,qx,qy\n0,0,0\n', encoding='utf-8')
    with pytest.raises(PlotError, match='lacks column.*rw-ros simulate or rw-ros loop'):
        plot_input(bad, tmp_path / 'x.png')
    assert not (tmp_path / 'x.png').exists()
