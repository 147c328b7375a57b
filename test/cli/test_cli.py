"""Tests of the rw-ros command line: simulate, plot and demo; their files, messages, statuses."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rw_ros.cli import DEMO_PROFILE, main
from rw_ros.offline.simulate import COLUMNS

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
INERTIA = 0.031  # kg·m²

IDEAL_YAML = """\
/**:
  ros__parameters:
    model: ideal
    publish_rate: 100.0
    physics_rate: 1000.0
    wheel:
      inertia: 0.031
"""

# Two sections: every node gets the first; /rw1/wheel_node also gets the second, merged after.
TWO_NODES_YAML = IDEAL_YAML + """\
/rw1/wheel_node:
  ros__parameters:
    wheel:
      inertia: 0.062
"""


@pytest.fixture
def params(tmp_path: Path) -> Path:
    path = tmp_path / 'ideal.yaml'
    path.write_text(IDEAL_YAML, encoding='utf-8')
    return path


def read_rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline='') as f:
        return list(csv.DictReader(f))


def simulate_args(params: Path, out: Path, *extra: str) -> list[str]:
    return ['simulate', '--params-file', str(params), '--duration', '1.0', '--out', str(out),
            *extra]


# ------------------------------------------------------------------- simulate
def test_simulate_writes_the_csv_of_a_constant_torque(params: Path, tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--torque', '0.031')) == 0
    with out.open(newline='') as f:
        assert tuple(next(csv.reader(f))) == COLUMNS
    rows = read_rows(out)
    assert len(rows) == 101  # time 0, then every 1/publish_rate to 1 s
    assert float(rows[0]['time']) == 0.0 and float(rows[0]['speed']) == 0.0
    for k, row in enumerate(rows):
        assert float(row['time']) == k / 100.0
        assert float(row['speed']) == pytest.approx(k / 100.0, rel=1e-12)  # τ t / I, τ = I
    assert capsys.readouterr().err == ''


def test_simulate_rate_and_plot_options(params: Path, tmp_path: Path) -> None:
    out, png = tmp_path / 'run.csv', tmp_path / 'run.png'
    assert main(simulate_args(params, out, '--torque', '0.01', '--rate', '20',
                              '--plot', str(png))) == 0
    assert len(read_rows(out)) == 21
    assert png.read_bytes().startswith(PNG_SIGNATURE)


def test_simulate_profile_drives_the_mode(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    params = tmp_path / 'seed.yaml'
    params.write_text(IDEAL_YAML.replace('model: ideal', 'model: proposed'), encoding='utf-8')
    profile = tmp_path / 'profile.csv'
    profile.write_text('time,value\n0.5,2.0\n', encoding='utf-8')
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--mode', 'current', '--profile', str(profile))) == 0
    rows = read_rows(out)
    assert {r['mode'] for r in rows if float(r['time']) <= 0.5} == {'idle'}
    assert {r['mode'] for r in rows if float(r['time']) > 0.5} == {'current'}
    assert float(rows[-1]['current']) == 2.0


def test_simulate_to_stdout(params: Path, capsys: pytest.CaptureFixture) -> None:
    args = ['simulate', '--params-file', str(params), '--duration', '0.02', '--idle',
            '--out', '-']
    assert main(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == ','.join(COLUMNS) and len(lines) == 4


@pytest.mark.parametrize('node, inertia', [
    ('/wheel_node', 0.031), ('/rw1/wheel_node', 0.062), ('rw1/wheel_node', 0.062),
    ('/rw2/wheel_node', 0.031),
])
def test_simulate_node_picks_its_sections(tmp_path: Path, node: str, inertia: float) -> None:
    params = tmp_path / 'two.yaml'
    params.write_text(TWO_NODES_YAML, encoding='utf-8')
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--torque', '0.031', '--node', node)) == 0
    assert float(read_rows(out)[-1]['speed']) == pytest.approx(0.031 / inertia, rel=1e-12)


def test_simulate_bus_voltage(tmp_path: Path) -> None:
    params = tmp_path / 'p.yaml'
    params.write_text(IDEAL_YAML.replace('model: ideal', 'model: proposed'), encoding='utf-8')
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--torque', '0.01', '--bus-voltage', '0.0')) == 0
    rows = read_rows(out)
    assert {float(r['bus_voltage']) for r in rows} == {0.0}
    assert {float(r['speed']) for r in rows} == {0.0}  # no voltage, no drive


# ------------------------------------------------------------------- argument errors
def error_of(argv: list[str], capsys: pytest.CaptureFixture) -> str:
    """Run rw-ros, expect exit status 2 and one message; return stderr."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip() and 'Traceback' not in err
    return err


def test_rate_that_does_not_divide_physics_rate(params: Path, tmp_path: Path,
                                                capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / 'run.csv'
    err = error_of(simulate_args(params, out, '--torque', '0.01', '--rate', '300'), capsys)
    assert 'output rate 300.0 Hz' in err and 'physics_rate = 1000.0 Hz' in err
    assert not out.exists()


@pytest.mark.parametrize('text, message', [
    ('t,v\n0.0,1.0\n', 'lacks column(s) time, value'),
    ('time,value\n1.0,0.0\n0.5,0.0\n', 'strictly increasing'),
    ('time,value\n0.0,nan\n', 'finite'),
])
def test_bad_profile(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture, text: str,
                     message: str) -> None:
    profile = tmp_path / 'profile.csv'
    profile.write_text(text, encoding='utf-8')
    err = error_of(simulate_args(params, tmp_path / 'o.csv', '--profile', str(profile)), capsys)
    assert message in err


def test_a_bad_value_late_in_a_profile_leaves_no_csv(params: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture) -> None:
    """The whole profile is validated before the first row: no partial CSV (issue 11)."""
    profile = tmp_path / 'profile.csv'
    profile.write_text('time,value\n0.0,0.01\n0.5,1e12\n', encoding='utf-8')
    out = tmp_path / 'o.csv'
    err = error_of(simulate_args(params, out, '--profile', str(profile)), capsys)
    assert 'beyond' in err and '0.5 s' in err
    assert not out.exists()


def test_simulate_scenario(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """--scenario alone: the timeline's command and fault, faults named in the CSV."""
    scenario = tmp_path / 's.yaml'
    scenario.write_text('- {time: 0.0, command: torque, value: 0.031}\n'
                        '- {time: 0.5, fault: seized, value: true}\n', encoding='utf-8')
    out = tmp_path / 'o.csv'
    assert main(simulate_args(params, out, '--scenario', str(scenario))) == 0
    rows = read_rows(out)
    assert float(rows[10]['speed']) == pytest.approx(0.1, rel=1e-12)
    assert float(rows[-1]['speed']) == 0.0 and rows[-1]['faults'] == 'seized'
    scenario.write_text('- {time: 0.5, fault: seized, clear: true}\n', encoding='utf-8')
    err = error_of(simulate_args(params, tmp_path / 'p.csv', '--scenario', str(scenario)), capsys)
    assert 'fault.seized cleared, but it is not set' in err


def test_missing_files(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    missing = tmp_path / 'missing.yaml'
    err = error_of(simulate_args(missing, tmp_path / 'o.csv', '--torque', '0.0'), capsys)
    assert 'cannot read params file' in err and str(missing) in err
    err = error_of(simulate_args(params, tmp_path / 'o.csv', '--profile',
                                 str(tmp_path / 'p.csv')), capsys)
    assert 'cannot read profile' in err


def test_bad_parameter_names_name_value_and_rule(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture) -> None:
    params = tmp_path / 'bad.yaml'
    params.write_text(IDEAL_YAML.replace('inertia: 0.031', 'inertia: -1.0'), encoding='utf-8')
    err = error_of(simulate_args(params, tmp_path / 'o.csv', '--torque', '0.0'), capsys)
    assert "'wheel.inertia'" in err and '-1.0' in err


def test_no_matching_section(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    params = tmp_path / 'other.yaml'
    params.write_text(IDEAL_YAML.replace('/**:', '/rw1/wheel_node:'), encoding='utf-8')
    err = error_of(simulate_args(params, tmp_path / 'o.csv', '--torque', '0.0'), capsys)
    assert "no section matches node '/wheel_node'" in err


@pytest.mark.parametrize('extra, message', [
    (['--torque', '0.1', '--mode', 'speed'], '--torque sets mode torque'),
    (['--current', '1.0'], 'proposed model'),
    (['--torque', 'nan'], 'finite'),
    (['--torque', 'x'], 'not a number'),
    ([], 'one of the arguments'),
    (['--torque', '0.1', '--speed', '1.0'], 'not allowed with'),
    (['--torque', '0.1', '--bus-voltage', '-3.0'], 'bus voltage'),
])
def test_bad_command_arguments(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
                               extra: list[str], message: str) -> None:
    assert message in error_of(simulate_args(params, tmp_path / 'o.csv', *extra), capsys)


def test_negative_duration(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    argv = ['simulate', '--params-file', str(params), '--duration', '-1.0', '--torque', '0.0',
            '--out', str(tmp_path / 'o.csv')]
    assert 'duration' in error_of(argv, capsys)


def test_errors_from_the_console_have_no_traceback(params: Path, tmp_path: Path,
                                                   repo_root: Path) -> None:
    """As a process: exit status 2, one line on stderr, nothing from a progress bar."""
    env = {**os.environ, 'PYTHONPATH': os.pathsep.join(
        [str(repo_root), *filter(None, [os.environ.get('PYTHONPATH')])])}
    base = [sys.executable, '-m', 'rw_ros.cli', 'simulate', '--params-file', str(params),
            '--torque', '0.01', '--out', str(tmp_path / 'o.csv')]
    bad = subprocess.run([*base, '--duration', '1.0', '--rate', '7'], capture_output=True,
                         text=True, timeout=60, env=env)
    assert bad.returncode == 2
    assert bad.stderr.count('\n') == 1 and 'Traceback' not in bad.stderr
    good = subprocess.run([*base, '--duration', '200.0'], capture_output=True, text=True,
                          timeout=120, env=env)
    assert good.returncode == 0, good.stderr
    assert good.stderr == ''  # a long run, but stderr is not a terminal: no progress bar


# ------------------------------------------------------------------- plot
def test_plot_writes_a_png(params: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out, png = tmp_path / 'run.csv', tmp_path / 'run.png'
    assert main(simulate_args(params, out, '--torque', '0.01')) == 0
    assert main(['plot', str(out), '--out', str(png)]) == 0
    assert png.read_bytes().startswith(PNG_SIGNATURE)
    assert str(png) in capsys.readouterr().out


def test_plot_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    png = tmp_path / 'x.png'
    assert 'cannot read' in error_of(['plot', str(tmp_path / 'none.csv'), '--out', str(png)],
                                     capsys)
    bag = tmp_path / 'bag'
    bag.mkdir()
    assert 'bag' in error_of(['plot', str(bag), '--out', str(png)], capsys)
    assert not png.exists()


def test_plot_of_a_bag_with_spectrum(params: Path, tmp_path: Path,
                                     capsys: pytest.CaptureFixture) -> None:
    bag, png = tmp_path / 'run', tmp_path / 'run.png'
    assert main(simulate_args(params, bag, '--torque', '0.01', '--node', '/rw2/wheel_node')) == 0
    assert f'wrote {bag} (bag, 101 cycles)' in capsys.readouterr().out
    assert main(['plot', str(bag), '--out', str(png), '--wheel', '/rw2', '--spectrum']) == 0
    out = capsys.readouterr().out
    assert str(png) in out and str(tmp_path / 'run_spectrum.png') in out
    assert (tmp_path / 'run_spectrum.png').read_bytes().startswith(PNG_SIGNATURE)
    assert "no wheel '/rw1'" in error_of(['plot', str(bag), '--out', str(png), '--wheel', '/rw1'],
                                         capsys)


def test_simulate_csv_never_prints_negative_zero(tmp_path: Path) -> None:
    path = tmp_path / 'neg.yaml'
    path.write_text(IDEAL_YAML, encoding='utf-8')
    out = tmp_path / 'neg.csv'
    assert main(['simulate', '--params-file', str(path), '--duration', '0.5', '--torque',
                 '-0.01', '--out', str(out)]) == 0
    assert '-0.0,' not in out.read_text() and not out.read_text().count(',-0.0\n')


def test_simulate_to_a_closed_pipe_ends_quietly(params: Path) -> None:
    proc = subprocess.run(
        f'{sys.executable} -m rw_ros.cli simulate --params-file {params} --duration 100 '
        '--torque 0.01 --out - | head -n 3', shell=True, capture_output=True, text=True,
        timeout=120)
    assert proc.stdout.count('\n') == 3
    assert proc.stderr == ''


def test_record_usage_errors(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    # the usage shows that one of --out and --repair is needed, and the error says so
    err = error_of(['record'], capsys)
    assert '(--out DIR | --repair DIR)' in err
    assert 'rw-ros record: error: one of the arguments --out --repair is required' in err
    assert 'exists already' in error_of(['record', '--out', str(tmp_path)], capsys)
    assert 'not a bag written by rw-ros record' in error_of(
        ['record', '--repair', str(tmp_path)], capsys)


# ------------------------------------------------------------------- demo
def test_demo_simulates_the_seed_case(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    out_dir = tmp_path / 'demo'
    assert main(['demo', '--seed', '--out-dir', str(out_dir)]) == 0
    printed = capsys.readouterr().out
    csv_path, png_path = out_dir / 'seed_2015.csv', out_dir / 'seed_2015.png'
    assert str(csv_path) in printed and str(png_path) in printed
    assert png_path.read_bytes().startswith(PNG_SIGNATURE)
    rows = read_rows(csv_path)
    speed = {round(float(r['time']), 6): float(r['speed']) for r in rows}
    (t0, tau_up), (t1, _), (t2, tau_down) = DEMO_PROFILE
    coulomb = 0.002  # N·m, the seed test case
    w1 = (tau_up - coulomb) * (t1 - t0) / INERTIA  # spin-up (doc/model.md §6 case 2)
    assert speed[t1] == pytest.approx(w1, rel=1e-9)
    w2 = w1 - coulomb * (t2 - t1) / INERTIA  # coast on Coulomb friction
    assert speed[t2] == pytest.approx(w2, rel=1e-9)
    assert min(speed.values()) < -0.5 * w1  # reversed
    # The profile it prints for rw-ros simulate is the one it ran.
    assert (out_dir / 'seed_2015_profile.csv').read_text().splitlines()[0] == 'time,value'


def test_demo_without_simulation(capsys: pytest.CaptureFixture, tmp_path: Path) -> None:
    assert main(['demo', '--no-simulation', '--out-dir', str(tmp_path / 'd')]) == 0
    assert 'rw_ros' in capsys.readouterr().out
    assert not (tmp_path / 'd').exists()


def test_help_lists_the_subcommands(capsys: pytest.CaptureFixture) -> None:
    assert main(['--help']) == 0
    out = capsys.readouterr().out
    for command in ('simulate', 'plot', 'demo'):
        assert command in out
    # record and launch run through ROS: the help does not call the whole program ROS-free
    listed = {line.split()[0]: line for line in out.splitlines() if line.startswith('    ')}
    assert '(ROS)' in listed['record'] and '(ROS)' in listed['launch']
    assert '(ROS)' not in listed['simulate'] + listed['loop'] + listed['plot']
    assert 'command line without ROS' not in out


@pytest.mark.parametrize('verb', ['simulate', 'loop'])
def test_an_unknown_option_is_reported_by_its_verb(params: Path, tmp_path: Path, verb: str,
                                                   capsys: pytest.CaptureFixture) -> None:
    """`--torqe` is an error of `rw-ros simulate`, with its usage, not of `rw-ros`."""
    argv = [verb, '--params-file', str(params), '--duration', '1', '--torqe', '0.1']
    err = error_of(argv + (['--out', str(tmp_path / 'o.csv')] if verb == 'simulate' else []),
                   capsys)
    assert f'usage: rw-ros {verb} ' in err
    assert f'rw-ros {verb}: error: unrecognized arguments: --torqe 0.1' in err


def test_simulate_warns_of_an_unstable_speed_loop(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture) -> None:
    """Speed mode on a small wheel with the seed's gains: a warning, and the run still done."""
    params = tmp_path / 'small.yaml'
    params.write_text(IDEAL_YAML.replace('model: ideal', 'model: proposed')
                      .replace('inertia: 0.031', 'inertia: 0.0001'), encoding='utf-8')
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--torque', '0.001')) == 0
    assert 'warning' not in capsys.readouterr().err  # no speed loop in torque mode
    assert main(simulate_args(params, out, '--speed', '1.0')) == 0
    err = capsys.readouterr().err
    assert 'warning' in err and 'speed_control.kp' in err and 'wheel.inertia' in err
    assert out.exists()


def test_simulate_warns_when_ripple_is_under_sampled(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture) -> None:
    """Cogging at 36/rev up to V/K_e ≈ 966 rad/s needs about 11 kHz: a warning at 1 kHz."""
    params = tmp_path / 'cogging.yaml'
    params.write_text(IDEAL_YAML.replace('model: ideal', 'model: proposed')
                      + '    motor:\n      cogging: 0.001\n', encoding='utf-8')
    out = tmp_path / 'run.csv'
    assert main(simulate_args(params, out, '--idle')) == 0
    err = capsys.readouterr().err
    assert 'warning' in err and 'physics_rate' in err and 'motor.cogging' in err
    params.write_text(params.read_text(encoding='utf-8').replace('physics_rate: 1000.0',
                                                                 'physics_rate: 20000.0'),
                      encoding='utf-8')
    assert main(simulate_args(params, out, '--idle')) == 0
    assert 'warning' not in capsys.readouterr().err


def test_the_demo_shows_commands_as_they_can_be_typed_here(tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    """`rw-ros` only when PATH finds this script; else its path, as `make demo` runs it."""
    from rw_ros.cli import command_name

    script = tmp_path / 'venv' / 'bin' / 'rw-ros'
    script.parent.mkdir(parents=True)
    script.write_text('#!/bin/sh\n')
    script.chmod(0o755)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv('PATH', '/nonexistent')
    assert command_name(str(script)) == 'venv/bin/rw-ros'
    monkeypatch.setenv('PATH', str(script.parent))
    assert command_name(str(script)) == 'rw-ros'
    assert command_name('/some/where/cli.py').endswith(' -m rw_ros.cli')
