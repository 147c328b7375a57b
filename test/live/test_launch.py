"""rw-ros launch and launch/closed_loop.launch.py: one plan; every process stopped on a signal."""

from __future__ import annotations

import importlib.util
import sys
import types
from pathlib import Path
from typing import Any

import pytest

from rw_ros.cli import main
from rw_ros.live import launch_runner

LAUNCH_FILE = Path(__file__).resolve().parents[2] / 'launch' / 'closed_loop.launch.py'

TWO_WHEELS = """\
/**/wheel_node:
  ros__parameters:
    model: ideal
/rw1/wheel_node:
  ros__parameters:
    wheel:
      axis: [1.0, 0.0, 0.0]
/rw2/wheel_node:
  ros__parameters:
    wheel:
      axis: [0.0, 1.0, 0.0]
/spacecraft_node:
  ros__parameters:
    wheels: ['/rw1', '/rw2']
    clock:
      publish: {publish}
"""


def write(tmp_path: Path, text: str, name: str = 'loop.yaml') -> Path:
    path = tmp_path / name
    path.write_text(text, encoding='utf-8')
    return path


# ------------------------------------------------------------------ the plan
@pytest.mark.parametrize('publish', ['true', 'false'])
def test_plan_has_one_wheel_per_namespace_then_spacecraft_and_controller(
        tmp_path: Path, publish: str) -> None:
    path = write(tmp_path, TWO_WHEELS.format(publish=publish))
    nodes = launch_runner.plan(path)
    assert [(n.executable, n.namespace, n.fqn) for n in nodes] == [
        ('wheel_node', '/rw1', '/rw1/wheel_node'),
        ('wheel_node', '/rw2', '/rw2/wheel_node'),
        ('spacecraft_node', '/', '/spacecraft_node'),
        ('attitude_controller_node', '/', '/attitude_controller_node'),
    ]
    sim = publish == 'true'
    for n in nodes:
        assert n.params_file == str(path)
        assert n.use_sim_time is sim
        args = n.command()
        assert args[:3] == [sys.executable, '-m', launch_runner.EXECUTABLES[n.executable]]
        assert args[3:] == ['--ros-args', '-r', f'__ns:={n.namespace}', '--params-file',
                            str(path), *(['-p', 'use_sim_time:=true'] if sim else [])]
    assert [n.executable for n in launch_runner.plan(path, controller=False)] == [
        'wheel_node', 'wheel_node', 'spacecraft_node']


@pytest.mark.parametrize('wheels, why', [
    (None, 'required: a list of wheel namespaces'),
    ('[]', 'required: a list of wheel namespaces'),
    ("['rw1']", "is not a wheel namespace"),
    ("['/rw1', '/rw1']", 'names a wheel twice'),
])
def test_launch_refuses_a_bad_wheel_list_in_one_line(tmp_path: Path, wheels: str | None,
                                                     why: str,
                                                     capsys: pytest.CaptureFixture) -> None:
    text = TWO_WHEELS.format(publish='false')
    text = text.replace("    wheels: ['/rw1', '/rw2']\n",
                        '' if wheels is None else f'    wheels: {wheels}\n')
    path = write(tmp_path, text)
    assert main(['launch', str(path)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert 'wheels' in err and why in err and str(path) in err


@pytest.mark.parametrize('form', ['--params-file', 'positional'])
def test_launch_without_a_spacecraft_section_is_refused(tmp_path: Path, form: str,
                                                        capsys: pytest.CaptureFixture) -> None:
    """`--params-file FILE`, as for `loop`, `simulate` and a node; the positional FILE too."""
    path = write(tmp_path, '/rw1/wheel_node:\n  ros__parameters:\n    model: ideal\n')
    args = ['--params-file', str(path)] if form == '--params-file' else [str(path)]
    assert main(['launch', *args]) == 2
    err = capsys.readouterr().err
    assert "'/spacecraft_node'" in err and len(err.strip().splitlines()) == 1


def test_launch_needs_one_params_file(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    assert main(['launch']) == 2
    assert 'rw-ros launch: error: the argument --params-file FILE is required' in \
        capsys.readouterr().err
    one, two = write(tmp_path, 'a: 1\n'), tmp_path / 'other.yaml'
    assert main(['launch', str(two), '--params-file', str(one)]) == 2
    assert 'two params files' in capsys.readouterr().err


# ------------------------------------------------------------------ the launch file
class _Recorder:
    """Stands in for a launch action or substitution: keeps its arguments."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration(_Recorder):
    def perform(self, context: dict[str, str]) -> str:
        return context[self.args[0]]


def _stub_launch_modules(monkeypatch: pytest.MonkeyPatch) -> None:
    """Install stand-ins for `launch` and `launch_ros`, which are not on PyPI."""
    modules = {
        'launch': {'LaunchDescription': _Recorder},
        'launch.actions': {'DeclareLaunchArgument': _Recorder, 'OpaqueFunction': _Recorder},
        'launch.substitutions': {'LaunchConfiguration': _LaunchConfiguration},
        'launch_ros': {},
        'launch_ros.actions': {'Node': _Recorder},
    }
    for name, attrs in modules.items():
        module = types.ModuleType(name)
        for key, value in attrs.items():
            setattr(module, key, value)
        monkeypatch.setitem(sys.modules, name, module)


def _launch_file_nodes(monkeypatch: pytest.MonkeyPatch, params: Path,
                       controller: str = 'true') -> list[_Recorder]:
    _stub_launch_modules(monkeypatch)
    spec = importlib.util.spec_from_file_location('closed_loop_launch', LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    (entities,) = description.args
    arguments = {e.args[0]: e.kwargs['default_value'] for e in entities[:-1]}
    assert set(arguments) == {'params_file', 'controller'}
    assert Path(arguments['params_file']).name == 'closed_loop.yaml'
    opaque = entities[-1]
    return opaque.kwargs['function']({'params_file': str(params), 'controller': controller})


def _as_launched(node: _Recorder) -> tuple[str, str, str, bool]:
    """(executable, namespace, params file, use_sim_time) of a launch_ros Node."""
    kw = node.kwargs
    assert kw['package'] == 'rw_ros'
    files = [p for p in kw['parameters'] if isinstance(p, str)]
    extra = [p for p in kw['parameters'] if isinstance(p, dict)]
    assert len(files) == 1 and extra in ([], [{'use_sim_time': True}])
    return kw['executable'], kw['namespace'], files[0], bool(extra)


def _from_command(command: list[str]) -> tuple[str, str, str, bool]:
    """(executable, namespace, params file, use_sim_time) of an rw-ros launch command line."""
    module = command[command.index('-m') + 1]
    executable = {m: e for e, m in launch_runner.EXECUTABLES.items()}[module]
    ros = command[command.index('--ros-args') + 1:]
    (ns,) = [a.split(':=', 1)[1] for a in ros if a.startswith('__ns:=')]
    params = ros[ros.index('--params-file') + 1]
    return executable, ns, params, 'use_sim_time:=true' in ros


@pytest.mark.parametrize('publish', ['true', 'false'])
@pytest.mark.parametrize('controller', ['true', 'false'])
def test_launch_file_starts_what_rw_ros_launch_starts(monkeypatch: pytest.MonkeyPatch,
                                                      tmp_path: Path, publish: str,
                                                      controller: str) -> None:
    path = write(tmp_path, TWO_WHEELS.format(publish=publish))
    launched = [_as_launched(n) for n in _launch_file_nodes(monkeypatch, path, controller)]
    commands = [_from_command(n.command())
                for n in launch_runner.plan(path, controller=controller == 'true')]
    assert launched == commands
    # and both are the file's wheels, then the spacecraft and (unless left out) the controller
    expected = [('wheel_node', '/rw1'), ('wheel_node', '/rw2'), ('spacecraft_node', '/')]
    expected += [('attitude_controller_node', '/')] if controller == 'true' else []
    assert [(e, ns) for e, ns, _, _ in launched] == expected
    assert {(p, sim) for _, _, p, sim in launched} == {(str(path), publish == 'true')}

