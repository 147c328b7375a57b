"""Read ROS 2 parameter YAML files the way ROS does, for the offline simulator and the tests.

A file has one section per node (`/rw1/wheel_node:`, `/**:`, `/**/wheel_node:`, or nested
namespaces `rw1: wheel_node:`), each with `ros__parameters:`. A bare `wheel_node:` means the node
`/wheel_node` in the root namespace. The sections matching the node are merged in file order, as
rcl does; sections for other nodes are ignored; ROS's own keys are skipped; unknown keys are
refused by `config_from_flat`.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from rw_ros.model.errors import ParamsFileError
from rw_ros.model.parameters import WheelConfig, config_from_flat

DEFAULT_NODE = '/wheel_node'
ROS_OWN_KEYS = ('use_sim_time', 'start_type_description_service')
ROS_OWN_PREFIXES = ('qos_overrides.',)


class _RosYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader, but reading `1e-6` as a double, as ROS's rcl YAML parser does."""


# YAML 1.1 (PyYAML) needs a dot and a signed exponent to call a scalar a float; rcl parses any
# strtod-readable number as a double, so `1e-6` is a double in a ROS params file.
_RosYamlLoader.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r'''^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                    |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                    |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                    |[-+]?\.(?:inf|Inf|INF)
                    |\.(?:nan|NaN|NAN))$''', re.X),
    list('-+0123456789.'))


def _pattern_regex(pattern: str) -> re.Pattern[str]:
    """Turn a node-name pattern (`/**`, `/*/wheel_node`, `wheel_node`) into a regex."""
    if not pattern.startswith('/'):
        pattern = '/' + pattern
    parts = [p for p in pattern.split('/') if p]
    rx = ''
    for part in parts:
        if part == '**':
            rx += '(?:/[^/]+)*'
        else:
            rx += '/' + '[^/]+'.join(re.escape(s) for s in part.split('*'))
    return re.compile(rx + r'\Z')


def node_matches(pattern: str, node_fqn: str) -> bool:
    """Whether a section key (a node name or wildcard pattern) addresses the node `node_fqn`."""
    return _pattern_regex(pattern).match(node_fqn) is not None


def flatten(params: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten nested parameters to dotted names (`wheel: {inertia: x}` → `wheel.inertia`)."""
    out: dict[str, Any] = {}
    for key, value in params.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _sections(doc: Any, path: str, source: str) -> list[tuple[str, Mapping[str, Any]]]:
    """Find every (node pattern, ros__parameters) pair of a parsed file, in file order."""
    if not isinstance(doc, Mapping):
        raise ParamsFileError(f'{source}: expected a mapping of node names at {path or "top"}')
    found: list[tuple[str, Mapping[str, Any]]] = []
    for key, value in doc.items():
        if key == 'ros__parameters':
            if not isinstance(value, Mapping):
                raise ParamsFileError(f'{source}: ros__parameters of {path!r} is not a mapping')
            found.append((path, value))
        elif isinstance(value, Mapping):
            found.extend(_sections(value, f'{path}/{str(key).strip("/")}', source))
        else:
            raise ParamsFileError(f'{source}: {key!r} under {path or "top"} is neither a node '
                                  'section nor ros__parameters')
    return found


def parameters_for_node(doc: Any, node_fqn: str = DEFAULT_NODE,
                        source: str = '<yaml>') -> dict[str, Any]:
    """Merge the flat parameters of every section of a parsed file that matches `node_fqn`."""
    merged: dict[str, Any] = {}
    matched = False
    for pattern, params in _sections(doc, '', source):
        if node_matches(pattern, node_fqn):
            matched = True
            merged.update(flatten(params))
    if not matched:
        raise ParamsFileError(f'{source}: no section matches node {node_fqn!r} (a section is '
                              "'/**:', '/**/wheel_node:' or the full name like "
                              "'/rw1/wheel_node:'; a bare 'wheel_node:' is /wheel_node only)")
    return {k: v for k, v in merged.items()
            if k not in ROS_OWN_KEYS and not k.startswith(ROS_OWN_PREFIXES)}


def read_params_file(path: str | Path, node_fqn: str = DEFAULT_NODE) -> dict[str, Any]:
    """Read a ROS parameter YAML file and return the node's flat parameters (not validated)."""
    path = Path(path)
    try:
        text = path.read_text(encoding='utf-8')
    except OSError as exc:
        raise ParamsFileError(f'cannot read params file {str(path)!r}: {exc.strerror}') from None
    try:
        doc = yaml.load(text, Loader=_RosYamlLoader)  # a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise ParamsFileError(f'{path}: not valid YAML: {exc}') from None
    if doc is None:
        raise ParamsFileError(f'{path}: the file is empty')
    return parameters_for_node(doc, node_fqn, str(path))


def load_config(path: str | Path, node_fqn: str = DEFAULT_NODE) -> WheelConfig:
    """Read and validate a wheel parameter file for `node_fqn`; raise with the offending name."""
    return config_from_flat(read_params_file(path, node_fqn), source=str(path))


def namespace_of(node_fqn: str) -> str:
    """Namespace of a fully qualified node name (`/rw1/wheel_node` -> `/rw1`)."""
    ns = node_fqn.rsplit('/', 1)[0]
    return ns or '/'
