"""The offline closed loop (`rw-ros loop`): columns, determinism, momentum, friction, settling."""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
from offline_helpers import PYRAMID, REPO, THREE, run, variant

from rw_ros.cli import main
from rw_ros.interface.closed_loop import error_angle_deg
from rw_ros.offline.loop import (
    ClosedLoop,
    coupling_note,
    load_loop,
    run_loop,
    settle_time_s,
    write_csv,
)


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
                'control_torque_z', 'total_momentum_inertial_x', 'total_momentum_inertial_y',
                'total_momentum_inertial_z']
    for name in ('rw1', 'rw2', 'rw3', 'rw4'):
        expected += [f'{name}_speed', f'{name}_command', f'{name}_motor_torque']
    assert lines[0].split(',') == expected
    assert len(lines) == 1 + 301  # time 0 and every 10 ms (spacecraft publish_rate)
    first = dict(zip(expected, map(float, lines[1].split(',')), strict=True))
    assert first['time'] == 0.0 and first['error_deg'] == pytest.approx(90.0)
    assert first['rw1_speed'] == 50.0 and first['rw2_speed'] == -50.0
    assert float(lines[-1].split(',')[0]) == pytest.approx(3.0)


def test_rate_option_and_refusals(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--rate sets the rows; an existing directory, bad rates and files exit 2."""
    out = tmp_path / 'slow.csv'
    assert main(['loop', '--params-file', str(THREE), '--duration', '2', '--rate', '10',
                 '--out', str(out)]) == 0
    assert len(out.read_text(encoding='utf-8').splitlines()) == 1 + 21
    capsys.readouterr()
    assert main(['loop', '--params-file', str(THREE), '--duration', '1',
                 '--out', str(tmp_path)]) == 2
    assert 'exists already' in capsys.readouterr().err
    assert main(['loop', '--params-file', str(THREE), '--duration', '1', '--rate', '30',
                 '--out', str(out)]) == 2
    assert 'must divide' in capsys.readouterr().err
    assert main(['loop', '--params-file', str(REPO / 'config' / 'wheel.yaml'),
                 '--duration', '1']) == 2
    # a wheel's file: its /** wheel keys are left to the wheels, and no spacecraft is in it
    err = capsys.readouterr().err
    assert "'inertia' = <not given>" in err and "'model'" not in err


def test_a_shared_section_of_wheel_keys_runs_as_its_wheel_section(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """The wheels' common keys under `/**:` (the ROS way to share values) instead of
    `/**/wheel_node:`: the spacecraft and the controller leave them to the wheels (no refusal),
    and the run is the same to the last digit. A typo there is still refused."""
    shared = tmp_path / 'shared.yaml'
    text = THREE.read_text(encoding='utf-8')
    assert text.count('\n/**/wheel_node:\n') == 1
    shared.write_text(text.replace('\n/**/wheel_node:\n', '\n/**:\n'), encoding='utf-8')
    outs = []
    for i, path in enumerate((THREE, shared)):
        outs.append(tmp_path / f'{i}.csv')
        assert main(['loop', '--params-file', str(path), '--duration', '1',
                     '--out', str(outs[-1])]) == 0, capsys.readouterr().err
    assert outs[0].read_bytes() == outs[1].read_bytes()
    shared.write_text(text.replace('\n/**/wheel_node:\n', '\n/**:\n')
                      .replace('physics_rate:', 'physics_rat:', 1), encoding='utf-8')
    assert main(['loop', '--params-file', str(shared), '--duration', '1']) == 2
    assert "'physics_rat'" in capsys.readouterr().err


def test_error_angle_matches_scipy() -> None:
    """The row's error angle is scipy's principal angle."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(3)
    for _ in range(20):
        a, b = Rotation.random(random_state=rng), Rotation.random(random_state=rng)
        assert error_angle_deg(a.as_quat().tolist(), b.as_quat().tolist()) == pytest.approx(
            math.degrees((a.inv() * b).magnitude()), abs=1e-9)


@pytest.mark.parametrize('path', [PYRAMID, THREE], ids=['pyramid', 'three'])
def test_shipped_files_run_their_wheels_coupled_to_the_body(path: Path) -> None:
    """Real wheels follow the body: every wheel of a shipped loop file takes the spacecraft's
    `accel`, and the controller's coupled_wheels uses the wheels' own axes and inertias, so
    `rw-ros loop` has no coupling note to give."""
    setup = load_loop(path)
    wheels = [setup.wheels[ns] for ns in setup.controller.wheels]
    assert [c.body_accel_topic for c in wheels] == ['/accel'] * len(wheels)
    assert setup.controller.coupled_wheels
    assert list(setup.controller.wheel_inertias) == [c.wheel.inertia for c in wheels]
    np.testing.assert_allclose(np.reshape(setup.controller.wheel_axes, (-1, 3)),
                               [c.wheel.axis for c in wheels], rtol=0.0, atol=1e-15)
    assert coupling_note(setup) is None
    assert coupling_note(setup, body_coupling=False) is not None  # --fixed-base says so


def test_pyramid_slew_settles_below_a_hundredth_of_a_degree_and_stays() -> None:
    """config/closed_loop.yaml: the 90° oblique slew settles below 0.01° and stays there,
    with every wheel inside its speed and torque limits. Coupled, with coupled_wheels, it
    settles as the same loop on a fixed base with a law that assumes J (the body's response
    inertia there): the two differ only by what the controller cannot know, the wheels'
    friction and imbalance seen through a 0.4 % different response inertia."""
    columns, rows = run(load_loop(PYRAMID), 110.0)
    error = rows[:, columns.index('error_deg')]
    settle = settle_time_s(rows[:, 0], error, 0.01)
    assert settle < 100.0
    assert error[rows[:, 0] > settle].max() < 0.01
    fixed = variant(PYRAMID, wheel={'body_accel_topic': ''}, controller={'coupled_wheels': False})
    _, fixed_rows = run(fixed, 110.0)
    fixed_error = fixed_rows[:, columns.index('error_deg')]
    assert settle == pytest.approx(settle_time_s(fixed_rows[:, 0], fixed_error, 0.01), rel=0.01)
    assert np.abs(error - fixed_error).max() < 1e-3  # degrees, against a 90° slew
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
    momentum = rows[:, [columns.index(f'total_momentum_inertial_{a}') for a in 'xyz']]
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
    V = ½ δωᵀJδω + 2K ln(1 + σᵀσ) + ½ K_I zᵀz never rises from one tick to the next.

    Without disturbances: the imbalance acts in every model, so the file's is switched off."""
    from scipy.spatial.transform import Rotation

    axis = np.array([1.0, -2.0, 0.5]) / math.sqrt(5.25)
    target = Rotation.from_rotvec(math.radians(30.0) * axis).as_quat().tolist()
    setup = variant(THREE, wheel={'model': 'ideal', 'physics_rate': 100.0,
                                  'wheel.max_torque': 0.0, 'imbalance.enable': False},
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
    from rw_ros.plots.loop import PANEL_LABELS, by_name, loop_figure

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


class _SpinOneWheel(ClosedLoop):
    """The free-body case: the controller's commands replaced by 0.05 N·m on rw3 (body z)."""

    def _control(self, body, outputs):  # noqa: ANN001, ANN202
        control = super()._control(body, outputs)
        for i, wheel in enumerate(self.wheels):
            wheel.set_command('torque', 0.05 if i == 2 else 0.0)
        return control


@pytest.mark.parametrize('topic', ['/accel', ''])
def test_a_wheel_is_coupled_offline_when_its_section_names_body_accel_topic(topic: str) -> None:
    """One file, the same physics: a wheel that would follow the spacecraft's accel live is
    coupled offline, and one without body_accel_topic runs on a fixed base as it would live."""
    setup = variant(THREE, wheel={'model': 'near_ideal', 'friction.coulomb': 0.002,
                                  'wheel.initial_speed': 0.0, 'body_accel_topic': topic})
    coupled = _SpinOneWheel(setup)
    fixed = _SpinOneWheel(setup, body_coupling=False)
    speed = [np.array(list(loop.run(5.0, 10.0)))[-1, loop.columns.index('rw3_speed')]
             for loop in (coupled, fixed)]
    assert (coupled.coupling is not None) is bool(topic)
    if topic:
        assert speed[0] > speed[1] * (1.0 + 1e-4)  # I/J ≈ 0.3 % faster against the body
    else:
        assert speed[0] == speed[1]


@pytest.mark.parametrize('coupled', [True, False])
def test_body_coupling_on_a_free_body_against_the_coupled_equations(coupled: bool) -> None:
    """Issue 9 (7): the seed wheel at 0.05 N·m for 60 s on a free 10 kg·m² body (the other two
    wheels at rest): Basilisk's 93.1018 rad/s coupled, 92.8134 on a fixed base, and DOP853 of
    the coupled equations I (Ω̇ + ω̇_z) = τ − τ_c − bΩ, J ω̇_z = −I Ω̇."""
    from scipy.integrate import solve_ivp

    inertia, tc, b, tau, j_body = 0.031, 0.002, 1e-6, 0.05, 10.0
    setup = variant(THREE, wheel={'model': 'near_ideal', 'friction.coulomb': tc,
                                  'friction.static': tc, 'friction.viscous': b,
                                  'wheel.initial_speed': 0.0, 'command_timeout': 0.0,
                                  'body_accel_topic': '/accel'},
                    spacecraft={'inertia': [j_body, 0.0, 0.0, 0.0, j_body, 0.0, 0.0, 0.0,
                                            j_body]})
    loop = _SpinOneWheel(setup, body_coupling=coupled)
    rows = np.array(list(loop.run(60.0, 10.0)))
    columns = loop.columns
    speed = rows[-1, columns.index('rw3_speed')]
    rate_z = rows[-1, columns.index('rate_z')]
    gain = j_body / (j_body - inertia) if coupled else 1.0

    def rhs(_t: float, y: list) -> list:
        return [(tau - tc - b * y[0]) / inertia * gain]

    sol = solve_ivp(rhs, (0.0, 60.0), [0.0], method='DOP853', rtol=1e-12, atol=1e-14)
    ref = sol.y[0][-1]
    assert ref == pytest.approx(93.1018 if coupled else 92.8134, abs=2e-4)
    assert speed == pytest.approx(ref, rel=1e-9)
    # the body turns the other way, H = J ω + I Ω = 0
    assert rate_z == pytest.approx(-inertia * speed / j_body, rel=1e-9)
    if coupled:  # what the wheels had not yet integrated at the end: about nothing
        assert loop.coupling.max_deficit_rad_s < 1e-6 * ref


def test_bag_of_the_loop_matches_its_csv(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """`--out DIR`: the live nodes' topics and types, stamped as live, read back with rosbags;
    counts and values as the CSV of the same file; `rw-ros plot DIR` draws the loop."""
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.telemetry import WHEEL_TELEMETRY, stamp_ns

    csv_path, bag_path = tmp_path / 'loop.csv', tmp_path / 'bag'
    for out in (csv_path, bag_path):
        assert main(['loop', '--params-file', str(THREE), '--duration', '2',
                     '--out', str(out)]) == 0
    assert 'messages' in capsys.readouterr().out
    columns = csv_path.read_text(encoding='utf-8').splitlines()[0].split(',')
    rows = np.loadtxt(csv_path, delimiter=',', skiprows=1)
    col = {c: rows[:, i] for i, c in enumerate(columns)}
    bag = open_bag(bag_path)
    stamps = [round(k * 1e7) for k in range(201)]  # 100 Hz, 0 to 2 s
    ticks = stamps[::10]  # 10 Hz control
    expected = {'/imu': 'sensor_msgs/msg/Imu', '/angular_momentum':
                'geometry_msgs/msg/Vector3Stamped', '/accel': 'geometry_msgs/msg/AccelStamped',
                '/pose': 'geometry_msgs/msg/PoseStamped',  # the attitude for viewers (issue 22)
                '/control_torque': 'geometry_msgs/msg/Vector3Stamped',
                '/attitude_error': 'geometry_msgs/msg/Vector3Stamped',
                # the controller's ~/status, per tick
                '/attitude_controller_node/status': 'diagnostic_msgs/msg/DiagnosticArray'}
    for ns in ('/rw1', '/rw2', '/rw3'):
        expected.update({f'{ns}/{t}': m for t, m in WHEEL_TELEMETRY.items()})
        expected[f'{ns}/cmd/torque'] = 'std_msgs/msg/Float64'
    assert bag.types == expected
    assert bag.has_closed_loop() and bag.wheels() == ['/rw1', '/rw2', '/rw3']
    # named as the live controller's, and each wheel's as the live wheel's
    status = bag.messages['/attitude_controller_node/status'][0][1].status[0]
    assert status.name == '/attitude_controller_node: attitude controller'
    assert status.hardware_id == '/'
    for ns in ('/rw1', '/rw2', '/rw3'):
        status = bag.messages[f'{ns}/status'][0][1].status[0]
        assert (status.name, status.hardware_id) == (f'{ns}/wheel_node: wheel', ns)
    for topic, msgs in bag.messages.items():
        times = [t for t, _ in msgs]
        assert times == (ticks if topic.endswith(('cmd/torque', 'control_torque',
                                                   'attitude_error', '_node/status'))
                         else stamps), topic
        if not topic.endswith('cmd/torque'):  # received at their stamps
            assert [stamp_ns(m) for _, m in msgs] == times, topic

    def series(topic: str, value) -> np.ndarray:  # noqa: ANN001
        return np.array([value(m) for _, m in bag.messages[topic]])

    for a in 'xyz':
        np.testing.assert_array_equal(series('/imu', lambda m, a=a: getattr(m.orientation, a)),
                                      col[f'q{a}'])
        np.testing.assert_array_equal(series('/imu', lambda m, a=a: getattr(
            m.angular_velocity, a)), col[f'rate_{a}'])
        np.testing.assert_array_equal(series('/angular_momentum', lambda m, a=a: getattr(
            m.vector, a)), col[f'total_momentum_inertial_{a}'])
        np.testing.assert_array_equal(series('/control_torque', lambda m, a=a: getattr(
            m.vector, a)), col[f'control_torque_{a}'][::10])
        np.testing.assert_array_equal(series('/attitude_error', lambda m, a=a: getattr(
            m.vector, a)), col[f'sigma_{a}'][::10])
    np.testing.assert_array_equal(series('/imu', lambda m: m.orientation.w), col['qw'])
    # the pose read back from the bag is the CSV's attitude, at the origin of `inertial`
    for a in 'xyzw':
        np.testing.assert_array_equal(series('/pose', lambda m, a=a: getattr(
            m.pose.orientation, a)), col[f'q{a}'])
    assert not np.any(series('/pose', lambda m: [m.pose.position.x, m.pose.position.y,
                                                 m.pose.position.z]))
    assert bag.messages['/pose'][0][1].header.frame_id == 'inertial'
    assert np.ptp(col['qx']) > 0  # the body turns: the comparison above can fail
    assert bag.messages['/imu'][0][1].header.frame_id == 'body'
    assert bag.messages['/angular_momentum'][0][1].header.frame_id == 'inertial'
    for ns in ('rw1', 'rw2', 'rw3'):
        np.testing.assert_array_equal(series(f'/{ns}/joint_states', lambda m: m.velocity[0]),
                                      col[f'{ns}_speed'])
        np.testing.assert_array_equal(series(f'/{ns}/joint_states', lambda m: m.effort[0]),
                                      col[f'{ns}_motor_torque'])
        np.testing.assert_array_equal(series(f'/{ns}/cmd/torque', lambda m: m.data),
                                      col[f'{ns}_command'][::10])
    # the body's mean angular acceleration: the rate change over each 10 ms period
    accel_x = series('/accel', lambda m: m.accel.angular.x)
    np.testing.assert_allclose(accel_x[1:], np.diff(col['rate_x']) / 0.01, rtol=1e-6,
                               atol=1e-12)
    png = tmp_path / 'bag.png'
    assert main(['plot', str(bag_path), '--out', str(png)]) == 0
    assert (tmp_path / 'bag_loop.png').read_bytes()[:4] == b'\x89PNG'


def test_fixed_base_option(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """`--fixed-base` runs the wheels without the body's acceleration: the wheel speeds move
    apart from the coupled run's (the shipped file's wheels follow `/accel`) by the small
    I â·ω̇ term, and the run notes that the controller's coupled_wheels no longer fits."""
    rows = {}
    for name, extra in (('coupled', []), ('fixed', ['--fixed-base'])):
        out = tmp_path / f'{name}.csv'
        assert main(['loop', '--params-file', str(THREE), '--duration', '5', '--out',
                     str(out), *extra]) == 0
        rows[name] = np.loadtxt(out, delimiter=',', skiprows=1)
        note = 'coupled_wheels true but the wheels run on a fixed base'
        assert (note in capsys.readouterr().err) is bool(extra)
    speeds = slice(18, None, 3)  # rwN_speed
    diff = np.abs(rows['coupled'][:, speeds] - rows['fixed'][:, speeds]).max()
    assert 1e-7 < diff < 1e-2


def test_coupled_wheels_let_the_body_follow_the_slew_as_a_fixed_base_does() -> None:
    """Ideal pyramid wheels: on a fixed base the body follows the slew reference exactly (the
    feed-forward's J is the body's), so the error is at rounding level once it ends. Coupled to
    the body (body_accel_topic), the body answers with J − Σ I â âᵀ: the controller with
    coupled_wheels does as well as the fixed base; without it, the 0.4 % feed-forward mismatch
    leaves an error the slow integral takes tens of seconds to remove."""
    wheel = {'model': 'ideal', 'body_accel_topic': '/accel', 'imbalance.enable': False}
    final = {}
    for name, coupled, cw in (('fixed', False, False), ('coupled', True, True),
                              ('mismatched', True, False)):
        setup = variant(PYRAMID, wheel=wheel, controller={'coupled_wheels': cw})
        loop = ClosedLoop(setup, body_coupling=coupled)
        rows = np.array(list(loop.run(75.0, 10.0)))
        final[name] = rows[-1, loop.columns.index('error_deg')]
    assert final['fixed'] < 1e-7 and final['coupled'] < 1e-7
    assert final['mismatched'] > 1e-3


class _LastPeriodsAccel:
    """The body coupling as a live wheel_node has it: over each period the spacecraft's `accel`
    of the period just ended (what it applies when that message arrives before the next
    /clock), instead of rw_ros.offline.loop.BodyCoupling's prediction."""

    def __init__(self) -> None:
        self.accel = (0.0, 0.0, 0.0)

    def next_accel(self) -> tuple[float, float, float]:
        return self.accel

    def account(self, accel_rad_s2: tuple[float, float, float], dt_s: float) -> None:
        self.accel = accel_rad_s2


def test_live_coupling_lag_stays_within_its_bound(tmp_path: Path) -> None:
    """The demo's slew with the wheels fed the body's acceleration a period late, as live:
    its error history parts from `rw-ros loop`'s by less than `coupling_lag_bound_deg` (which
    allows two periods), and by a measurable amount (the bound is not vacuous)."""
    from rw_ros.live.demo import coupling_lag_bound_deg, demo_params

    setup = load_loop(demo_params(PYRAMID, tmp_path / 'demo.yaml'))
    errors = []
    for coupling in (None, _LastPeriodsAccel()):
        loop = ClosedLoop(setup)
        if coupling is not None:
            loop.coupling = coupling
        rows = np.array(list(loop.run(90.0)))
        errors.append(rows[:, loop.columns.index('error_deg')])
    bound = coupling_lag_bound_deg(setup)
    assert bound == pytest.approx(0.00184, rel=0.01)  # ‖J⁻¹ Σ I â âᵀ‖ = 0.0046, T = 0.1 s
    difference = np.abs(errors[1] - errors[0]).max()
    assert bound / 100.0 < difference < bound / 2.0  # one period of lag: half the bound
    assert coupling_lag_bound_deg(variant(PYRAMID, wheel={'body_accel_topic': ''})) == 0.0


def test_full_imbalance_coupling_conserves_momentum_over_five_minutes() -> None:
    """Issue 25.5: the three-wheel loop with the seed imbalance as shipped, under
    imbalance.coupling full: the inertial momentum stays to 1e-9 of its size over 300 s of
    slewing (with simple, the imbalance's external wrench moves it by 5e-4 N·m·s here)."""
    rates = {'physics_rate': 20.0, 'publish_rate': 20.0, 'imbalance.coupling': 'full'}
    setup = variant(THREE, wheel=rates, spacecraft={'publish_rate': 10.0})
    assert all(c.imbalance.static > 0.0 and c.imbalance.enable for c in setup.wheels.values())
    columns, rows = run(setup, 300.0)
    momentum = rows[:, [columns.index(f'total_momentum_inertial_{a}') for a in 'xyz']]
    size = np.linalg.norm(momentum[0])
    assert np.abs(momentum - momentum[0]).max() < 1e-9 * size
    assert rows[-1, columns.index('error_deg')] < 0.1  # and the slew was flown


class _ClosedPipe(io.StringIO):
    """A stream whose reader goes away after its first 4 kB (`--out - | head -1`)."""

    def write(self, text: str) -> int:
        if self.tell() + len(text) > 4096:
            raise BrokenPipeError(32, 'Broken pipe')
        return super().write(text)


def test_a_stream_gets_the_csv_row_by_row_and_a_closed_one_ends_the_run(tmp_path: Path) -> None:
    """`run_loop(stream=...)` (`rw-ros loop --out -`) writes write_csv's very bytes, as the rows
    are computed: a reader that closes the stream stops the run within its first rows."""
    streamed = io.StringIO()
    columns, rows = run_loop(THREE, 2.0, stream=streamed)
    write_csv(columns, rows, tmp_path / 'whole.csv')
    assert streamed.getvalue() == (tmp_path / 'whole.csv').read_text(encoding='utf-8')
    assert len(rows) == 201
    computed: list[int] = []
    with pytest.raises(BrokenPipeError):  # 1e5 s: 1e7 rows if it went on
        run_loop(THREE, 1e5, progress=lambda done_ms, total_ms: computed.append(done_ms),
                 stream=_ClosedPipe())
    assert 0 < len(computed) < 20  # 4 kB is a few rows (about 550 bytes each) of 1e7
