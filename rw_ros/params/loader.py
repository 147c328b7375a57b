"""Read ROS 2 parameter YAML files the way ROS does, for the offline simulator and the tests.

A file has one section per node (`/rw1/wheel_node:`, `/**:`, `/**/wheel_node:`, or nested
namespaces `rw1: wheel_node:`), each with `ros__parameters:`. A bare `wheel_node:` means the node
`/wheel_node` in the root namespace. The sections matching the node are merged in file order, as
rcl does; sections for other nodes are ignored; ROS's own keys are skipped; unknown keys are
refused by the node's table (`ParamTable.from_flat`), with one exception: a key of a wildcard
section (`/**:`, `/*/x:`) that another kind of rw_ros node knows is left to that node, as a
ROS node ignores the keys it does not declare (`read_params_file(..., own=...)`). A key that no
rw_ros node knows is a typo wherever it stands, and is refused.

A file is read defensively, since whatever a rig hands a node must end in one clear refusal:
it must be at most `MAX_FILE_BYTES` (checked before reading it), UTF-8, nested at most
`MAX_DEPTH` deep, without anchors or aliases (`&a`, `*a`, `<<: *a`: an alias bomb grows
exponentially) and without a key given twice in one mapping. It is parsed once.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import yaml
import yaml.reader
from yaml.constructor import ConstructorError
from yaml.events import AliasEvent, CollectionStartEvent, ScalarEvent

from rw_ros.interface.names import DEFAULT_WHEEL_FQN
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.input_files import read_text
from rw_ros.params.specs import unknown_parameter

DEFAULT_NODE = DEFAULT_WHEEL_FQN
ROS_OWN_KEYS = ('use_sim_time', 'start_type_description_service')
ROS_OWN_PREFIXES = ('qos_overrides.',)


MAX_FILE_BYTES = 256 * 1024
"""Largest params file read: about a hundred times a three-wheel file (a few kB)."""

MAX_DEPTH = 32
"""Deepest nesting of mappings and lists: a deep namespace with parameter groups needs ~10."""


class _RosYamlLoader(yaml.SafeLoader):
    """PyYAML's safe loader reading `1e-6` as a double, as rcl does; refusing aliases, anchors,
    duplicate keys and nesting beyond MAX_DEPTH, each while composing, before any value is built.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        """Compose one node, refusing an alias, an anchor or one level too many."""
        event = self.peek_event()
        if isinstance(event, AliasEvent):
            raise ConstructorError(None, None, f'YAML alias *{event.anchor} refused (aliases '
                                   'and anchors are not allowed in a params file)',
                                   event.start_mark)
        if isinstance(event, (ScalarEvent, CollectionStartEvent)) and event.anchor is not None:
            raise ConstructorError(None, None, f'YAML anchor &{event.anchor} refused (aliases '
                                   'and anchors are not allowed in a params file)',
                                   event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ConstructorError(None, None, f'nested deeper than {MAX_DEPTH} levels',
                                       event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> dict[Any, Any]:
        """Build a mapping, refusing a key given twice and a key that is not a scalar."""
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                raise ConstructorError(None, None, 'a mapping key that is not a plain value',
                                       key_node.start_mark)
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise ConstructorError(None, None, f'key {key!r} given twice in one mapping '
                                       f'(first {seen[key]})', key_node.start_mark)
            seen[key] = f'at line {key_node.start_mark.line + 1}'
        return super().construct_mapping(node, deep=deep)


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


def _not_others(flat: dict[str, Any], own: Collection[str], known: Collection[str],
                source: str) -> dict[str, Any]:
    """A wildcard section's keys without those of other nodes (`known`, every node's names); a
    key no node knows is refused."""
    for key, value in flat.items():
        if key not in known and key not in ROS_OWN_KEYS and not key.startswith(ROS_OWN_PREFIXES):
            raise ParameterError(key, value, unknown_parameter(key, known), source)
    return {k: v for k, v in flat.items() if k in own or k not in known}


def parameters_for_node(doc: Any, node_fqn: str = DEFAULT_NODE, source: str = '<yaml>',
                        own: Collection[str] | None = None,
                        known: Collection[str] = ()) -> dict[str, Any]:
    """Merge the flat parameters of every section of a parsed file that matches `node_fqn`.

    With `own` (the node's parameter names) and `known` (those of every rw_ros node, see
    `rw_ros.model.tables`), a key of a wildcard section that is not the node's but another
    node's is dropped: it is shared with that node, not meant for this one. A key there that no
    rw_ros node knows is refused, with the closest names of any node.
    """
    merged: dict[str, Any] = {}
    matched = False
    for pattern, params in _sections(doc, '', source):
        if node_matches(pattern, node_fqn):
            matched = True
            flat = flatten(params)
            wildcard = '*' in pattern and own is not None
            merged.update(_not_others(flat, own, {*own, *known}, source) if wildcard
                          else flat)
    if not matched:
        raise ParamsFileError(f'{source}: no section matches node {node_fqn!r} (a section is '
                              "'/**:', '/**/wheel_node:' or the full name like "
                              "'/rw1/wheel_node:'; a bare 'wheel_node:' is /wheel_node only)")
    return {k: v for k, v in merged.items()
            if k not in ROS_OWN_KEYS and not k.startswith(ROS_OWN_PREFIXES)}


def _read_text(path: Path) -> str:
    """The file's text: refused if unreadable, not a regular file (a FIFO with no writer would
    hang the reader), larger than MAX_FILE_BYTES or not UTF-8 (`input_files.read_text`)."""
    return read_text(path, 'params file', ParamsFileError, MAX_FILE_BYTES, name=str(path))


def parse_yaml(text: str, source: str) -> Any:
    """Parse one YAML document with the params-file rules; a refusal names `source`."""
    loader = None
    try:
        # the reader refuses a non-printable character (a NUL byte) already here
        loader = _RosYamlLoader(text)  # a SafeLoader subclass
        loader.name = source  # marks in messages name the file, not "<unicode string>"
        return loader.get_single_data()
    except yaml.MarkedYAMLError as exc:  # one line: what, and where (not PyYAML's snippet)
        mark = exc.problem_mark or exc.context_mark
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        what = '; '.join(str(x) for x in (exc.context, exc.problem) if x)
        raise ParamsFileError(f'{source}: not valid YAML{where}: {what}') from None
    except yaml.reader.ReaderError as exc:  # a character YAML does not allow (NUL, ...)
        code = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise ParamsFileError(f'{source}: not valid YAML: character U+{code:04X} at offset '
                              f'{exc.position} is not allowed in YAML text') from None
    except yaml.YAMLError as exc:
        raise ParamsFileError(f'{source}: not valid YAML: {" ".join(str(exc).split())}') from None
    except RecursionError:  # a backstop: MAX_DEPTH refuses nesting long before this
        raise ParamsFileError(f'{source}: nested too deeply') from None
    finally:
        if loader is not None:
            loader.dispose()


def read_params_file(path: str | Path, node_fqn: str = DEFAULT_NODE,
                     own: Collection[str] | None = None,
                     known: Collection[str] = ()) -> dict[str, Any]:
    """Read a ROS parameter YAML file and return the node's flat parameters (not validated).

    `own`, `known`: the node's parameter names and every node's, to leave another node's keys
    in wildcard sections to it (see `parameters_for_node`).
    """
    path = Path(path)
    doc = parse_yaml(_read_text(path), str(path))
    if doc is None:
        raise ParamsFileError(f'{path}: the file is empty')
    return parameters_for_node(doc, node_fqn, str(path), own, known)


def _doubles_where_mixed(value: Any) -> tuple[Any, bool]:
    """The value with every list mixing integers and doubles made all doubles; whether any was.

    doc/interface.md lets an integer stand for a double; rcl refuses a list of both
    ("Sequence should be of same type"), so it is handed the doubles the list means.
    """
    if isinstance(value, Mapping):
        changed = False
        out = {}
        for k, v in value.items():
            out[k], c = _doubles_where_mixed(v)
            changed = changed or c
        return out, changed
    if isinstance(value, list):
        numbers = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if numbers and any(isinstance(v, float) for v in value) \
                and any(isinstance(v, int) for v in value):
            return [float(v) for v in value], True
        return value, False
    return value, False


def rcl_params_text(path: str | Path) -> str | None:
    """A params file's text for rcl with mixed integer and double lists made doubles, or None
    when the file has none (rcl then reads the file itself)."""
    path = Path(path)
    doc, changed = _doubles_where_mixed(parse_yaml(_read_text(path), str(path)))
    return yaml.safe_dump(doc, default_flow_style=None, allow_unicode=True) if changed else None


def rcl_value_text(text: str) -> str | None:
    """A `-p` value's text for rcl with a mixed integer and double list made doubles, or None
    when it is not such a list."""
    value, changed = _doubles_where_mixed(parse_value(text))
    return '[' + ', '.join(repr(v) for v in value) + ']' if changed else None


def parse_value(text: str, source: str = '-p') -> Any:
    """A command-line value (`-p name:=VALUE`) read as rcl reads it: one YAML value."""
    if len(text) > MAX_FILE_BYTES:
        raise ParamsFileError(f'{source}: a value of {len(text)} characters')
    value = parse_yaml(text, source)
    return '' if value is None and text.strip() == '' else value


def namespace_of(node_fqn: str) -> str:
    """Namespace of a fully qualified node name (`/rw1/wheel_node` -> `/rw1`)."""
    ns = node_fqn.rsplit('/', 1)[0]
    return ns or '/'
