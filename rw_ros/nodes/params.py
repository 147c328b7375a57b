"""Declaring ROS 2 parameters from the core's specs; reading params files from the command line.

Reusable by every node whose parameters are described by `rw_ros.params.specs.Spec`: the
descriptor carries description, unit, inclusive range and read-only flag; the core's own checks
(open bounds, relations between parameters) stay in the core.
"""

from __future__ import annotations

import array
from collections.abc import Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rcl_interfaces.msg import ParameterType as PT
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rw_ros.interface.names import fqn
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.loader import parse_value, rcl_params_text, rcl_value_text
from rw_ros.params.specs import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    STRING,
    STRING_ARRAY,
    ParamInfo,
    Spec,
    check_spec,
)

NO_UPPER_BOUND = 1e300
"""The finite stand-in for "no bound" in a ROS floating-point range (ROS needs finite bounds)."""

_INT64_MIN, _INT64_MAX = -(2**63), 2**63 - 1

_TYPES = {DOUBLE: PT.PARAMETER_DOUBLE, DOUBLE_ARRAY: PT.PARAMETER_DOUBLE_ARRAY,
          STRING: PT.PARAMETER_STRING, STRING_ARRAY: PT.PARAMETER_STRING_ARRAY,
          INTEGER: PT.PARAMETER_INTEGER, BOOL: PT.PARAMETER_BOOL}
_PARAMETER_TYPES = {DOUBLE: Parameter.Type.DOUBLE, DOUBLE_ARRAY: Parameter.Type.DOUBLE_ARRAY,
                    STRING: Parameter.Type.STRING, STRING_ARRAY: Parameter.Type.STRING_ARRAY,
                    INTEGER: Parameter.Type.INTEGER, BOOL: Parameter.Type.BOOL}


def descriptor_for(info: ParamInfo) -> ParameterDescriptor:
    """Build the ParameterDescriptor of one spec: type, description with unit, range, read-only.

    Every kind maps to its ROS type; the range of a double array is that of each element (the
    core checks it; rclpy checks ranges of scalars only).
    """
    spec: Spec = info.spec
    unit = f' [{spec.unit}]' if spec.unit and spec.unit != '-' else ''
    desc = ParameterDescriptor(
        name=info.name,
        type=_TYPES[spec.kind],
        description=f'{spec.description}{unit}',
        additional_constraints=spec.allowed(),
        read_only=not spec.runtime,
    )
    if spec.low is None and spec.high is None:
        return desc
    if spec.kind in (DOUBLE, DOUBLE_ARRAY):
        low = -NO_UPPER_BOUND if spec.low is None else float(spec.low)
        high = NO_UPPER_BOUND if spec.high is None else float(spec.high)
        desc.floating_point_range = [FloatingPointRange(from_value=low, to_value=high, step=0.0)]
    elif spec.kind == INTEGER:
        low_i = _INT64_MIN if spec.low is None else int(spec.low)
        high_i = _INT64_MAX if spec.high is None else int(spec.high)
        desc.integer_range = [IntegerRange(from_value=low_i, to_value=high_i, step=0)]
    return desc


def to_python(value: Any) -> Any:
    """Turn a ROS parameter value into the plain Python the core checks (arrays to lists)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    if hasattr(value, 'tolist'):  # numpy arrays from some rclpy versions
        return value.tolist()
    return value


def declare_from_specs(node: Node, specs: Iterable[ParamInfo], values: Mapping[str, Any],
                       ignore_overrides: bool = False) -> dict[str, Any]:
    """Declare each spec once with its descriptor and value; return the values ROS settled on.

    `values` are the node's starting values (already validated). Unless `ignore_overrides`,
    the values rcl read from the command line (params files, `-p`) win, as ROS does; a value
    rclpy refuses raises `ParameterError`.
    """
    out: dict[str, Any] = {}
    for info in specs:
        value = values.get(info.name, info.default)
        empty = isinstance(value, (list, tuple)) and not value
        if (value is None and info.spec.required) or empty:
            # Typed, without a value: rclpy would type an empty list as a byte array.
            value = _PARAMETER_TYPES[info.spec.kind]
        try:
            param = node.declare_parameter(info.name, value, descriptor_for(info),
                                           ignore_override=ignore_overrides)
        except InvalidParameterTypeException as exc:
            # rcl typed an override `1` as an integer: declare the double it means instead.
            param = _declare_override_as_double(node, info, _override_value(exc))
        except (ParameterException, TypeError, ValueError) as exc:
            raise ParameterError(info.name, _override_value(exc), info.spec.allowed(),
                                 'command line') from None
        got = to_python(param.value)
        out[info.name] = [] if empty and got is None else got
    return out


def _declare_override_as_double(node: Node, info: ParamInfo, text: object) -> Parameter:
    """Declare a double (array) parameter from the text of an override rcl typed otherwise."""
    refused = ParameterError(info.name, text, info.spec.allowed(), 'command line')
    if info.spec.kind not in (DOUBLE, DOUBLE_ARRAY) or not isinstance(text, str):
        raise refused
    try:
        value = check_spec(info.spec, info.name, parse_value(text), 'command line')
    except ParamsFileError:
        raise refused from None
    value = list(value) if isinstance(value, tuple) else value
    return node.declare_parameter(info.name, value, descriptor_for(info), ignore_override=True)


def as_declared_kind(param: Parameter, spec: Spec) -> Parameter:
    """The parameter as its spec's kind when an integer (array) was given for a double (array).

    rcl types a value `1` as an integer and would refuse it for a double parameter before any
    validation of ours; a user writing `ros2 param set ... command_timeout 1` means 1.0.
    """
    value = param.value
    if spec.kind == DOUBLE and param.type_ == Parameter.Type.INTEGER:
        return Parameter(param.name, Parameter.Type.DOUBLE, float(value))
    if spec.kind == DOUBLE_ARRAY and param.type_ == Parameter.Type.INTEGER_ARRAY:
        return Parameter(param.name, Parameter.Type.DOUBLE_ARRAY, [float(x) for x in value])
    return param


def _override_value(exc: Exception) -> object:
    """The refused value, as far as rclpy's exception tells it."""
    text = str(exc)
    marker = "' to '"
    if marker in text:
        return text.split(marker, 1)[1].split("'", 1)[0]
    return text


def _ros_options(argv: Sequence[str], flags: tuple[str, ...]) -> Iterator[tuple[str, str]]:
    """Yield (flag, value) for each of `flags` inside every `--ros-args` block, in order."""
    in_ros = False
    it = iter(argv)
    for arg in it:
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg in flags:
            value = next(it, None)
            if value is not None:
                yield arg, value


def rcl_arguments(argv: Sequence[str], directory: str) -> list[str]:
    """`argv` for rclpy.init with every params file and `-p` value that mixes integers and
    doubles in a list given as the doubles it means (a copy written into `directory`).

    rw_ros has read and checked these already (`read_start_values`), and the node runs with
    what it read; rcl still parses them, and refuses such a list.
    """
    out: list[str] = []
    in_ros = False
    it = iter(argv)
    for arg in it:
        out.append(arg)
        if arg == '--ros-args':
            in_ros = True
        elif arg == '--':
            in_ros = False
        elif in_ros and arg in ('--params-file', '-p', '--param'):
            value = next(it, None)
            if value is None:
                break
            if arg == '--params-file':
                text = rcl_params_text(value)
                if text is not None:
                    value = str(Path(directory) / f'{len(out)}_{Path(value).name}')
                    Path(value).write_text(text, encoding='utf-8')
            else:
                target, sep, text = value.partition(':=')
                canonical = rcl_value_text(text) if sep else None
                if canonical is not None:
                    value = f'{target}:={canonical}'
            out.append(value)
    return out


def params_files_from_args(argv: Sequence[str]) -> list[str]:
    """List the `--params-file FILE` arguments inside every `--ros-args` block, in order."""
    return [path for _, path in _ros_options(argv, ('--params-file',))]


def overrides_from_args(argv: Sequence[str], node_fqn: str) -> list[tuple[str, str]]:
    """(name, value text) of each `-p name:=value` for the node, in order, as rcl applies them.

    `-p node:name:=value` applies to the node whose name (or fully qualified name) is `node`.
    A rule without `:=` is kept with the whole rule as its name, so the check refuses it.
    """
    out = []
    base_name = node_fqn.rsplit('/', 1)[-1]
    for _, rule in _ros_options(argv, ('-p', '--param')):
        target, sep, text = rule.partition(':=')
        if not sep:
            out.append((rule, ''))
            continue
        node, colon, name = target.rpartition(':')
        if colon and node not in (base_name, node_fqn):
            continue
        out.append((name, text))
    return out


def node_name_from_args(argv: Sequence[str], name: str, namespace: str = '/') -> str:
    """Best guess of the node's fully qualified name from `-r __ns:=` / `-r __node:=` remaps."""
    for _, rule in _ros_options(argv, ('-r', '--remap')):
        target, _, value = rule.rpartition(':=')
        target = target.split(':', 1)[1] if ':' in target else target
        if target == '__ns':
            namespace = value
        elif target in ('__node', '__name'):
            name = value
    return fqn(namespace, name)
