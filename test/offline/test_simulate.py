"""rw_ros.offline.simulate against closed forms and the physics core (no ROS, no argparse)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest

from rw_ros.interface.telemetry import REQUIRED_COLUMNS
from rw_ros.model import Wheel, config_from_flat
from rw_ros.model.wheel import wrap_angle
from rw_ros.offline.simulate import (
    COLUMNS,
    Profile,
    ProgressBar,
    SimulationError,
    read_profile,
    simulate,
    steps_per_row,
    write_csv,
)

INERTIA = 0.031  # kg·m², the seed test case
COULOMB = 0.002  # N·m, the seed test case

CONTRACT_COLUMNS = (
    'time, speed, angle, motor_torque, friction_torque, current, bus_power, momentum_x, '
    'momentum_y, momentum_z, reaction_torque_x, reaction_torque_y, reaction_torque_z, '
    'imbalance_force_x, imbalance_force_y, imbalance_force_z, imbalance_torque_x, '
    'imbalance_torque_y, imbalance_torque_z'
).split(', ')


def make_config(model: str = 'ideal', **flat: object):
    """A validated config from dotted parameter names (`wheel__inertia` for `wheel.inertia`)."""
    values = {'model': model, 'wheel.inertia': INERTIA}
    values.update({k.replace('__', '.'): v for k, v in flat.items()})
    return config_from_flat(values, source='test')


def seed_config(**flat: object):
    """The proposed model with the seed test case's flywheel, friction and imbalance."""
    seed = {'friction__coulomb': COULOMB, 'imbalance__static': 15e-6,
            'imbalance__dynamic': 4e-6}
    return make_config('proposed', **{**seed, **flat})


def column(rows: list[dict], name: str) -> np.ndarray:
    return np.array([r[name] for r in rows])


def vec(rows: list[dict], prefix: str) -> np.ndarray:
    return np.array([[r[f'{prefix}_{a}'] for a in 'xyz'] for r in rows])


# ------------------------------------------------------------------- columns and first row
def test_columns_are_the_contracts_in_order_then_extras() -> None:
    assert list(REQUIRED_COLUMNS) == CONTRACT_COLUMNS
    assert COLUMNS[:len(CONTRACT_COLUMNS)] == REQUIRED_COLUMNS
    assert len(set(COLUMNS)) == len(COLUMNS)


def test_first_row_is_the_initial_state_at_time_zero() -> None:
    w0, th0 = 50.0, 4.0  # rad/s, rad (4 rad wraps to 4 − 2π)
    config = seed_config(wheel__initial_speed=w0, wheel__initial_angle=th0)
    rows = list(simulate(config, Profile.constant('torque', 0.05), duration_s=0.1))
    first = rows[0]
    assert first['time'] == 0.0
    assert first['speed'] == w0
    assert first['angle'] == pytest.approx(th0 - 2.0 * math.pi, abs=1e-15)
    np.testing.assert_allclose(vec(rows[:1], 'momentum')[0], [0.0, 0.0, INERTIA * w0], rtol=1e-15)
    np.testing.assert_array_equal(vec(rows[:1], 'reaction_torque')[0], np.zeros(3))
    force = vec(rows[:1], 'imbalance_force')[0]
    assert np.linalg.norm(force) == pytest.approx(15e-6 * w0**2, rel=1e-12)
    assert force[2] == 0.0
    assert first['mode'] == 'idle'  # a command takes effect at the next physics step


def test_csv_header_and_values_round_trip(tmp_path: Path) -> None:
    config = seed_config(wheel__initial_speed=10.0)
    rows = list(simulate(config, Profile.constant('torque', 0.01), duration_s=0.05))
    path = tmp_path / 'sub' / 'run.csv'
    assert write_csv(rows, path) == len(rows) == 6
    with path.open(newline='') as f:
        records = list(csv.reader(f))
    assert tuple(records[0]) == COLUMNS
    for row, record in zip(rows, records[1:], strict=True):
        for name, text in zip(COLUMNS, record, strict=True):
            value = row[name]
            if isinstance(value, bool):
                assert text == str(int(value))
            elif isinstance(value, float):
                assert float(text) == value, name  # exact: repr round-trips
            else:
                assert text == value


# ------------------------------------------------------------------- output rate and averaging
@pytest.mark.parametrize('physics_rate, rate, expected_steps', [
    (1000.0, None, 10), (1000.0, 50.0, 20), (1000.0, 1000.0, 1), (1000.0, 1.0, 1000),
    (200.0, 25.0, 8),
])
def test_rows_every_one_over_rate_exactly(physics_rate: float, rate: float | None,
                                          expected_steps: int) -> None:
    config = make_config(physics_rate=physics_rate, publish_rate=physics_rate / 10.0)
    assert steps_per_row(config, rate) == expected_steps
    duration_s = 2.0
    rows = list(simulate(config, Profile.constant('torque', 0.01), duration_s, rate_hz=rate))
    out_rate = rate or config.publish_rate
    assert len(rows) == round(duration_s * out_rate) + 1
    for k, row in enumerate(rows):
        assert row['time'] == k / out_rate


@pytest.mark.parametrize('rate', [300.0, 3000.0, 0.0, -10.0, math.inf, math.nan, 999.0])
def test_rate_that_does_not_divide_physics_rate_is_refused(rate: float) -> None:
    config = make_config()
    with pytest.raises(SimulationError, match='output rate'):
        simulate(config, Profile.constant('torque', 0.01), 1.0, rate_hz=rate)


def test_rate_error_names_rates_that_work() -> None:
    with pytest.raises(SimulationError) as info:
        simulate(make_config(), None, 1.0, rate_hz=300.0)
    assert 'physics_rate = 1000.0 Hz' in str(info.value)
    assert '500' in str(info.value)


@pytest.mark.parametrize('duration_s, rows', [(0.0, 1), (0.1, 11), (0.105, 11), (0.3, 31)])
def test_last_row_is_the_last_multiple_of_the_period_within_duration(duration_s: float,
                                                                       rows: int) -> None:
    assert len(list(simulate(make_config(), None, duration_s))) == rows


@pytest.mark.parametrize('duration_s', [-1.0, math.nan, math.inf])
def test_bad_duration_is_refused(duration_s: float) -> None:
    with pytest.raises(SimulationError, match='duration'):
        simulate(make_config(), None, duration_s)


@pytest.mark.parametrize('torque_nm, w0', [(0.05, 0.0), (-0.02, 30.0), (0.0, -5.0)])
def test_ideal_constant_torque_speed_is_linear(torque_nm: float, w0: float) -> None:
    config = make_config(wheel__initial_speed=w0)
    rows = list(simulate(config, Profile.constant('torque', torque_nm), duration_s=3.0,
                         rate_hz=20.0))
    t = column(rows, 'time')
    np.testing.assert_allclose(column(rows, 'speed'), w0 + torque_nm * t / INERTIA,
                               rtol=1e-12, atol=1e-12)
    # Angle, wrapped: θ = ω0 t + ½ α t² (the core integrates it exactly for a constant torque).
    theta = w0 * t + 0.5 * torque_nm / INERTIA * t * t
    expected = np.array([wrap_angle(x) for x in theta])
    diff = np.angle(np.exp(1j * (column(rows, 'angle') - expected)))
    np.testing.assert_allclose(diff, 0.0, atol=1e-9)
    assert np.all(column(rows, 'angle') >= -math.pi) and np.all(column(rows, 'angle') < math.pi)
    # The reaction torque of every row after the first is −τ â.
    np.testing.assert_allclose(vec(rows, 'reaction_torque')[1:],
                               np.tile([0.0, 0.0, -torque_nm], (len(rows) - 1, 1)),
                               rtol=1e-9, atol=1e-15)


def test_reaction_torque_times_period_is_minus_delta_momentum() -> None:
    config = seed_config(friction__viscous=1e-5, motor__ripple=0.05, motor__cogging=1e-4,
                         wheel__axis=[0.3, -0.5, 0.8])
    profile = Profile('torque', (0.0, 0.337, 0.6), (0.05, -0.03, 0.0))
    rows = list(simulate(config, profile, duration_s=1.0, rate_hz=50.0))
    h = vec(rows, 'momentum')
    tau = vec(rows, 'reaction_torque')
    period_s = 1.0 / 50.0
    np.testing.assert_allclose(tau[1:] * period_s, -(h[1:] - h[:-1]), rtol=0.0,
                               atol=1e-15 * np.abs(h).max())
    # Over the run: Σ τ T = −ΔH (doc/model.md §6 case 7).
    np.testing.assert_allclose(tau.sum(axis=0) * period_s, -(h[-1] - h[0]), atol=1e-13)


def test_reaction_torque_equals_the_cores_average_without_profile_changes() -> None:
    config = seed_config(friction__viscous=1e-5, friction__static=0.003, motor__ripple=0.1,
                         motor__cogging=2e-4, wheel__initial_speed=-3.0)
    rate_hz = 40.0
    n = steps_per_row(config, rate_hz)
    rows = list(simulate(config, Profile.constant('torque', 0.04), 0.5, rate_hz=rate_hz))
    wheel = Wheel(config)
    wheel.set_command('torque', 0.04)
    for row in rows[1:]:
        out = wheel.advance(n)
        assert out.time_s == pytest.approx(row['time'], abs=1e-12)
        assert row['speed'] == out.speed_rad_s
        np.testing.assert_allclose([row[f'reaction_torque_{a}'] for a in 'xyz'],
                                   out.reaction_torque_body, rtol=1e-12, atol=1e-17)
        np.testing.assert_allclose([row[f'wrench_torque_{a}'] for a in 'xyz'],
                                   out.wrench_torque_body, rtol=1e-12, atol=1e-17)
        np.testing.assert_allclose([row[f'imbalance_force_{a}'] for a in 'xyz'],
                                   out.imbalance_force_body, rtol=0.0, atol=0.0)


def test_row_split_by_a_profile_change_averages_over_the_whole_row() -> None:
    # Physics 1000 Hz, rows every 20 ms: τ1 for 15 steps, then τ2 for 5 steps in row 1.
    tau1, tau2 = 0.03, -0.01
    config = make_config()
    rows = list(simulate(config, Profile('torque', (0.0, 0.015), (tau1, tau2)), 0.04,
                         rate_hz=50.0))
    assert rows[1]['reaction_torque_z'] == pytest.approx(-(15 * tau1 + 5 * tau2) / 20, rel=1e-12)
    assert rows[2]['reaction_torque_z'] == pytest.approx(-tau2, rel=1e-12)
    assert rows[1]['speed'] == pytest.approx((0.015 * tau1 + 0.005 * tau2) / INERTIA, rel=1e-12)


# ------------------------------------------------------------------- profile semantics
def test_profile_values_are_held_until_the_next_time() -> None:
    times = (0.1, 0.3, 0.5)
    values = (0.01, -0.02, 0.0)
    config = make_config()
    rows = list(simulate(config, Profile('torque', times, values), 0.8, rate_hz=100.0))

    def speed_at(t: float) -> float:
        edges = (*times, math.inf)
        return sum(v * max(0.0, min(t, edges[i + 1]) - edges[i])
                   for i, v in enumerate(values)) / INERTIA

    for row in rows:
        assert row['speed'] == pytest.approx(speed_at(row['time']), rel=1e-12, abs=1e-12)
        t = row['time']
        held = [v for tp, v in zip(times, values, strict=True) if tp < t - 1e-12]
        assert row['mode'] == ('torque' if held else 'idle')
        if held:
            assert row['command'] == held[-1]


def test_idle_before_the_first_time_coasts_on_friction() -> None:
    w0 = 2.0  # rad/s; Coulomb deceleration τ_c / I ≈ 0.0645 rad/s²
    config = make_config('near_ideal', friction__coulomb=COULOMB, wheel__initial_speed=w0)
    rows = list(simulate(config, Profile('torque', (1.0,), (0.05,)), 2.0, rate_hz=10.0))
    for row in rows:
        t = row['time']
        if t <= 1.0:
            assert row['mode'] == 'idle'
            assert row['speed'] == pytest.approx(w0 - COULOMB * t / INERTIA, rel=1e-12)
        else:
            w1 = w0 - COULOMB * 1.0 / INERTIA
            expected = w1 + (0.05 - COULOMB) * (t - 1.0) / INERTIA
            assert row['mode'] == 'torque'
            assert row['speed'] == pytest.approx(expected, rel=1e-12)


def test_no_profile_leaves_the_wheel_idle() -> None:
    config = make_config('near_ideal', friction__coulomb=COULOMB, wheel__initial_speed=0.1)
    rows = list(simulate(config, None, 3.0))
    t_stop = 0.1 * INERTIA / COULOMB  # 1.55 s, doc/model.md §6 case 3 (Coulomb only)
    for row in rows:
        expected = max(0.0, 0.1 - COULOMB * row['time'] / INERTIA)
        assert row['speed'] == pytest.approx(expected, abs=1e-12)
        assert row['mode'] == 'idle'
    assert all(r['speed'] == 0.0 for r in rows if r['time'] > t_stop)


def test_profile_time_between_physics_steps_applies_at_the_next_step() -> None:
    # 10.5 ms at 1000 Hz takes effect at step 11 (11 ms).
    config = make_config()
    rows = list(simulate(config, Profile('torque', (0.0105,), (0.031,)), 0.02, rate_hz=100.0))
    assert rows[1]['speed'] == 0.0
    assert rows[2]['speed'] == pytest.approx(0.009, rel=1e-12)  # τ/I · (20 − 11) ms


def test_profile_time_on_a_step_up_to_rounding_applies_at_that_step() -> None:
    config = make_config()
    t = 0.1 + 0.2  # 0.30000000000000004: meant as step 300
    rows = list(simulate(config, Profile('torque', (t,), (0.031,)), 0.31, rate_hz=100.0))
    assert rows[-1]['speed'] == pytest.approx(0.01, rel=1e-9)


def test_speed_profile_drives_the_speed_loop() -> None:
    config = seed_config()
    rows = list(simulate(config, Profile('speed', (0.0, 10.0), (20.0, -20.0)), 20.0,
                         rate_hz=10.0))
    by_time = {round(r['time'], 6): r for r in rows}
    assert by_time[10.0]['speed'] == pytest.approx(20.0, abs=0.05)
    assert by_time[20.0]['speed'] == pytest.approx(-20.0, abs=0.05)
    assert by_time[10.0]['mode'] == 'speed'


# ------------------------------------------------------------------- models, motor, bus voltage
def test_current_and_bus_power_are_zero_without_a_motor() -> None:
    for model in ('ideal', 'near_ideal'):
        rows = list(simulate(make_config(model), Profile.constant('torque', 0.05), 0.5))
        assert all(r['current'] == 0.0 and r['bus_power'] == 0.0 for r in rows)


@pytest.mark.parametrize('mode', ['current', 'speed'])
def test_current_or_speed_commands_need_the_proposed_model(mode: str) -> None:
    with pytest.raises(SimulationError, match='proposed model'):
        simulate(make_config('near_ideal'), Profile.constant(mode, 1.0), 1.0)


def test_current_command_gives_kt_times_current() -> None:
    config = seed_config(friction__coulomb=0.0, imbalance__static=0.0)
    rows = list(simulate(config, Profile.constant('current', 1.0), 1.0))
    kt = config.motor.torque_constant
    assert rows[-1]['current'] == 1.0
    assert rows[-1]['speed'] == pytest.approx(kt * 1.0 / INERTIA, rel=1e-12)
    p = config.motor.quiescent_power + config.motor.resistance + \
        config.motor.back_emf_constant * rows[-1]['speed']
    assert rows[-1]['bus_power'] == pytest.approx(p, rel=1e-12)


def test_bus_voltage_replaces_the_parameter() -> None:
    config = seed_config()
    stalled = list(simulate(config, Profile.constant('torque', 0.05), 0.5, bus_voltage_v=0.0))
    assert all(r['bus_voltage'] == 0.0 and r['speed'] == 0.0 for r in stalled)  # no drive
    driven = list(simulate(config, Profile.constant('torque', 0.05), 0.5, bus_voltage_v=12.0))
    assert all(r['bus_voltage'] == 12.0 for r in driven)
    assert driven[-1]['speed'] == pytest.approx((0.05 - COULOMB) * 0.5 / INERTIA, rel=1e-9)


@pytest.mark.parametrize('voltage_v', [-1.0, math.nan])
def test_bad_bus_voltage_is_refused(voltage_v: float) -> None:
    with pytest.raises(SimulationError, match='bus voltage'):
        simulate(seed_config(), None, 1.0, bus_voltage_v=voltage_v)


# ------------------------------------------------------------------- profile files
def write(tmp_path: Path, text: str, name: str = 'profile.csv') -> Path:
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return path


def test_read_profile_accepts_comments_extra_columns_and_any_order(tmp_path: Path) -> None:
    path = write(tmp_path, '# a comment\nvalue,note,time\n0.01,up,0.0\n\n-0.01,down,1.5\n')
    profile = read_profile(path, 'current')
    assert profile == Profile('current', (0.0, 1.5), (0.01, -0.01))


@pytest.mark.parametrize('text, message', [
    ('t,value\n0,1\n', 'lacks column'),
    ('time\n0\n', 'lacks column'),
    ('', 'lacks column'),
    ('time,value\n', 'no data rows'),
    ('time,value\n0.0,1.0\n1.0,x\n', 'expected numbers'),
    ('time,value\n0.0,1.0\n2.0\n', 'expected numbers'),
    ('time,value\n0.0,nan\n', 'finite'),
    ('time,value\ninf,1.0\n', 'finite'),
    ('time,value\n1.0,1.0\n0.5,2.0\n', 'strictly increasing'),
    ('time,value\n1.0,1.0\n1.0,2.0\n', 'strictly increasing'),
])
def test_bad_profiles_are_refused_with_a_message(tmp_path: Path, text: str,
                                                 message: str) -> None:
    path = write(tmp_path, text)
    with pytest.raises(SimulationError, match=message) as info:
        read_profile(path)
    assert str(path) in str(info.value)


def test_missing_profile_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SimulationError, match='cannot read profile'):
        read_profile(tmp_path / 'nope.csv')


def test_unknown_profile_mode_is_refused() -> None:
    with pytest.raises(SimulationError, match='mode'):
        Profile('voltage', (0.0,), (1.0,))


# ------------------------------------------------------------------- progress bar
class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_is_quiet_off_a_terminal() -> None:
    stream = io.StringIO()
    bar = ProgressBar(stream, delay_s=0.0)
    for k in range(1, 11):
        bar(k, 10)
    bar.close()
    assert stream.getvalue() == ''


def test_progress_bar_draws_on_a_terminal_and_ends_its_line() -> None:
    stream = FakeTerminal()
    bar = ProgressBar(stream, delay_s=0.0)
    rows = simulate(make_config(), None, 0.5, progress=bar)
    assert len(list(rows)) == 51
    bar.close()
    text = stream.getvalue()
    assert '100.0%' in text and text.endswith('\n') and text.count('\n') == 1


def test_progress_bar_waits_for_long_runs() -> None:
    stream = FakeTerminal()
    bar = ProgressBar(stream, delay_s=60.0)
    for k in range(1, 11):
        bar(k, 10)
    bar.close()
    assert stream.getvalue() == ''
