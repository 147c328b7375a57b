"""A campaign's draws (issue 24): their statistics, reproducibility, checks; a run's figures."""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.stats import truncnorm

from rw_ros.model.wheel.inputs import ParameterInput
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.offline.campaign.draws import as_recorded, dispersed_setup, draw_run
from rw_ros.offline.campaign.figures import run_one
from rw_ros.offline.campaign.spec import load_campaign
from rw_ros.offline.loop import ClosedLoop, WheelEvent, load_loop
from rw_ros.params.errors import ParameterError

REPO = Path(__file__).resolve().parents[2]
PYRAMID = REPO / 'config' / 'closed_loop.yaml'
N = 2000
"""Draws per statistic: a mean is within 4 standard errors of its law's but 1 time in 16 000 (the
draws are seeded, so a pass is a pass for good; the bound says a pass is not luck)."""

DISPERSIONS = [
    {'node': '/spacecraft_node', 'parameter': 'inertia', 'index': [0, 4], 'distribution':
     'normal', 'std': 0.05, 'apply': 'scale'},
    {'node': 'wheels', 'per_wheel': True, 'parameter': 'friction.coulomb',
     'distribution': 'uniform', 'low': 0.001, 'high': 0.0025},
    {'node': '/rw1/wheel_node', 'parameter': 'friction.viscous', 'distribution':
     'truncated_normal', 'mean': 1e-6, 'std': 1e-6, 'low': 0.5e-6, 'high': 3e-6},
    {'node': 'wheels', 'parameter': 'sensor.speed_noise', 'distribution': 'choice',
     'values': [0.0, 0.01, 0.02], 'weights': [2, 1, 1]},
    {'node': 'wheels', 'per_wheel': True, 'parameter': 'wheel.axis', 'distribution':
     'rotation', 'std_deg': 0.2},
    {'node': 'wheels', 'distribution': 'failure', 'fault': 'seized', 'probability': 0.25,
     'time': [1.0, 3.0]},
]


def campaign(tmp_path: Path, dispersions: list, duration: float = 4.0, **top) -> Path:
    """A campaign file on the pyramid slew."""
    path = tmp_path / 'c.yaml'
    doc = {'params_file': str(PYRAMID), 'duration': duration, 'seed': 11, 'runs': 4,
           'dispersions': dispersions, **top}
    path.write_text(yaml.safe_dump(doc), encoding='utf-8')
    return path


@pytest.fixture(scope='module')
def draws(tmp_path_factory: pytest.TempPathFactory) -> tuple[list, object]:
    spec = load_campaign(campaign(tmp_path_factory.mktemp('c'), DISPERSIONS), 0.01)
    return [draw_run(spec, k) for k in range(N)], spec


def within(values: np.ndarray, mean: float, std: float) -> bool:
    """The sample mean is within 4 standard errors of `mean`."""
    return abs(values.mean() - mean) < 4.0 * std / math.sqrt(len(values))


def column(draws: list, name: str) -> np.ndarray:
    return np.array([d.values[name] for d in draws], dtype=float)


def test_normal_and_uniform_have_their_mean_and_deviation(draws: tuple) -> None:
    runs, spec = draws
    for k in (0, 4):
        x = column(runs, f'spacecraft.inertia.scale[{k}]')
        assert within(x, 1.0, 0.05) and abs(x.std() / 0.05 - 1.0) < 4.0 / math.sqrt(2 * N)
    base = spec.setup.spacecraft.inertia
    applied = [dispersed_setup(spec, d).spacecraft.inertia for d in runs[:20]]
    assert all(a[0] == base[0] * d.values['spacecraft.inertia.scale[0]'] and a[8] == base[8]
               for a, d in zip(applied, runs, strict=False))
    for wheel in ('rw1', 'rw4'):
        u = column(runs, f'{wheel}.friction.coulomb')
        width = 0.0015
        assert u.min() >= 0.001 and u.max() < 0.0025
        assert within(u, 0.00175, width / math.sqrt(12.0))
        assert abs(u.std() / (width / math.sqrt(12.0)) - 1.0) < 0.05
    # per wheel: independent draws
    assert abs(np.corrcoef(column(runs, 'rw1.friction.coulomb'),
                           column(runs, 'rw2.friction.coulomb'))[0, 1]) < 4.0 / math.sqrt(N)


def test_truncated_normal_stays_in_range_with_the_truncated_mean(draws: tuple) -> None:
    runs, _ = draws
    x = column(runs, 'rw1.friction.viscous')
    a, b = (0.5e-6 - 1e-6) / 1e-6, (3e-6 - 1e-6) / 1e-6
    law = truncnorm(a, b, loc=1e-6, scale=1e-6)
    assert x.min() >= 0.5e-6 and x.max() <= 3e-6
    assert within(x, law.mean(), law.std())
    # the deviation: the sample variance against the truncated law's closed form, within 4 of
    # its standard errors (var(s²) ≈ σ⁴ (κ + 2) / n, κ the law's excess kurtosis)
    var, kurtosis = (float(v) for v in law.stats(moments='vk'))
    assert var < 0.6 * 1e-6 ** 2  # the truncation narrows it: the check tells the two apart
    assert abs(x.var(ddof=1) - var) < 4.0 * var * math.sqrt((kurtosis + 2.0) / len(x))


def test_choice_follows_its_weights_and_a_shared_draw_sets_every_wheel(draws: tuple) -> None:
    runs, spec = draws
    x = column(runs, 'wheels.sensor.speed_noise')
    for value, p in ((0.0, 0.5), (0.01, 0.25), (0.02, 0.25)):
        assert within((x == value).astype(float), p, math.sqrt(p * (1.0 - p)))
    setup = dispersed_setup(spec, runs[0])
    assert {c.sensor.speed_noise for c in setup.wheels.values()} == {x[0]}


def test_misalignment_is_a_small_rotation_of_each_axis(draws: tuple) -> None:
    runs, spec = draws
    rv = column(runs, 'rw3.wheel.axis.rotvec_deg[1]')
    assert within(rv, 0.0, 0.2) and abs(rv.std() / 0.2 - 1.0) < 4.0 / math.sqrt(2 * N)
    nominal = np.array(spec.setup.wheels['/rw3'].wheel.axis)
    for d in runs[:50]:
        axis = np.array(dispersed_setup(spec, d).wheels['/rw3'].wheel.axis)
        vec = np.array([d.values[f'rw3.wheel.axis.rotvec_deg[{j}]'] for j in range(3)])
        # Rodrigues: turned by θ about n, cos(a, R a) = cos θ + (1 - cos θ) (n · a)²
        theta = math.radians(np.linalg.norm(vec))
        n = vec / np.linalg.norm(vec)
        cos = math.cos(theta) + (1.0 - math.cos(theta)) * n.dot(nominal) ** 2
        assert abs(np.linalg.norm(axis) - 1.0) < 1e-12
        assert axis.dot(nominal) == pytest.approx(cos, abs=1e-13)
        assert d.values['rw3.wheel.axis.angle_deg'] == pytest.approx(math.degrees(theta))


def test_a_failure_picks_a_wheel_and_a_time_with_its_probability(draws: tuple) -> None:
    runs, _ = draws
    wheels = [d.values['wheels.fault.seized.wheel'] for d in runs]
    times = column(runs, 'wheels.fault.seized.time_s')
    happened = np.array([w != '' for w in wheels], dtype=float)
    assert within(happened, 0.25, math.sqrt(0.25 * 0.75))
    assert np.isnan(times[happened == 0.0]).all()
    t = times[happened == 1.0]
    assert t.min() >= 1.0 and t.max() <= 3.0 and within(t, 2.0, 2.0 / math.sqrt(12.0))
    picked = [w for w in wheels if w]
    for ns in ('/rw1', '/rw2', '/rw3', '/rw4'):
        assert within(np.array([w == ns for w in picked], float), 0.25, math.sqrt(0.1875))
    for d in runs[:100]:
        w = d.values['wheels.fault.seized.wheel']
        assert list(d.events) == ([WheelEvent(d.values['wheels.fault.seized.time_s'], w,
                                              ParameterInput.of({'fault.seized': True}))]
                                  if w else [])


def test_a_run_draws_from_its_seed_and_id_alone(tmp_path: Path, draws: tuple) -> None:
    """Any order, any other entry added after: run k's draws are the same."""
    runs, spec = draws
    assert draw_run(spec, 17).values == runs[17].values
    more = load_campaign(campaign(tmp_path, [*DISPERSIONS, {
        'node': '/spacecraft_node', 'parameter': 'initial_rate', 'distribution': 'normal',
        'std': 1e-4, 'apply': 'add'}]), 0.01)
    values = draw_run(more, 17).values
    assert {k: v for k, v in values.items() if k in runs[17].values} == runs[17].values
    assert 'spacecraft.initial_rate.add[2]' in values
    other_seed = load_campaign(campaign(tmp_path, DISPERSIONS, seed=12), 0.01)
    assert draw_run(other_seed, 17).values != runs[17].values


NOISY = [{'node': 'wheels', 'parameter': 'motor.torque_noise', 'distribution': 'choice',
          'values': [2e-4]},
         {'node': 'wheels', 'parameter': 'sensor.speed_noise', 'distribution': 'choice',
          'values': [0.01]}]
"""Torque and tachometer noise on every wheel, the same amplitude in every run: what differs
between runs is the noise's realization alone."""


def speeds(spec: object, run_id: int) -> np.ndarray:
    """The wheels' true and measured speeds over 0.2 s of run `run_id` of `spec`."""
    loop = ClosedLoop(dispersed_setup(spec, draw_run(spec, run_id)))
    rows = np.array(list(loop.run(0.2)))
    return rows[:, [i for i, c in enumerate(loop.columns) if c.endswith('speed')]]


def test_every_run_has_its_own_noise_and_a_run_id_gives_the_same(tmp_path: Path) -> None:
    spec = load_campaign(campaign(tmp_path, NOISY), 0.01)
    runs = [draw_run(spec, k) for k in range(200)]
    wheels = [f'rw{i}' for i in range(1, 5)]
    seeds = np.array([[d.values[f'{w}.random_seed'] for w in wheels] for d in runs])
    assert len(set(seeds.ravel().tolist())) == seeds.size, 'a noise seed drawn twice'
    assert (seeds >= 0).all() and (seeds < 2**53).all()
    # the seeds drawn are the wheels' own: the base file's random_seed (0) is not used
    setup = dispersed_setup(spec, runs[3])
    assert [setup.wheels[f'/{w}'].random_seed for w in wheels] == seeds[3].tolist()
    assert draw_run(spec, 3).values == runs[3].values
    # the noise differs run to run (amplitudes alike) and a run id replays its own exactly
    first, second = speeds(spec, 0), speeds(spec, 1)
    assert not np.array_equal(first, second)
    assert np.array_equal(first, speeds(spec, 0))
    quiet = load_campaign(campaign(tmp_path, []), 0.01)
    assert np.array_equal(speeds(quiet, 0), speeds(quiet, 1)), 'no noise, no difference'


def test_a_dispersed_noise_seed_wins_and_leaves_the_other_wheels_seeds(tmp_path: Path) -> None:
    spec = load_campaign(campaign(tmp_path, NOISY), 0.01)
    seeded = load_campaign(campaign(tmp_path, [*NOISY, {
        'node': '/rw2/wheel_node', 'parameter': 'random_seed', 'distribution': 'choice',
        'values': [5, 6]}]), 0.01)
    for k in range(5):
        d, e = draw_run(spec, k), draw_run(seeded, k)
        assert e.values['rw2.random_seed'] in (5, 6)
        assert dispersed_setup(seeded, e).wheels['/rw2'].random_seed == e.values[
            'rw2.random_seed']
        assert [e.values[f'rw{i}.random_seed'] for i in (1, 3, 4)] == [
            d.values[f'rw{i}.random_seed'] for i in (1, 3, 4)]


def test_a_rerun_takes_the_tables_draws_or_refuses(tmp_path: Path) -> None:
    """as_recorded: the row's values are the draw's, or a ValueError names the first that is
    not; a row without noise seeds (a table from before) leaves the base file's seeds."""
    spec = load_campaign(campaign(tmp_path, NOISY), 0.01)
    draw = draw_run(spec, 2)
    assert as_recorded(draw, dict(draw.values)) == draw
    with pytest.raises(ValueError, match=r'rw3.random_seed is \d+ in the table'):
        as_recorded(draw, {**draw.values, 'rw3.random_seed': draw.values['rw3.random_seed'] + 1})
    old = as_recorded(draw, {k: v for k, v in draw.values.items() if 'random_seed' not in k})
    assert not any('random_seed' in k for k in old.values)
    assert {c.random_seed for c in dispersed_setup(spec, old).wheels.values()} == {0}


def test_the_progress_line_shows_runs_done_failed_and_the_rate() -> None:
    """The campaign's progress callback on a bar drawn to a terminal (a stream that says it is
    one, no delay): each line ends with runs done of all, failed and the rate."""
    from rw_ros.cli.campaign import campaign_progress
    from rw_ros.offline.simulate import ProgressBar

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    bar = ProgressBar(stream=stream, delay_s=0.0, label='campaign')
    progress = campaign_progress(bar)
    progress(3, 1, 6, 0.5)    # the first line is drawn at once
    progress(6, 2, 6, 1.234)  # and the last always
    bar.close()
    first, last = stream.getvalue().split('\r')[1:]
    assert first.startswith('campaign [' + '#' * 15 + '-' * 15 + ']  50.0%')
    assert first.endswith(' s left 3/6 runs, 1 failed, 0.50 runs/s ')
    assert last.startswith('campaign [' + '#' * 30 + '] 100.0%')
    assert last.endswith(' 6/6 runs, 2 failed, 1.23 runs/s \n')


@pytest.mark.parametrize('entry, named, allowed', [
    ({'node': '/spacecraft_node', 'parameter': 'inertia', 'distribution': 'gauss'},
     "'dispersions[0].distribution' = 'gauss'", 'one of normal, uniform'),
    ({'node': '/rw9/wheel_node', 'parameter': 'wheel.inertia', 'distribution': 'normal',
      'mean': 0.03, 'std': 0.001}, "'dispersions[0].node' = '/rw9/wheel_node'", '/rw1/wheel'),
    ({'node': 'wheels', 'parameter': 'friction.colomb', 'distribution': 'normal',
      'mean': 0.002, 'std': 0.001}, "'dispersions[0].parameter' = 'friction.colomb'",
     'a parameter of wheel_node'),
    ({'node': 'wheels', 'parameter': 'publish_rate', 'distribution': 'normal',
      'mean': 100.0, 'std': 1.0}, "= 'publish_rate'", 'not one that shapes the loop'),
    ({'node': 'wheels', 'parameter': 'wheel.inertia', 'distribution': 'normal',
      'std': -1.0, 'apply': 'scale'}, "'dispersions[0].std' = -1.0", '>= 0.0'),
    ({'node': 'wheels', 'parameter': 'wheel.inertia', 'distribution': 'uniform',
      'low': 2.0, 'high': 1.0}, "'dispersions[0].high' = 1.0", '> low = 2.0'),
    ({'node': '/spacecraft_node', 'parameter': 'inertia', 'index': [9], 'distribution':
      'normal', 'std': 0.1, 'apply': 'add'}, "'dispersions[0].index' = [9]", 'from 0 to 8'),
    ({'node': 'wheels', 'parameter': 'wheel.inertia', 'distribution': 'rotation',
      'std_deg': 1.0}, "= 'wheel.inertia'", 'a unit 3-vector'),
    ({'node': 'wheels', 'distribution': 'failure', 'fault': 'seized', 'probability': 1.5,
      'time': [0.0, 1.0]}, "'dispersions[0].probability' = 1.5", '<= 1.0'),
    ({'node': 'wheels', 'distribution': 'failure', 'fault': 'seized', 'probability': 0.5,
      'time': [0.0, 99.0]}, "'dispersions[0].time' = [0.0, 99.0]", 'duration = 4.0'),
    ({'node': 'wheels', 'distribution': 'failure', 'fault': 'friction_factor',
      'probability': 0.5, 'time': [0.0, 1.0]}, "'dispersions[0].value' = None", 'a double'),
    ({'node': 'wheels', 'parameter': 'wheel.inertia', 'distribution': 'normal',
      'mean': 0.03, 'stdev': 0.001}, "'dispersions[0].stdev' = 0.001", 'not a key here'),
], ids=['distribution', 'node', 'parameter', 'frozen', 'std', 'range', 'index', 'rotation',
        'probability', 'time', 'fault-value', 'unknown-key'])
def test_a_bad_dispersion_is_refused_naming_key_value_and_rule(
        tmp_path: Path, entry: dict, named: str, allowed: str) -> None:
    with pytest.raises(ParameterError) as info:
        load_campaign(campaign(tmp_path, [entry]), 0.01)
    assert named in str(info.value) and allowed in str(info.value), str(info.value)
    assert str(tmp_path / 'c.yaml') in str(info.value)


def test_a_run_that_raises_is_recorded_as_failed(tmp_path: Path) -> None:
    """A drawn friction the wheel's table refuses fails that run, with the table's message."""
    spec = load_campaign(campaign(tmp_path, [{
        'node': '/rw2/wheel_node', 'parameter': 'friction.coulomb', 'distribution': 'choice',
        'values': [-1.0]}], duration=0.05), 0.01)
    row = run_one(spec, 3)
    assert row['failed'] and row['run_id'] == 3 and row['rw2.friction.coulomb'] == -1.0
    assert "ParameterError: parameter 'friction.coulomb' = -1.0" in row['error']
    assert math.isnan(row['final_error_deg']) and row['settled'] is False


def test_a_seized_wheel_stops_at_its_cycle_and_the_momentum_is_kept() -> None:
    """The event seizes rw2 before the first cycle at or after 0.255 s (0.26 s at 100 Hz):
    its speed is 0 from that cycle on, and the total momentum stays what it was (the body
    takes the wheel's)."""
    base = load_loop(PYRAMID)  # imbalance off: its wrench is the one outer torque
    setup = dataclasses.replace(base, wheels={
        ns: WHEEL.from_flat({'imbalance.enable': False}, base=c) for ns, c in base.wheels.items()})
    event = WheelEvent(0.255, '/rw2', ParameterInput.of({'fault.seized': True}))
    loop = ClosedLoop(setup, events=[event])
    rows = np.array(list(loop.run(0.5)))
    cols = loop.columns
    speed = rows[:, cols.index('rw2_speed')]
    t = rows[:, 0]
    assert np.all(speed[t < 0.265] != 0.0) and np.all(speed[t > 0.265] == 0.0)
    h = rows[:, [cols.index(f'total_momentum_inertial_{a}') for a in 'xyz']]
    assert np.abs(h - h[0]).max() < 1e-9


def test_the_command_refuses_bad_arguments_in_one_line(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    from rw_ros.cli import main

    good = campaign(tmp_path, DISPERSIONS)
    bad = tmp_path / 'bad.yaml'
    bad.write_text(good.read_text(encoding='utf-8').replace('std_deg: 0.2', 'std_deg: -0.2'),
                   encoding='utf-8')
    cases = [
        (['campaign', str(bad)], "'dispersions[4].std_deg' = -0.2"),
        (['campaign', str(good), '--workers', '1', '--scheduler', 'tcp://h:1'],
         '--workers is for the local cluster'),
        (['campaign', 'rerun', str(tmp_path)], 'usage: rw-ros campaign rerun DIR RUN_ID'),
        (['campaign', 'report', str(tmp_path / 'none')], 'holds no campaign table'),
        (['campaign', str(good), '--duration', '200000'], 'over the limit'),
    ]
    for argv, text in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith('rw-ros campaign: error: ') and text in err, err
        assert 'Traceback' not in err
