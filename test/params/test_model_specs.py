"""The shared parameter machinery, and the spacecraft's and controller's refusals at start."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from rw_ros.model import ParameterError
from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.spacecraft import SPACECRAFT
from rw_ros.model.wheel.parameters import WHEEL, parameter_specs
from rw_ros.offline.loop import load_loop
from rw_ros.params.specs import DOUBLE, DOUBLE_ARRAY, STRING_ARRAY, ParamTable, param

REPO = Path(__file__).resolve().parents[2]
EYE = [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]


@dataclass(frozen=True)
class _Group:
    gain: float = param(1.0, DOUBLE, '1/s', 'a gain', low=0.0, low_open=True, runtime=True)


@dataclass(frozen=True)
class _Config:
    names: tuple[str, ...] = param((), STRING_ARRAY, '-', 'names', required=True)
    values: tuple[float, ...] = param((1.0,), DOUBLE_ARRAY, 'm', 'values', low=0.0)
    pair: tuple[float, ...] = param((0.0, 1.0), DOUBLE_ARRAY, '-', 'a pair', length=2)
    group: _Group = field(default_factory=_Group)


TABLE = ParamTable(_Config)


def test_table_lists_specs_in_order_with_ros_defaults() -> None:
    """Dotted names in field order; arrays as lists; required ones without a default."""
    assert list(TABLE.specs) == ['names', 'values', 'pair', 'group.gain']
    assert TABLE.specs['names'].default is None and TABLE.specs['names'].spec.required
    assert TABLE.specs['values'].default == [1.0]
    assert TABLE.runtime == frozenset({'group.gain'})


def test_arrays_of_any_length_string_arrays_and_per_element_ranges() -> None:
    """Any length unless `length`; ranges per element; strings non-empty; strict types."""
    c = TABLE.from_flat({'names': ['a', 'b'], 'values': [0.0, 2.5, 3.0]})
    assert c.names == ('a', 'b') and c.values == (0.0, 2.5, 3.0)
    assert TABLE.to_flat(c) == {'names': ['a', 'b'], 'values': [0.0, 2.5, 3.0],
                                'pair': [0.0, 1.0], 'group.gain': 1.0}
    for bad in ({'values': [1.0, -1.0]}, {'values': [1.0, True]}, {'pair': [1.0]},
                {'names': ['a', '']}, {'names': 'ab'}, {'names': [1.0]}, {'group.gain': 0.0},
                {'nope': 1.0}):
        name = next(iter(bad))
        with pytest.raises(ParameterError) as info:
            TABLE.from_flat({'names': ['a'], **bad}, source='f.yaml')
        assert info.value.name == name and 'f.yaml' in str(info.value)


def test_required_parameters_must_be_given() -> None:
    """A missing required parameter is refused by name, saying it is required."""
    with pytest.raises(ParameterError, match=r"'names' = <not given>.*required"):
        TABLE.from_flat({'values': [1.0]}, source='f.yaml')


def test_replace_refuses_read_only_and_validates() -> None:
    """Run-time changes: read-only refused, the rest validated over the config."""
    c = TABLE.from_flat({'names': ['a']})
    assert TABLE.replace(c, {'group.gain': 2.0}).group.gain == 2.0
    with pytest.raises(ParameterError, match='read-only'):
        TABLE.replace(c, {'values': [2.0]})
    with pytest.raises(ParameterError, match='group.gain'):
        TABLE.replace(c, {'group.gain': -1.0})


def test_wheel_table_keeps_the_old_names() -> None:
    """WHEEL is what parameter_specs() and the aliases describe; its vectors are three doubles."""
    assert [i.name for i in parameter_specs()] == list(WHEEL.specs)
    assert WHEEL.specs['wheel.axis'].spec.length == 3
    assert 'three doubles' in WHEEL.specs['wheel.axis'].spec.allowed()


SC = {'inertia': EYE, 'wheels': ['/rw1', '/rw2', '/rw3']}
CTL = {'wheels': ['/rw1', '/rw2', '/rw3'], 'wheel_axes': [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0,
                                                         0.0, 1.0],
       'wheel_max_torque': [0.05, 0.05, 0.05], 'inertia': EYE}
NOT_SYMMETRIC = [10.0, 1.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
NOT_POSITIVE = [10.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 10.0]
COPLANAR = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.7071, 0.7071, 0.0]

# (table, changes over the valid base, parameter named, words of the rule)
BAD = [
    ('spacecraft', {'initial_attitude': [0.0, 0.0, 0.0, 0.0]}, 'initial_attitude', 'non-zero'),
    ('spacecraft', {'inertia': NOT_SYMMETRIC}, 'inertia', 'symmetric'),
    ('spacecraft', {'inertia': NOT_POSITIVE}, 'inertia', 'positive definite'),
    ('spacecraft', {'inertia': EYE[:8]}, 'inertia', 'nine doubles'),
    ('spacecraft', {'wheels': None}, 'wheels', 'required'),
    ('spacecraft', {'wheels': ['/rw1', '/rw1']}, 'wheels', 'once'),
    ('spacecraft', {'wheels': ['rw 1']}, 'wheels', 'namespaces'),
    ('spacecraft', {'inertia': None}, 'inertia', 'required'),
    ('controller', {'target_attitude': [0.0, 0.0, 0.0, 0.0]}, 'target_attitude', 'non-zero'),
    ('controller', {'inertia': NOT_SYMMETRIC}, 'inertia', 'symmetric'),
    ('controller', {'inertia': NOT_POSITIVE}, 'inertia', 'positive definite'),
    ('controller', {'wheel_axes': COPLANAR}, 'wheel_axes', 'span three dimensions'),
    ('controller', {'wheels': ['/rw1', '/rw2'], 'wheel_axes': [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
                    'wheel_max_torque': [0.05, 0.05]}, 'wheel_axes', 'span three dimensions'),
    ('controller', {'wheel_axes': [1.0, 0.0, 0.0, 0.0, 1.0, 0.0]}, 'wheel_axes',
     'three doubles per wheel'),
    ('controller', {'wheel_axes': [0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}, 'wheel_axes',
     'zero axis'),
    ('controller', {'wheel_max_torque': [0.05, 0.05]}, 'wheel_max_torque', 'one per wheel'),
    ('controller', {'wheel_max_torque': [0.05, 0.0, 0.05]}, 'wheel_max_torque', '> 0.0'),
    ('controller', {'wheel_inertias': [0.031]}, 'wheel_inertias', 'one per wheel'),
    ('controller', {'wheels': None}, 'wheels', 'required'),
    ('controller', {'command_mode': 'current'}, 'wheel_torque_constants', 'command_mode'),
    ('controller', {'null_space.speed': 50.0, 'null_space.gain': 0.1}, 'wheel_inertias',
     'null-space'),
    ('controller', {'command_mode': 'speed'}, 'command_mode', "'torque', 'current'"),
]


@pytest.mark.parametrize(('table', 'changes', 'name', 'rule'), BAD,
                         ids=[f'{t}-{n}-{r}' for t, _, n, r in BAD])
def test_bad_inputs_refused_in_one_line(table: str, changes: dict, name: str, rule: str) -> None:
    """Each refusal is one line naming the parameter, the value and the rule."""
    base, tab = (SC, SPACECRAFT) if table == 'spacecraft' else (CTL, CONTROLLER)
    values = {**base, **changes}
    values = {k: v for k, v in values.items() if v is not None}
    with pytest.raises(ParameterError) as info:
        tab.from_flat(values, source='loop.yaml')
    err = info.value
    message = str(err)
    assert err.name == name, message
    assert rule in message and 'loop.yaml' in message
    assert '\n' not in message


def test_a_closed_loop_file_is_refused_by_section(tmp_path: Path) -> None:
    """A bad value in the spacecraft's section of a loop file is named with the file."""
    text = (REPO / 'config' / 'closed_loop_three_wheels.yaml').read_text(encoding='utf-8')
    bad = text.replace("initial_attitude: [0.0, 0.0, 0.0, 1.0]",
                       "initial_attitude: [0.0, 0.0, 0.0, 0.0]")
    assert bad != text
    path = tmp_path / 'loop.yaml'
    path.write_text(bad, encoding='utf-8')
    with pytest.raises(ParameterError, match=rf"'initial_attitude'.*{path}"):
        load_loop(path)
    path.write_text(textwrap.dedent("""\
        /spacecraft_node:
          ros__parameters:
            inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
        """), encoding='utf-8')
    with pytest.raises(ParameterError, match="'wheels' = <not given>"):
        load_loop(path)
