"""The offline closed loop (`rw-ros loop`): columns, determinism, momentum, friction, settling."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from rw_ros.cli import main
from rw_ros.loop import ClosedLoop, LoopSetup, error_angle_deg, load_loop, settle_time_s
from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.parameters import WHEEL
from rw_ros.model.spacecraft import SPACECRAFT

REPO = Path(__file__).resolve().parent.parent
PYRAMID = REPO / 'config' / 'closed_loop.yaml'
THREE = REPO / 'config' / 'closed_loop_three_wheels.yaml'


def variant(path: Path, wheel: dict | None = None, spacecraft: dict | None = None,
            controller: dict | None = None,
            speeds: tuple[float, ...] | None = None) -> LoopSetup:
    """A shipped loop with changes to every wheel, the spacecraft and the controller."""
    setup = load_loop(path)
    wheels = {}
    for i, (ns, c) in enumerate(setup.wheels.items()):
        changes = dict(wheel or {})
        if speeds is not None:
            changes['wheel.initial_speed'] = speeds[i]
        wheels[ns] = WHEEL.from_flat(changes, base=c)
    return LoopSetup(SPACECRAFT.from_flat(spacecraft or {}, base=setup.spacecraft),
                     CONTROLLER.from_flat(controller or {}, base=setup.controller), wheels)


def run(setup: LoopSetup, duration_s: float, rate_hz: float = 10.0
        ) -> tuple[tuple[str, ...], np.ndarray]:
    """Columns and rows of a loop run."""
    loop = ClosedLoop(setup)
    return loop.columns, np.array(list(loop.run(duration_s, rate_hz)))


def test_columns_are_the_contracts_and_runs_are_bit_identical(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture
                                                             ) -> None:
    """`rw-ros loop` writes the contract's columns; the same file gives the same bytes."""
    outs = [tmp_path / 'a.csv', tmp_path / 'b.csv']
    for out in outs:
        assert main(['loop', '--params-file', str(PYRAMID), '--duration', '3',
                     '--out', str(out)]) == 0
    assert 'final error' in capsys.readouterr().out
    assert outs[0].read_bytes() == outs[1].read_bytes()
    lines = outs[0].read_text(encoding='utf-8').splitlines()
    expected = ['time', 'qx', 'qy', 'qz', 'qw', 'rate_x', 'rate_y', 'rate_z', 'error_deg',
                'sigma_x', 'sigma_y', 'sigma_z', 'control_torque_x', 'control_torque_y',
                'control_torque_z', 'momentum_x', 'momentum_y', 'momentum_z']
    for name in ('rw1', 'rw2', 'rw3', 'rw4'):
        expected += [f'{name}_speed', f'{name}_command', f'{name}_motor_torque']
    assert lines[0].split(',') == expected
    assert len(lines) == 1 + 301  # time 0 and every 10 ms (spacecraft publish_rate)
    first = dict(zip(expected, map(float, lines[1].split(',')), strict=True))
    assert first['time'] == 0.0 and first['error_deg'] == pytest.approx(90.0)
    assert first['rw1_speed'] == 50.0 and first['rw2_speed'] == -50.0
    assert float(lines[-1].split(',')[0]) == pytest.approx(3.0)


def test_rate_option_and_refusals(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--rate sets the rows; a bag directory is not there yet; bad rates and files exit 2."""
    out = tmp_path / 'slow.csv'
    assert main(['loop', '--params-file', str(THREE), '--duration', '2', '--rate', '10',
                 '--out', str(out)]) == 0
    assert len(out.read_text(encoding='utf-8').splitlines()) == 1 + 21
    capsys.readouterr()
    assert main(['loop', '--params-file', str(THREE), '--duration', '1',
                 '--out', str(tmp_path)]) == 2
    assert 'not there yet' in capsys.readouterr().err
    assert main(['loop', '--params-file', str(THREE), '--duration', '1', '--rate', '30',
                 '--out', str(out)]) == 2
    assert 'must divide' in capsys.readouterr().err
    assert main(['loop', '--params-file', str(REPO / 'config' / 'wheel.yaml'),
                 '--duration', '1']) == 2
    assert "'model'" in capsys.readouterr().err  # its /** section reaches spacecraft_node


def test_error_angle_matches_scipy() -> None:
    """The row's error angle is scipy's principal angle."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        assert error_angle_deg(a.as_quat().tolist(), b.as_quat().tolist()) == pytest.approx(
            math.degrees((a.inv() * b).magnitude()), abs=1e-9)


def test_pyramid_slew_settles_below_a_hundredth_of_a_degree_and_stays() -> None:
    """config/closed_loop.yaml: the 90° oblique slew settles below 0.01° and stays there,
    with every wheel inside its speed and torque limits."""
    columns, rows = run(load_loop(PYRAMID), 110.0)
    error = rows[:, columns.index('error_deg')]
    settle = settle_time_s(rows[:, 0], error, 0.01)
    assert settle < 100.0
    assert error[rows[:, 0] > settle].max() < 0.01
    speeds = rows[:, [columns.index(f'rw{i}_speed') for i in range(1, 5)]]
    torques = rows[:, [columns.index(f'rw{i}_command') for i in range(1, 5)]]
    assert np.abs(speeds).max() < 680.0 and np.abs(speeds).min() > 10.0  # away from zero
    assert np.abs(torques).max() <= 0.05 * (1 + 1e-12)


def test_total_momentum_conserved_over_ten_minutes_of_slewing() -> None:
    """Friction on, no imbalance, no external torque: the inertial momentum of body and wheels
    stays constant to 1e-9 of its size over ten simulated minutes of tumbling and slewing."""
    setup = variant(THREE, wheel={'imbalance.static': 0.0, 'imbalance.dynamic': 0.0,
                                  'physics_rate': 200.0},
                    spacecraft={'initial_rate': [0.01, -0.02, 0.015]},
                    controller={'max_slew_rate': 0.0035, 'max_slew_accel': 0.0})
    columns, rows = run(setup, 600.0)
    momentum = rows[:, [columns.index(f'momentum_{a}') for a in 'xyz']]
    size = np.linalg.norm(momentum[0])
    assert size > 1.0  # N·m·s: body tumble plus the wheels' bias
    assert np.abs(momentum - momentum[0]).max() < 1e-9 * size
    speeds = rows[:, [columns.index(f'rw{i}_speed') for i in (1, 2, 3)]]
    assert np.ptp(speeds, axis=0).min() > 5.0  # the wheels did exchange momentum
    assert rows[4000, columns.index('error_deg')] > 5.0  # at 400 s, still slewing


FRICTION_OFF_VISCOUS = {'friction.viscous': 0.0, 'imbalance.static': 0.0,
                        'imbalance.dynamic': 0.0, 'physics_rate': 100.0}
HOLD = {'target_attitude': [0.0, 0.0, 0.0, 1.0], 'max_slew_rate': 0.0, 'gains.ki': 0.0}


def test_friction_offset_without_integral() -> None:
    """Each wheel's Coulomb torque reaches the body: σ_i ≈ sgn(Ω_i) τ_c / K within 5 %."""
    setup = variant(THREE, wheel=FRICTION_OFF_VISCOUS, controller=HOLD,
                    speeds=(30.0, -30.0, 30.0))
    columns, rows = run(setup, 200.0)
    sigma = rows[-1, [columns.index(f'sigma_{a}') for a in 'xyz']]
    expected = np.array([1.0, -1.0, 1.0]) * 0.002 / 0.4
    np.testing.assert_allclose(sigma, expected, rtol=0.05)


def test_integral_removes_the_friction_offset() -> None:
    """With K_I > 0 the same case ends below 0.001°."""
    setup = variant(THREE, wheel=FRICTION_OFF_VISCOUS,
                    controller={**HOLD, 'gains.ki': 0.01, 'gains.integral_limit': 2.0},
                    speeds=(30.0, -30.0, 30.0))
    columns, rows = run(setup, 500.0)
    error = rows[:, columns.index('error_deg')]
    assert error[:200].max() > 1.0  # the offset built up first
    assert error[-1] < 0.001


def test_loop_refuses_mismatched_sections(tmp_path: Path) -> None:
    """The controller must drive the spacecraft's wheels; the rates must divide."""
    setup = load_loop(THREE)
    text = THREE.read_text(encoding='utf-8')
    path = tmp_path / 'l.yaml'
    path.write_text(text.replace("    control_rate: 10.0", "    control_rate: 30.0"),
                    encoding='utf-8')
    with pytest.raises(ValueError, match='control_rate'):
        load_loop(path)
    assert dataclasses.replace(setup).controller.control_rate == 10.0


def test_commands_take_effect_at_the_next_physics_step() -> None:
    """A tick's commands drive the wheels from the first step after it: the row at the tick
    still shows the old motor torque, the next row (one cycle later) the new one."""
    setup = variant(THREE, wheel={'imbalance.static': 0.0, 'imbalance.dynamic': 0.0})
    columns, rows = run(setup, 0.3, rate_hz=100.0)
    for name in ('rw1', 'rw2', 'rw3'):
        command = rows[:, columns.index(f'{name}_command')]
        motor = rows[:, columns.index(f'{name}_motor_torque')]
        assert motor[0] == 0.0 and command[0] != 0.0  # cycle 0: the initial state
        # torque mode, no driver lag: the motor torque of a cycle is the command in force
        np.testing.assert_allclose(motor[1:11], command[0], rtol=1e-12)
        assert command[10] != command[0]  # the tick at 0.1 s
        np.testing.assert_allclose(motor[11:21], command[10], rtol=1e-12)


def test_lyapunov_function_never_rises_in_a_frictionless_loop() -> None:
    """Ideal (frictionless) wheels carrying momentum, integral on, 10 Hz control: the book's
    V = ½ δωᵀJδω + 2K ln(1 + σᵀσ) + ½ K_I zᵀz never rises from one tick to the next."""
    from scipy.spatial.transform import Rotation

    axis = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
    target = Rotation.from_rotvec(math.radians(30.0) * axis).as_quat().tolist()
    setup = variant(THREE, wheel={'model': 'ideal', 'physics_rate': 100.0,
                                  'wheel.max_torque': 0.0},
                    controller={'gains.ki': 0.01, 'gains.integral_limit': 0.0,
                                'max_slew_rate': 0.0, 'wheel_max_torque': [1.0] * 3,
                                'target_attitude': target},
                    spacecraft={'initial_rate': [0.01, 0.0, -0.01]},
                    speeds=(60.0, -40.0, 50.0))
    values: list[float] = []

    class Recording(ClosedLoop):
        def _control(self, body, outputs):  # noqa: ANN001, ANN202
            tick = super()._control(body, outputs)
            assert not tick.saturated
            values.append(tick.lyapunov)
            return tick

    for _ in Recording(setup).run(200.0, 1.0):
        pass
    v = np.array(values)
    assert len(v) == 2001
    assert v[-1] < 0.05 * v[0]
    assert np.diff(v).max() <= 1e-12 * v[0]


def test_plot_of_a_loop_run(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """`--plot` draws error on a log axis, body rates, wheel speeds and torques into a PNG."""
    from rw_ros.plot_loop import PANEL_LABELS, by_name, loop_figure

    columns, rows = run(load_loop(THREE), 2.0)
    fig = loop_figure(by_name(columns, rows))
    axes = fig.get_axes()
    assert [a.get_ylabel() for a in axes] == list(PANEL_LABELS)
    assert axes[0].get_yscale() == 'log'
    assert len(axes[2].get_lines()) == 3 and len(axes[3].get_lines()) == 3
    png = tmp_path / 'loop.png'
    assert main(['loop', '--params-file', str(THREE), '--duration', '1', '--plot',
                 str(png)]) == 0
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert f'wrote {png}' in capsys.readouterr().out
