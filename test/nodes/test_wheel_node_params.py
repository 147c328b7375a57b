"""wheel_node start-up: bad params files each refused by name, and the declared descriptors."""

from __future__ import annotations

import functools
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from node_helpers import Probe, WheelProcess, exit_statuses, wait_for, write_params
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, ListParameters

from rw_ros.model.wheel.parameters import parameter_specs

# name: (file content: dotted values or raw YAML, text the refusal must contain: the parameter
# and the value; extra ros args)
BAD: dict[str, tuple[dict[str, Any] | str | None, tuple[str, ...], tuple[str, ...]]] = {
    'negative_inertia': ({'wheel.inertia': -1.0}, ("'wheel.inertia'", '-1.0', '>= 1e-09'), ()),
    'huge_inertia': ({'wheel.inertia': 1e200}, ("'wheel.inertia'", '1e+200', '<= 10.0'), ()),
    'integer_above_range': ({'wheel.inertia': 11}, ("'wheel.inertia'", '= 11 ', '<= 10.0'),
                            ()),
    'string_for_double': ({'friction.coulomb': 'high'}, ("'friction.coulomb'", "'high'"), ()),
    'unknown_key': ({'wheel.inertai': 0.031}, ("'wheel.inertai'", 'unknown'), ()),
    'unknown_top_key': ({'publsh_rate': 100.0}, ("'publsh_rate'", 'unknown'), ()),
    'zero_axis': ({'wheel.axis': [0.0, 0.0, 0.0]}, ("'wheel.axis'", 'non-zero'), ()),
    'short_axis': ({'wheel.axis': [0.0, 1.0]}, ("'wheel.axis'", 'three doubles'), ()),
    'static_below_coulomb': ({'friction.coulomb': 0.002, 'friction.static': 0.001},
                             ("'friction.static'", '0.001', 'friction.coulomb'), ()),
    'rate_not_a_multiple': ({'publish_rate': 300.0}, ("'physics_rate'", 'multiple'), ()),
    'zero_publish_rate': ({'publish_rate': 0.0}, ("'publish_rate'", '0.0', '>= 0.001'), ()),
    'unknown_model': ({'model': 'perfect'}, ("'model'", "'perfect'", "'near_ideal'"), ()),
    'negative_seed': ({'random_seed': -1}, ("'random_seed'", '-1', '>= 0'), ()),
    'ripple_of_one': ({'motor.ripple': 1.0}, ("'motor.ripple'", '< 1.0'), ()),
    'integer_override_out_of_range': ({'wheel.inertia': 0.031},
                                      ("'command_timeout'", '-1', '(in -p)'),
                                      ('-p', 'command_timeout:=-1')),
    'negative_current_limit': ({'motor.max_current': -2.0}, ("'motor.max_current'", '-2.0'),
                               ()),
    'initial_speed_above_max': ({'wheel.max_speed': 100.0, 'wheel.initial_speed': 200.0},
                                ("'wheel.initial_speed'", '200.0', 'wheel.max_speed'), ()),
    'bare_node_name_section': ('wheel_node:\n  ros__parameters:\n    publish_rate: 50.0\n',
                               ('no section matches', 'wheel_node'), ()),
    'other_nodes_only': ('/rw9/wheel_node:\n  ros__parameters:\n    publish_rate: 50.0\n',
                         ('no section matches',), ()),
    'not_yaml': ('/**:\n  ros__parameters:\n    wheel: {axis: [0.0, 0.0\n',
                 ('not valid YAML',), ()),
    'missing_file': (None, ('cannot read params file',), ()),
    'negative_fault_factor': ({'fault.friction_factor': -1.0},
                              ("'fault.friction_factor'", '-1.0', '>= 1e-06'), ()),
    'missing_scenario': ({'scenario_file': '/nonexistent/campaign.yaml'},
                         ('cannot read scenario', 'campaign.yaml'), ()),
    'command_line_override': ({'wheel.inertia': 0.031}, ("'command_timeout'", '-1.0'),
                              ('-p', 'command_timeout:=-1.0')),
}

@pytest.fixture(scope='module')
def refusals(tmp_path_factory: pytest.TempPathFactory) -> dict[str, tuple[int, str]]:
    """Start every bad case (a few at a time); their exit statuses and output."""
    tmp = tmp_path_factory.mktemp('bad_params')

    def start(i: int, name: str, content: Any, extra: tuple[str, ...]) -> WheelProcess:
        path = (tmp / 'missing.yaml' if content is None
                else write_params(tmp, f'{name}.yaml', content))
        return WheelProcess(['--params-file', str(path), '-r', f'__ns:=/bad{i}', *extra],
                            tmp / f'{name}.log')
    return exit_statuses({name: functools.partial(start, i, name, content, extra)
                          for i, (name, (content, _, extra)) in enumerate(BAD.items())})


@pytest.mark.parametrize('case', sorted(BAD))
def test_bad_params_refused_by_name(refusals: dict[str, tuple[int, str]], case: str) -> None:
    code, output = refusals[case]
    assert code == 1, output
    assert 'Traceback' not in output
    fatal = [line for line in output.splitlines() if '[FATAL]' in line]
    assert len(fatal) == 1, output
    assert 'refusing to start' in fatal[0]
    for text in BAD[case][1]:
        assert text in fatal[0], fatal[0]


@pytest.fixture(scope='module')
def described(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[Probe, str]]:
    tmp = tmp_path_factory.mktemp('descriptors')
    # integers where doubles are meant, as users write them: `inertia: 1`, `-p ...:=2`
    path = write_params(tmp, 'ok.yaml', {'friction.coulomb': 0.002, 'wheel.inertia': 1,
                                         'wheel.axis': [0, 1, 0]})
    probe = Probe('test_descriptors_probe')
    with WheelProcess(['--params-file', str(path), '-r', '__ns:=/t_desc',
                       '-p', 'command_timeout:=2'], Path(tmp, 'node.log')) as proc:
        assert wait_for(lambda: '/t_desc/wheel_node/describe_parameters'
                        in dict(probe.node.get_service_names_and_types())), proc.output()
        yield probe, '/t_desc/wheel_node'
    probe.close()


def test_every_contract_parameter_declared(described: tuple[Probe, str]) -> None:
    probe, fqn = described
    resp = probe.call(ListParameters, f'{fqn}/list_parameters', ListParameters.Request())
    names = set(resp.result.names)
    assert {p.name for p in parameter_specs()} <= names


def test_descriptors_carry_unit_range_and_read_only(described: tuple[Probe, str]) -> None:
    probe, fqn = described
    names = [p.name for p in parameter_specs()]
    resp = probe.call(DescribeParameters, f'{fqn}/describe_parameters',
                      DescribeParameters.Request(names=names))
    d = {x.name: x for x in resp.descriptors}
    inertia = d['wheel.inertia']
    assert inertia.type == ParameterType.PARAMETER_DOUBLE
    assert 'kg·m²' in inertia.description and inertia.read_only
    # physical bounds, so that every product the model forms stays finite
    assert inertia.floating_point_range[0].from_value == 1e-9
    assert inertia.floating_point_range[0].to_value == 10.0
    assert d['wheel.initial_speed'].floating_point_range[0].to_value == 1e4
    assert d['wheel.axis'].floating_point_range[0].to_value == 1e3  # per element
    ripple = d['motor.ripple']
    assert ripple.floating_point_range[0].to_value == 1.0 and not ripple.read_only
    assert not d['friction.coulomb'].read_only and 'N·m' in d['friction.coulomb'].description
    assert d['random_seed'].type == ParameterType.PARAMETER_INTEGER
    assert d['random_seed'].integer_range[0].from_value == 0
    assert d['wheel.axis'].type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert d['model'].read_only and d['physics_rate'].read_only
    for name in ('friction.coulomb', 'friction.viscous', 'imbalance.static', 'motor.torque_noise',
                 'wheel.max_speed', 'wheel.max_torque', 'motor.max_current',
                 'motor.bus_voltage', 'command_timeout'):
        assert not d[name].read_only, name
    assert all(x.description for x in resp.descriptors)


def test_unstable_speed_loop_warned_at_start_and_on_change(tmp_path: Path) -> None:
    """A small wheel with the seed gains is warned of; scaled gains are not; seed ones again."""
    path = write_params(tmp_path, 'small.yaml', {'wheel.inertia': 1e-4})
    probe = Probe('test_speed_loop_probe')
    try:
        with WheelProcess(['--params-file', str(path), '-r', '__ns:=/t_loop'],
                          tmp_path / 'node.log') as proc:
            assert wait_for(lambda: 'speed loop unstable' in proc.output()), proc.output()
            ratio = 1e-4 / 0.031
            [r] = probe.set_parameters('/t_loop/wheel_node', {'speed_control.kp': 12.0 * ratio,
                                                              'speed_control.ki': 42.0 * ratio},
                                       atomically=True)
            assert r.successful, r.reason
            [r] = probe.set_parameters('/t_loop/wheel_node', {'speed_control.kp': 12.0})
            assert r.successful, r.reason  # a warning, not a refusal
            assert wait_for(lambda: proc.output().count('speed loop unstable') == 2), \
                proc.output()
            last = [x for x in proc.output().splitlines() if 'speed loop unstable' in x][-1]
            assert 'speed_control.kp = 12.0 ' in last and 'wheel.inertia = 0.0001 ' in last
    finally:
        probe.close()


def test_integers_for_doubles_are_the_doubles_they_mean(described: tuple[Probe, str]) -> None:
    """From the file, from `-p` and set at run time, an integer is declared as its double."""
    probe, fqn = described
    inertia, axis, timeout = probe.get_parameters(fqn, ['wheel.inertia', 'wheel.axis',
                                                        'command_timeout'])
    assert (inertia.type, inertia.double_value) == (ParameterType.PARAMETER_DOUBLE, 1.0)
    assert axis.type == ParameterType.PARAMETER_DOUBLE_ARRAY
    assert list(axis.double_array_value) == [0.0, 1.0, 0.0]
    assert (timeout.type, timeout.double_value) == (ParameterType.PARAMETER_DOUBLE, 2.0)
    (result,) = probe.set_parameters(fqn, {'command_timeout': 3})  # an INTEGER value
    assert result.successful, result.reason
    (timeout,) = probe.get_parameters(fqn, ['command_timeout'])
    assert (timeout.type, timeout.double_value) == (ParameterType.PARAMETER_DOUBLE, 3.0)
    (refused,) = probe.set_parameters(fqn, {'command_timeout': -1})  # still validated
    assert not refused.successful and '-1.0' in refused.reason
