"""Hostile values, files and arguments for the closed loop and the CLI (issue 19), refused in one
line: the core's bounds in-process, the files and the command line through real processes.
The live loop under hostile messages is test_closed_loop_hostile.py.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from loop_helpers import loop_yaml
from node_helpers import (
    CONTROLLER_MODULE,
    SPACECRAFT_MODULE,
    Probe,
    WheelProcess,
    stop_processes,
    wait_for,
)

from rw_ros.model.attitude import CONTROLLER, AttitudeController, unit_axes
from rw_ros.model.spacecraft import MAX_WHEELS, SPACECRAFT, Spacecraft, unit_quaternion
from rw_ros.nodes.edge import STAMP_AHEAD_TOLERANCE_NS, apply_refusal_status, stamp_refusal
from rw_ros.nodes.loop_conversions import status_array
from rw_ros.nodes.runtime import RefusalCounter
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.loader import rcl_params_text, read_params_file

EYE = [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
SC = {'inertia': EYE, 'wheels': ['/rw1', '/rw2', '/rw3']}
CTL = {'wheels': ['/rw1', '/rw2', '/rw3'], 'wheel_axes': [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
       'wheel_max_torque': [0.5, 0.5, 0.5], 'inertia': EYE}
CONFIG = Path(__file__).resolve().parents[2] / 'config'


def refused(table: object, values: dict, name: str) -> str:
    """The one-line refusal of `values`, which must name `name`."""
    with pytest.raises(ParameterError) as info:
        table.from_flat(values, source='test.yaml')  # type: ignore[attr-defined]
    text = str(info.value)
    assert name in text and '\n' not in text and len(text) < 600, text
    return text


# ------------------------------------------------------------------------------ point 8
@pytest.mark.parametrize('table, base', [(SPACECRAFT, SC), (CONTROLLER, CTL)])
def test_an_inertia_no_rigid_body_has_is_refused(table: object, base: dict) -> None:
    text = refused(table, {**base, 'inertia': [1.0, 0, 0, 0, 1.0, 0, 0, 0, 3.0]}, 'inertia')
    assert 'triangle inequality' in text
    table.from_flat({**base, 'inertia': [1.0, 0, 0, 0, 1.0, 0, 0, 0, 2.0]})  # a thin disc
    refused(table, {**base, 'inertia': [1e300, 0, 0, 0, 1e300, 0, 0, 0, 1e300]}, 'inertia')


def test_twenty_thousand_wheels_are_refused_at_once() -> None:
    wheels = [f'/rw{i}' for i in range(20_000)]
    t0 = time.perf_counter()
    text = refused(SPACECRAFT, {**SC, 'wheels': wheels}, 'wheels')
    assert f'at most {MAX_WHEELS}' in text
    n = MAX_WHEELS + 1
    refused(CONTROLLER, {**CTL, 'wheels': wheels[:n], 'wheel_axes': [1.0, 0.0, 0.0] * n,
                         'wheel_max_torque': [0.5] * n}, 'wheels')
    assert time.perf_counter() - t0 < 30.0  # not the 40 s start of the audit (a loose bound)


def test_launch_refuses_twenty_thousand_wheels_before_starting_any(tmp_path: Path) -> None:
    from rw_ros.live.launch_runner import LaunchError, plan
    path = tmp_path / 'many.yaml'
    wheels = ', '.join(f"'/rw{i}'" for i in range(20_000))
    path.write_text(f'/spacecraft_node:\n  ros__parameters:\n    wheels: [{wheels}]\n')
    with pytest.raises(LaunchError, match=f'at most {MAX_WHEELS}') as info:
        plan(path)
    assert len(str(info.value)) < 300


# ------------------------------------------------------------------------------ points 4, 5, 7
def test_axes_of_1e308_span_three_dimensions() -> None:
    c = CONTROLLER.from_flat({**CTL, 'wheel_axes': [1e308, 0, 0, 0, 1e308, 0, 0, 0, -1e308]})
    np.testing.assert_allclose(c.axes_matrix, np.diag([1.0, 1.0, -1.0]))
    assert np.all(unit_axes([0.0, 0.0, 0.0]) == 0.0)
    refused(CONTROLLER, {**CTL, 'wheel_axes': [1e308, 0, 0, 1e308, 1e-300, 0, 0, 0, 1.0]},
            'wheel_axes')  # the first two are the same direction


@pytest.mark.parametrize('table, base, name', [(SPACECRAFT, SC, 'publish_rate'),
                                               (CONTROLLER, CTL, 'control_rate')])
@pytest.mark.parametrize('rate', [1e-300, 1e300, 0.0])
def test_absurd_rates_are_refused_by_name(table: object, base: dict, name: str,
                                          rate: float) -> None:
    refused(table, {**base, name: rate}, name)


def test_an_absurd_target_is_refused_as_a_parameter_and_as_a_message() -> None:
    c = CONTROLLER.from_flat(CTL)
    with pytest.raises(ParameterError, match='target_attitude'):
        CONTROLLER.replace(c, {'target_attitude': [1e308, 1e308, 0.0, 0.0]})
    ctl = AttitudeController(c)
    for q in ([1e308, 1e308, 0.0, 0.0], [0.0] * 4, [math.nan, 0, 0, 1], [1e-300] * 4):
        assert not ctl.set_target(q), q
    assert ctl.set_target([0.0, 0.0, 2.0, 2.0])  # normalised
    assert unit_quaternion([0.0, 0.0, 2.0, 2.0]) == pytest.approx((0, 0, 0.5 ** 0.5, 0.5 ** 0.5))


def test_the_body_refuses_values_beyond_its_bounds_and_never_turns_non_finite() -> None:
    sc = Spacecraft(SPACECRAFT.from_flat(SC))
    assert not sc.set_external_torque((1e300, 0.0, 0.0))
    assert not sc.wheel_wrench('/rw1', 0.01, (1e300, 0.0, 0.0))
    assert not sc.wheel_momentum('/rw1', 0.01, (0.0, math.inf, 0.0))
    assert sc.state().rejected_messages == 3
    sc._rk4 = lambda *a: ((math.nan,) * 4, (math.nan,) * 3)  # a step that overflowed
    state = sc.advance(0.01)
    assert state.physics_errors == 1 and state.time_s == 0.01
    assert np.all(np.isfinite(state.attitude_xyzw)) and np.all(np.isfinite(state.rate_body_rad_s))


# ------------------------------------------------------------------------------ stamps, status
def test_stamp_rules() -> None:
    now = 10**18
    assert stamp_refusal(now + STAMP_AHEAD_TOLERANCE_NS, now) is None
    assert 'ahead' in stamp_refusal(now + STAMP_AHEAD_TOLERANCE_NS + 1, now)
    assert 'before' in stamp_refusal(now - 1, now, last_ns=now)
    assert stamp_refusal(now, now, last_ns=now) is None


def test_a_node_that_refused_in_the_last_second_is_never_ok() -> None:
    counter = RefusalCounter(logger=None)

    def level() -> tuple[bytes, str]:
        msg = apply_refusal_status(status_array(0, 'n: c', 'hw', DiagnosticStatus.OK, 'ok', []),
                                   counter)
        return msg.status[0].level, msg.status[0].message
    assert level() == (DiagnosticStatus.OK, 'ok')
    counter.refuse('imu', 'x')
    counter.refuse('imu', 'x')
    lvl, text = level()
    assert lvl == DiagnosticStatus.WARN and 'imu 2' in text, text
    counter.refuse('callback', 'ValueError')
    assert level()[0] == DiagnosticStatus.ERROR
    counter._when = {k: t - 1.5 for k, t in counter._when.items()}  # a second and a half ago
    assert level() == (DiagnosticStatus.OK, 'ok')


# ------------------------------------------------------------------------------ files
def test_a_nul_byte_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / 'nul.yaml'
    path.write_bytes(b'/**:\n  ros__parameters:\n    model: ide\x00al\n')
    with pytest.raises(ParamsFileError) as info:
        read_params_file(path)
    assert 'U+0000' in str(info.value) and str(path) in str(info.value)


def test_mixed_integer_and_double_lists_reach_rcl_as_doubles(tmp_path: Path) -> None:
    path = tmp_path / 'mixed.yaml'
    path.write_text('/spacecraft_node:\n  ros__parameters:\n    inertia: [10.5, 0, 0, 0, 10, '
                    "0, 0, 0, 10]\n    wheels: ['/rw1']\n    use_sim_time: true\n")
    text = rcl_params_text(path)
    assert text is not None and '10.0' in text and 'use_sim_time: true' in text
    assert rcl_params_text(CONFIG / 'closed_loop.yaml') is None  # nothing to change: untouched


def _mixed_file(tmp_path: Path) -> Path:
    text = loop_yaml().replace('inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]',
                               'inertia: [10.5, 0, 0, 0, 10, 0, 0, 0, 10]')
    path = tmp_path / 'mixed.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_the_nodes_start_on_a_mixed_list(tmp_path: Path) -> None:
    """rcl refused the file by line number, though rw_ros had accepted it; -p as well."""
    args = ['--params-file', str(_mixed_file(tmp_path)), '-p',
            'inertia:=[10.5, 0, 0, 0, 10, 0, 0, 0, 10]']
    probe = Probe('test_hostile_inputs_probe')
    diagnostics = probe.collect('/diagnostics', DiagnosticArray)
    procs = [WheelProcess(args, tmp_path / f'{i}.log', module=m)
             for i, m in enumerate((SPACECRAFT_MODULE, CONTROLLER_MODULE))]
    try:
        names = ('/spacecraft_node: spacecraft', '/attitude_controller_node: attitude controller')
        assert wait_for(lambda: set(names) <= {s.name for m in diagnostics.snapshot()
                                               for s in m.status}), \
            [p.output() for p in procs]
    finally:
        assert stop_processes(procs) == dict.fromkeys(procs, 0), [p.output() for p in procs]
        probe.close()


@pytest.mark.parametrize('module, name, value', [
    (SPACECRAFT_MODULE, 'publish_rate', '1e-300'), (CONTROLLER_MODULE, 'control_rate', '1e-300'),
    (SPACECRAFT_MODULE, 'inertia', '[1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 3.0]')])
def test_a_node_refuses_an_absurd_value_in_one_line_naming_it(tmp_path: Path, module: str,
                                                              name: str, value: str) -> None:
    proc = WheelProcess(['--params-file', str(_mixed_file(tmp_path)), '-p', f'{name}:={value}'],
                        tmp_path / 'node.log', module=module)
    assert proc.wait(60.0) == 1
    out = proc.output().strip().splitlines()
    assert len(out) == 1 and name in out[0] and 'Overflow' not in out[0], out


# ------------------------------------------------------------------------------ the CLI
def rw_ros(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Run `rw-ros ARGS` as a process."""
    return subprocess.run([sys.executable, '-m', 'rw_ros.cli', *args], capture_output=True,
                          text=True, timeout=timeout)


def test_a_fifo_params_file_is_refused_without_waiting(tmp_path: Path) -> None:
    fifo = tmp_path / 'params.yaml'
    os.mkfifo(fifo)
    run = rw_ros('simulate', '--params-file', str(fifo), '--duration', '1', '--idle', '--out',
                 str(tmp_path / 'x.csv'), timeout=60.0)
    assert run.returncode == 2 and 'not a regular file' in run.stderr, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize('command, file, duration, what', [
    ('simulate', 'wheel.yaml', '1e300', 'at most'),
    ('simulate', 'wheel.yaml', '1e6', 'over the limit'),
    ('loop', 'closed_loop.yaml', '1e300', 'at most'),
    ('loop', 'closed_loop.yaml', '900000', 'over the limit')])
def test_the_cli_bounds_what_it_computes(tmp_path: Path, command: str, file: str,
                                         duration: str, what: str) -> None:
    extra = ['--idle'] if command == 'simulate' else []
    run = rw_ros(command, '--params-file', str(CONFIG / file), '--duration', duration, *extra,
                 '--out', str(tmp_path / 'x.csv'), timeout=60.0)
    assert run.returncode == 2 and what in run.stderr, run.stderr
    assert not (tmp_path / 'x.csv').exists()


def test_loop_to_a_closed_pipe_ends_as_simulate_does(tmp_path: Path) -> None:
    """The rows go out as they are computed: a closed pipe ends the run at its first rows.

    1e5 s is the longest run the row bound allows (1e7 wheel cycles); computed whole it takes
    about 45 min on this machine (36x real time at best), twenty times the timeout: only a run
    that stops at the closed pipe ends in time. (test_loop.py counts the rows it computes.)
    """
    shell = (f'{sys.executable} -m rw_ros.cli loop --params-file {CONFIG / "closed_loop.yaml"} '
             '--duration 100000 --out - | head -1; exit ${PIPESTATUS[0]}')
    run = subprocess.run(['bash', '-c', shell], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith('time,') and 'Traceback' not in run.stderr, run.stderr


@pytest.mark.parametrize('entry', ['profile', 'profile_negative', 'scenario', 'wheel_node'])
def test_a_time_beyond_the_longest_run_is_refused_in_one_line(tmp_path: Path, entry: str) -> None:
    """A time of 1e308 s made a NaN step number: a 31-line traceback, an unnamed FATAL."""
    if entry.startswith('profile'):
        path = tmp_path / 'profile.csv'
        sign = '-' if entry == 'profile_negative' else ''
        path.write_text(f'time,value\n0.0,0.01\n{sign}1.0e+308,0.0\n', encoding='utf-8')
        where = 'profile entry 1: time'
        run = rw_ros('simulate', '--params-file', str(CONFIG / 'wheel.yaml'), '--duration', '1',
                     '--profile', str(path), '--out', str(tmp_path / 'x.csv'), timeout=60.0)
        assert run.returncode == 2
        out = run.stderr
    else:
        path = tmp_path / 'scenario.yaml'
        path.write_text('- {time: 1.0, command: torque, value: 0.01}\n'
                        '- {time: 1.0e+308, command: idle}\n', encoding='utf-8')
        where = 'entry 1: time'
        if entry == 'scenario':
            run = rw_ros('simulate', '--params-file', str(CONFIG / 'wheel.yaml'), '--duration',
                         '1', '--idle', '--scenario', str(path), '--out',
                         str(tmp_path / 'x.csv'), timeout=60.0)
            assert run.returncode == 2
            out = run.stderr
        else:
            proc = WheelProcess(['-p', f'scenario_file:={path}'], tmp_path / 'node.log')
            assert proc.wait(60.0) == 1
            out = proc.output()
    lines = out.strip().splitlines()
    assert len(lines) == 1, lines
    assert str(path) in lines[0] and where in lines[0] and '1e+06' in lines[0], lines[0]
    assert not (tmp_path / 'x.csv').exists()
