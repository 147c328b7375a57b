"""The node runtime through real processes, for every node: help, hostile files, stops, names.

Each test takes a `NodeCase`; a new node joins by adding its case to CASES.
"""

from __future__ import annotations

import functools
import math
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from node_helpers import (
    Probe,
    WheelProcess,
    exit_statuses,
    params_text,
    stop_processes,
    wait_for,
    write_params,
)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from rw_ros.params.loader import MAX_FILE_BYTES


@dataclass(frozen=True)
class NodeCase:
    """What the generic tests need to know of one node program."""

    module: str
    name: str  # the default node name
    double: str  # a double parameter, settable at start
    good: dict[str, Any]  # a valid params file (dotted names)
    alive_topic: str  # published every cycle, relative to the namespace
    alive_type: Any
    flood_topic: str  # a command topic to flood, relative to the namespace
    flood_type: Any = Float64
    flood_value: Any = field(default_factory=lambda: Float64(data=math.nan))

    def __str__(self) -> str:
        return self.name


CASES = [NodeCase('rw_ros.nodes.wheel_node', 'wheel_node', 'wheel.inertia',
                  {'model': 'ideal', 'wheel.inertia': 0.031}, 'joint_states', JointState,
                  'cmd/torque')]


@pytest.fixture(scope='module', params=CASES, ids=str)
def case(request: pytest.FixtureRequest) -> NodeCase:
    return request.param


@pytest.fixture(scope='module')
def probe() -> Iterator[Probe]:
    p = Probe('test_node_runtime_probe')
    yield p
    p.close()


def fatal_lines(output: str) -> list[str]:
    """The FATAL log lines of a node's output."""
    return [line for line in output.splitlines() if '[FATAL]' in line]


@pytest.mark.parametrize('flag', ['--help', '-h'])
def test_help_exits_0_with_usage(case: NodeCase, flag: str) -> None:
    out = subprocess.run([sys.executable, '-m', case.module, flag], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith(f'usage: {case.name}')
    assert case.double in out.stdout and 'Traceback' not in out.stderr


def _nested(depth: int) -> str:
    return '/**:\n  ros__parameters:\n    deep: ' + '[' * depth + ']' * depth + '\n'


def _alias_bomb() -> str:
    lines = ['/**:', '  ros__parameters:', '    a0: &a0 [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]']
    for i in range(1, 12):
        lines.append(f'    a{i}: &a{i} [*a{i - 1}, *a{i - 1}, *a{i - 1}, *a{i - 1}]')
    return '\n'.join(lines) + '\n'


# name: (file content as bytes, or None: a good file; extra ros args; texts the FATAL line holds)
HOSTILE: dict[str, tuple[bytes | None, tuple[str, ...], tuple[str, ...]]] = {
    'latin1': ('/**:\n  ros__parameters:\n    frame_id: caf\xe9\n'.encode('latin-1'), (),
               ('not UTF-8', '0xe9')),
    'random_bytes': (bytes(range(256)) * 4, (), ('not UTF-8',)),
    'deeply_nested': (_nested(5000).encode(), (), ('nested deeper than',)),
    'huge': (b'# padding\n' * (MAX_FILE_BYTES // 10 + 1), (), ('over the limit',)),
    'alias_bomb': (_alias_bomb().encode(), (), ('alias', 'refused')),
    'anchor': (b'/**:\n  ros__parameters:\n    frame_id: &f body\n', (), ('anchor &f',)),
    'duplicate_key': (b'/**:\n  ros__parameters:\n    frame_id: a\n    frame_id: b\n', (),
                      ('given twice', 'frame_id')),
    'duplicate_section': (b'/**:\n  ros__parameters: {}\n/**:\n  ros__parameters: {}\n', (),
                          ("'/**' given twice",)),
    'complex_key': (b'/**:\n  ros__parameters:\n    ? [a, b]\n    : 1.0\n', (),
                    ('not a plain value',)),
    'override_not_a_number': (None, ('-p', '{double}:=abc'), ("'{double}'", "'abc'", '(in -p)')),
    'override_unknown': (None, ('-p', 'no_such_parameter:=1.0'),
                         ("'no_such_parameter'", '(in -p)')),
    'override_not_yaml': (None, ('-p', '{double}:=[1.0'), ('-p {double}:=[1.0',)),
    'use_sim_time_not_bool': (None, ('-p', 'use_sim_time:=maybe'), ("'use_sim_time'", '-p')),
}


@pytest.fixture(scope='module')
def hostile(case: NodeCase, tmp_path_factory: pytest.TempPathFactory
            ) -> dict[str, tuple[int, str, str]]:
    """Start every hostile case (a few at a time); (exit status, output, file path) of each."""
    tmp = tmp_path_factory.mktemp(f'hostile_{case.name}')
    paths: dict[str, str] = {}

    def start(i: int, name: str, content: bytes | None, extra: tuple[str, ...]) -> WheelProcess:
        path = tmp / f'{name}.yaml'
        if content is None:
            path.write_text(params_text(case.good), encoding='utf-8')
        else:
            path.write_bytes(content)
        paths[name] = str(path)
        args = [a.format(double=case.double) for a in extra]
        return WheelProcess(['--params-file', str(path), '-r', f'__ns:=/hostile{i}', *args],
                            tmp / f'{name}.log', module=case.module)
    done = exit_statuses({name: functools.partial(start, i, name, content, extra)
                          for i, (name, (content, extra, _)) in enumerate(HOSTILE.items())})
    return {name: (code, output, paths[name]) for name, (code, output) in done.items()}


@pytest.mark.parametrize('kind', sorted(HOSTILE))
def test_hostile_input_refused_in_one_fatal_line(case: NodeCase, kind: str,
                                                 hostile: dict[str, tuple[int, str, str]]
                                                 ) -> None:
    code, output, path = hostile[kind]
    assert code == 1, output
    assert 'Traceback' not in output, output
    [fatal] = fatal_lines(output)
    assert 'refusing to start' in fatal
    # the node's own logger, as rclpy names it once the node exists: namespace first
    assert f'[hostile{list(HOSTILE).index(kind)}.{case.name}]: ' in fatal, fatal
    for text in HOSTILE[kind][2]:
        assert text.format(double=case.double) in fatal, fatal
    if HOSTILE[kind][0] is not None:
        assert path in fatal, fatal  # a file's fault names the file
    else:
        assert path not in fatal, fatal  # an override's fault names -p, not the file


def test_override_wins_over_the_file(case: NodeCase, probe: Probe, tmp_path: Path) -> None:
    """As in rcl: files in order, then `-p`; the node runs with the override's value."""
    first = write_params(tmp_path, 'a.yaml', dict(case.good, **{case.double: 0.05}))
    second = write_params(tmp_path, 'b.yaml', {case.double: 0.06})
    fqn = f'/t_override/{case.name}'
    with WheelProcess(['--params-file', str(first), '--params-file', str(second), '-p',
                       f'{case.double}:=0.07', '-r', '__ns:=/t_override'],
                      tmp_path / 'node.log', module=case.module) as proc:
        assert wait_for(lambda: f'{fqn}/get_parameters'
                        in dict(probe.node.get_service_names_and_types())), proc.output()
        [value] = probe.get_parameters(fqn, [case.double])
        assert value.double_value == 0.07
        assert proc.stop() == 0, proc.output()


def _flood(probe: Probe, topic: str, case: NodeCase, until: threading.Event) -> None:
    pub = probe.publisher(topic, case.flood_type)
    while not until.is_set():
        for _ in range(50):
            pub.publish(case.flood_value)
        time.sleep(0.001)


# (moment, signals): 'early' = the instant the node's stop handler is in place (before rclpy is
# imported); a number = seconds after that; 'running' once it publishes; 'flood' while a
# publisher floods it with commands. Two signals are sent 5 ms apart.
STOPS = [('early', (signal.SIGINT,)), ('early', (signal.SIGTERM,)), (0.1, (signal.SIGINT,)),
         (0.3, (signal.SIGTERM,)), (0.6, (signal.SIGINT, signal.SIGINT)),
         ('running', (signal.SIGINT, signal.SIGINT)), ('running', (signal.SIGTERM,)),
         ('flood', (signal.SIGINT,)), ('flood', (signal.SIGTERM,)),
         ('flood', (signal.SIGINT, signal.SIGTERM))]


def _stop_id(stop: tuple[Any, tuple[int, ...]]) -> str:
    moment, sigs = stop
    return f'{moment}-' + '+'.join(signal.Signals(s).name for s in sigs)


@pytest.mark.parametrize('stop', STOPS, ids=[_stop_id(s) for s in STOPS])
def test_every_stop_exits_0_without_a_traceback(case: NodeCase, probe: Probe, tmp_path: Path,
                                                stop: tuple[Any, tuple[int, ...]]) -> None:
    moment, sigs = stop
    ns = f'/t_stop_{_stop_id(stop).replace("-", "_").replace("+", "_").replace(".", "")}'.lower()
    params = write_params(tmp_path, 'p.yaml', case.good)
    alive = probe.collect(f'{ns}/{case.alive_topic}', case.alive_type)
    proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={ns}'],
                        tmp_path / 'node.log', module=case.module)
    done = threading.Event()
    flooder = None
    try:
        assert wait_for(lambda: proc.catches(signal.SIGTERM), interval=0.001), proc.output()
        if isinstance(moment, float):
            time.sleep(moment)
        elif moment in ('running', 'flood'):
            assert wait_for(lambda: len(alive.snapshot()) > 3), proc.output()
        if moment == 'flood':
            flooder = threading.Thread(target=_flood, args=(probe, f'{ns}/{case.flood_topic}',
                                                            case, done), daemon=True)
            flooder.start()
            time.sleep(1.0)
        for sig in sigs:
            proc.signal(sig)
            time.sleep(0.005)
        code = proc.wait()
    finally:
        done.set()
        if flooder is not None:
            flooder.join(5.0)
        proc.stop()
    assert code == 0, proc.output()
    assert 'Traceback' not in proc.output(), proc.output()


def test_same_name_twice_both_warn(case: NodeCase, tmp_path: Path) -> None:
    params = write_params(tmp_path, 'p.yaml', case.good)
    procs = [WheelProcess(['--params-file', str(params), '-r', '__ns:=/t_twice'],
                          tmp_path / f'node{i}.log', module=case.module) for i in range(2)]
    try:
        for p in procs:
            assert wait_for(lambda p=p: f'2 nodes are named /t_twice/{case.name}' in p.output()
                            ), p.output()
    finally:
        codes = stop_processes(procs)
    assert list(codes.values()) == [0, 0]


def test_stop_handler_not_installed_by_a_mere_import(case: NodeCase) -> None:
    """Importing a node module (as a test or a launcher does) leaves the signal handlers alone."""
    code = (f'import signal, {case.module}; '
            'print(signal.getsignal(signal.SIGTERM) is signal.SIG_DFL)')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=60, env=dict(os.environ))
    assert out.stdout.strip() == 'True', out.stderr


def test_the_spacecraft_starts_from_a_shared_section_of_wheel_keys(probe: Probe,
                                                                    tmp_path: Path) -> None:
    """`/**:` holding wheel keys (the ROS way to share values): spacecraft_node starts, takes
    the shared key it declares, and leaves the wheel's keys undeclared, as ROS would."""
    from rcl_interfaces.msg import ParameterType

    path = write_params(tmp_path, 'shared.yaml', (
        '/**:\n  ros__parameters:\n    publish_rate: 50.0\n    model: ideal\n'
        '    wheel:\n      inertia: 0.05\n'
        "/t_shared/spacecraft_node:\n  ros__parameters:\n    wheels: ['/rw1']\n"
        '    inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]\n'))
    fqn = '/t_shared/spacecraft_node'
    with WheelProcess(['--params-file', str(path), '-r', '__ns:=/t_shared'],
                      tmp_path / 'node.log', module='rw_ros.nodes.spacecraft_node') as proc:
        assert wait_for(lambda: f'{fqn}/get_parameters'
                        in dict(probe.node.get_service_names_and_types())), proc.output()
        [rate] = probe.get_parameters(fqn, ['publish_rate'])
        assert rate.double_value == 50.0
        # undeclared: rclpy answers nothing (or NOT_SET) for it
        assert all(v.type == ParameterType.PARAMETER_NOT_SET
                   for v in probe.get_parameters(fqn, ['wheel.inertia']))
        assert proc.stop() == 0, proc.output()
    assert fatal_lines(proc.output()) == []


def test_every_node_class_gives_the_runtime_what_it_needs() -> None:
    """`run_node` calls a node's `start`, `stop`, `failed` and `refusals` without asking
    whether it has them: every node class implements `ManagedNode`, and is an rclpy Node."""
    import inspect

    from rclpy.node import Node

    from rw_ros.nodes.attitude_controller_node import AttitudeControllerNode
    from rw_ros.nodes.runtime import ManagedNode
    from rw_ros.nodes.spacecraft_node import SpacecraftNode
    from rw_ros.nodes.wheel_node import WheelNode

    methods = [n for n, v in vars(ManagedNode).items() if callable(v) and not n.startswith('_')]
    assert sorted(methods) == ['start', 'stop'] and 'refusals' in ManagedNode.__annotations__
    for cls in (WheelNode, SpacecraftNode, AttitudeControllerNode):
        assert issubclass(cls, Node)
        assert all(callable(getattr(cls, m, None)) for m in methods), cls
        assert isinstance(inspect.getattr_static(cls, 'failed'), property), cls
        assert 'self.refusals = RefusalCounter(' in inspect.getsource(cls.__init__), cls
