"""Every spec kind declared as its ROS type, in-process: descriptors, empty arrays, required."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

import node_helpers  # noqa: F401 - the ROS environment and the message import workaround
import pytest
import rclpy
from rcl_interfaces.msg import ParameterType as PT
from rclpy.context import Context
from rclpy.node import Node

from rw_ros.nodes.params import declare_from_specs, descriptor_for
from rw_ros.nodes.runtime import declare_config
from rw_ros.params.specs import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    STRING,
    STRING_ARRAY,
    ParamTable,
    param,
)


@dataclass(frozen=True)
class Group:
    """A nested group."""

    gain: float = param(1.0, DOUBLE, 's', 'a gain', low=0.0, high=10.0, runtime=True)
    names: tuple[str, ...] = param((), STRING_ARRAY, '-', 'some names')


@dataclass(frozen=True)
class Config:
    """One parameter of each kind."""

    rate: float = param(10.0, DOUBLE, 'Hz', 'a rate', low=0.0, low_open=True)
    axis: tuple[float, ...] = param((0.0, 0.0, 1.0), DOUBLE_ARRAY, '-', 'an axis', low=-1.0,
                                    high=1.0, length=3)
    label: str = param('x', STRING, '-', 'a label')
    count: int = param(3, INTEGER, '-', 'a count', low=0, high=9)
    on: bool = param(False, BOOL, '-', 'a switch', runtime=True)
    wheels: tuple[str, ...] = param((), STRING_ARRAY, '-', 'wheel namespaces', required=True)
    group: Group = field(default_factory=Group)


TABLE = ParamTable(Config)
TYPES = {'rate': PT.PARAMETER_DOUBLE, 'axis': PT.PARAMETER_DOUBLE_ARRAY,
         'label': PT.PARAMETER_STRING, 'count': PT.PARAMETER_INTEGER, 'on': PT.PARAMETER_BOOL,
         'wheels': PT.PARAMETER_STRING_ARRAY, 'group.gain': PT.PARAMETER_DOUBLE,
         'group.names': PT.PARAMETER_STRING_ARRAY}


@pytest.fixture
def node() -> Iterator[Node]:
    ctx = Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node('kinds', context=ctx)
    yield n
    n.destroy_node()
    ctx.try_shutdown()


def test_every_kind_has_its_ros_type_and_range() -> None:
    for name, info in TABLE.specs.items():
        d = descriptor_for(info)
        assert d.type == TYPES[name], name
        assert d.read_only is not info.spec.runtime
        assert info.spec.description in d.description
    axis = descriptor_for(TABLE.specs['axis'])
    assert (axis.floating_point_range[0].from_value, axis.floating_point_range[0].to_value) == \
        (-1.0, 1.0)  # per element
    assert descriptor_for(TABLE.specs['count']).integer_range[0].to_value == 9


def test_declared_with_their_types_empty_arrays_included(node: Node) -> None:
    config = declare_config(node, TABLE, {'wheels': ['/rw1', '/rw2']}, 'test')
    assert config.wheels == ('/rw1', '/rw2') and config.group.names == ()
    # group.names, empty, is declared as strings (typed, not set), not as rclpy's guess (bytes)
    for name, kind in TYPES.items():
        assert node.describe_parameter(name).type == kind, name


def test_a_required_parameter_no_file_gave_is_declared_typed_without_a_value(node: Node) -> None:
    out = declare_from_specs(node, TABLE.specs.values(), {})
    assert out['wheels'] is None  # the table then refuses it as required
    assert node.describe_parameter('wheels').type == PT.PARAMETER_STRING_ARRAY


# ------------------------------------------- the start values of the real nodes' tables
def test_a_node_starts_from_a_shared_section_with_another_nodes_keys(tmp_path) -> None:
    """`/**:` holding wheel keys, the ROS way to share values: the spacecraft node's start
    values leave them to the wheels; a typo in the same section is refused, with "did you mean"."""
    from rw_ros.model.spacecraft import SPACECRAFT
    from rw_ros.nodes.runtime import read_start_values
    from rw_ros.params.errors import ParameterError

    path = tmp_path / 'shared.yaml'
    text = ("/**:\n  ros__parameters:\n    publish_rate: 50.0\n    wheel:\n      inertia: 0.05\n"
            "/spacecraft_node:\n  ros__parameters:\n    wheels: ['/rw1']\n"
            '    inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]\n')
    path.write_text(text, encoding='utf-8')
    argv = ['spacecraft_node', '--ros-args', '--params-file', str(path)]
    files, flat = read_start_values(argv, 'spacecraft_node', SPACECRAFT)
    assert files == [str(path)] and flat['publish_rate'] == 50.0 and 'wheel.inertia' not in flat
    path.write_text(text.replace('inertia: 0.05', 'inertai: 0.05'), encoding='utf-8')
    with pytest.raises(ParameterError, match="'wheel.inertai'.*did you mean 'wheel.inertia'"):
        read_start_values(argv, 'spacecraft_node', SPACECRAFT)


def test_a_start_refusal_names_where_each_value_came_from(tmp_path) -> None:
    """`-p publish_rate:=300.0` against physics_rate of the default or of a file: each named."""
    from rw_ros.model.wheel.parameters import WHEEL
    from rw_ros.nodes.runtime import read_start_values
    from rw_ros.params.errors import ParameterError

    argv = ['wheel_node', '--ros-args', '-p', 'publish_rate:=300.0']
    with pytest.raises(ParameterError) as err:
        read_start_values(argv, 'wheel_node', WHEEL)
    assert "'physics_rate' = 1000.0 (the default; publish_rate = 300.0 in -p)" in str(err.value)
    path = tmp_path / 'wheel.yaml'
    path.write_text('/**:\n  ros__parameters:\n    physics_rate: 700.0\n', encoding='utf-8')
    argv[2:2] = ['--params-file', str(path)]
    with pytest.raises(ParameterError) as err:
        read_start_values(argv, 'wheel_node', WHEEL)
    assert f"'physics_rate' = 700.0 (from {path}; publish_rate = 300.0 in -p)" in str(err.value)
