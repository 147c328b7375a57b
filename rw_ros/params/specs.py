"""Parameter specs for every node: one table per node, built from a frozen dataclass.

A node's parameters are the fields of a frozen dataclass; each field carries a `Spec` (kind, unit,
description, range, run-time flag) as metadata, declared with `param(...)`. Groups are nested
dataclasses named like the dotted prefix (`gains.k` is field `k` of the field `gains`).
`ParamTable(config_cls, relations)` turns such a dataclass into the table the node declares its
ROS parameters from, the offline tools read YAML through, and both validate with, so a value is
accepted or refused by the same rule everywhere.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from rw_ros.params.errors import ParameterError

# Kinds of parameter values, named as ROS names parameter types.
DOUBLE = 'double'
DOUBLE_ARRAY = 'double_array'
STRING = 'string'
STRING_ARRAY = 'string_array'
INTEGER = 'integer'
BOOL = 'bool'

_NUMBER_WORDS = {1: 'one', 2: 'two', 3: 'three', 4: 'four', 9: 'nine'}


@dataclass(frozen=True)
class Spec:
    """How one parameter is described, typed and bounded (bounds are inclusive unless open).

    `length` is the exact length of an array (None: any length); ranges and choices of an array
    apply to each element. `required` parameters have no default: the file must give them.
    """

    kind: str
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    runtime: bool = False
    choices: tuple[str, ...] = ()
    length: int | None = None
    required: bool = False
    empty_ok: bool = False  # a STRING that may be '' (an optional name, '' for none)

    def allowed(self) -> str:
        """Describe the allowed values in words, for error messages."""
        if self.choices:
            what = 'one of ' + ', '.join(repr(c) for c in self.choices)
            if self.kind == STRING_ARRAY:
                what = f'{self._list_of("strings")}, each {what}'
            return self._required_prefix() + what
        what = {
            DOUBLE: 'a double (e.g. 1.0; an integer such as 1 means 1.0)',
            DOUBLE_ARRAY: self._list_of('doubles') + self._example(),
            STRING: "a string ('' for none)" if self.empty_ok else 'a non-empty string',
            STRING_ARRAY: self._list_of('non-empty strings') + ", e.g. ['/rw1', '/rw2']",
            INTEGER: 'an integer',
            BOOL: 'true or false',
        }[self.kind]
        bounds = []
        if self.low is not None:
            bounds.append(('> ' if self.low_open else '>= ') + _fmt(self.low))
        if self.high is not None:
            bounds.append(('< ' if self.high_open else '<= ') + _fmt(self.high))
        unit = f' {self.unit}' if self.unit and self.unit != '-' else ''
        if bounds:
            each = ', each' if self.kind == DOUBLE_ARRAY else ''
            what += f'{each} ' + ' and '.join(bounds) + unit
        return self._required_prefix() + what

    def _required_prefix(self) -> str:
        return 'required (no default): ' if self.required else ''

    def _list_of(self, what: str) -> str:
        if self.length is None:
            return f'a list of {what}'
        return f'a list of {_NUMBER_WORDS.get(self.length, str(self.length))} {what}'

    def _example(self) -> str:
        if self.length == 3:
            return ', e.g. [0.0, 0.0, 1.0]'
        if self.length is None:
            return ', e.g. [0.1, 0.2]'
        if self.length == 9:
            return ', e.g. [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]'
        return ', e.g. [' + ', '.join(['0.0'] * (self.length - 1) + ['1.0']) + ']'


def _fmt(x: float) -> str:
    return repr(float(x)) if isinstance(x, float) else str(x)


def param(default: Any, kind: str, unit: str, description: str, **kw: Any) -> Any:
    """Declare a dataclass field with its parameter spec as metadata (`Spec` keywords in kw)."""
    return field(default=default, metadata={'spec': Spec(kind, unit, description, **kw)})


@dataclass(frozen=True)
class ParamInfo:
    """One parameter as ROS sees it: dotted name, default (None if required) and spec."""

    name: str
    default: Any
    spec: Spec


class _Missing:
    """The value shown for a required parameter that no file gave."""

    def __repr__(self) -> str:
        return '<not given>'


MISSING = _Missing()

C = TypeVar('C')


class ParamTable(Generic[C]):
    """The parameter table of one node, from its frozen config dataclass.

    `relations(config, source)` checks the rules that involve more than one parameter and raises
    `ParameterError`; `start_relations(config, source)` those that hold for a starting
    configuration only (not checked on a run-time change: the wheel's initial speed within
    wheel.max_speed); `flat_overrides(config)` gives flat values that differ from the fields as
    stored (the wheel's `friction.static`, stored as None for "= coulomb", resolved).
    """

    def __init__(self, config_cls: type[C],
                 relations: Callable[[C, str], None] | None = None,
                 flat_overrides: Callable[[C], Mapping[str, Any]] | None = None,
                 start_relations: Callable[[C, str], None] | None = None) -> None:
        self.config_cls = config_cls
        self._relations = relations
        self._start_relations = start_relations
        self._flat_overrides = flat_overrides
        self._fields: dict[str, tuple[str, ...]] = {}  # dotted name -> path of field names
        specs: dict[str, Spec] = {}
        self._collect(config_cls, (), specs)
        defaults = self.to_flat(config_cls())
        self.specs: dict[str, ParamInfo] = {
            n: ParamInfo(n, None if s.required else defaults[n], s) for n, s in specs.items()}
        self.runtime: frozenset[str] = frozenset(n for n, s in specs.items() if s.runtime)

    def _collect(self, cls: type, path: tuple[str, ...], specs: dict[str, Spec]) -> None:
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            if 'spec' in f.metadata:
                name = '.'.join((*path, f.name))
                specs[name] = f.metadata['spec']
                self._fields[name] = (*path, f.name)
            else:  # a group: a nested dataclass built by default_factory
                self._collect(type(f.default_factory()), (*path, f.name), specs)  # type: ignore

    # ----------------------------------------------------------------- config -> flat
    def to_flat(self, config: C) -> dict[str, Any]:
        """Flatten a config to dotted ROS parameter names, ROS-typed (arrays as lists)."""
        out: dict[str, Any] = {}
        for name, path in self._fields.items():
            value: Any = config
            for part in path:
                value = getattr(value, part)
            out[name] = list(value) if isinstance(value, tuple) else value
        if self._flat_overrides is not None:
            out.update(self._flat_overrides(config))
        return out

    # ----------------------------------------------------------------- flat -> config
    def check_value(self, name: str, value: Any, source: str = '') -> Any:
        """Check one value against its parameter's type and range; return it in canonical form."""
        info = self.specs.get(name)
        if info is None:
            raise ParameterError(name, value, unknown_parameter(name, self.specs), source)
        return check_spec(info.spec, name, value, source)

    def from_flat(self, values: Mapping[str, Any], source: str = '', base: C | None = None,
                  start: bool = True, origin: Callable[[str], str] | None = None) -> C:
        """Build a validated config from dotted names over `base` (default: the defaults).

        Without `base`, every required parameter must be among `values`; `start` false (a
        run-time change) skips the rules that only a starting configuration must meet.
        `origin(name)` says where a value not among `values` came from (default: "the default"
        without `base`, "the running value" with it), for a rule between parameters that
        refuses such a value: it is not blamed on `source`.
        """
        checked = {name: self.check_value(name, value, source) for name, value in values.items()}
        if base is None:
            for name, info in self.specs.items():
                if info.spec.required and name not in checked:
                    raise ParameterError(name, MISSING, info.spec.allowed(), source)
            base = self.config_cls()
            origin = origin or (lambda _: 'the default')
        config = self._replace_fields(base, (), checked)
        try:
            if self._relations is not None:
                self._relations(config, source)
            if start and self._start_relations is not None:
                self._start_relations(config, source)
        except ParameterError as err:
            if err.name in checked or not checked:
                raise
            given = ', '.join(f'{n} = {v!r}' for n, v in checked.items())
            where = f' in {source}' if source else ''
            told = (origin or (lambda _: 'the running value'))(err.name)
            raise ParameterError(err.name, err.value, err.allowed, source,
                                 origin=f'{told}; {given}{where}') from None
        return config

    def _replace_fields(self, obj: Any, path: tuple[str, ...], checked: dict[str, Any]) -> Any:
        changes: dict[str, Any] = {}
        for f in dataclasses.fields(obj):
            here = (*path, f.name)
            if 'spec' in f.metadata:
                name = '.'.join(here)
                if name in checked:
                    changes[f.name] = checked[name]
            elif any(self._fields[n][:len(here)] == here for n in checked):
                changes[f.name] = self._replace_fields(getattr(obj, f.name), here, checked)
        return dataclasses.replace(obj, **changes) if changes else obj

    def replace(self, config: C, changes: Mapping[str, Any],
                source: str = 'runtime change') -> C:
        """Apply run-time changes atomically; read-only parameters are refused with a reason."""
        for name, value in changes.items():
            if name in self.specs and name not in self.runtime:
                raise ParameterError(name, value, 'read-only while running (structural: restart '
                                     'the node to change it)', source)
        return self.from_flat(changes, source, base=config, start=False)


def unknown_parameter(name: str, known: Mapping[str, Any]) -> str:
    """The rule an unknown parameter breaks: known names only, the closest ones suggested."""
    close = difflib.get_close_matches(name, list(known), n=3, cutoff=0.6)
    if close:
        return f'unknown parameter; did you mean {" or ".join(repr(c) for c in close)}?'
    examples = ', '.join(list(known)[:3])
    return f'unknown parameter; the node\'s --help lists the known ones (e.g. {examples})'


def check_spec(spec: Spec, name: str, value: Any, source: str = '') -> Any:
    """Check a value against a spec; return it canonical (an integer given for a double is the
    double it means, as users write `inertia: 1` or `-p command_timeout:=1`; a bool is not)."""
    bad = ParameterError(name, value, spec.allowed(), source)
    if spec.kind in (DOUBLE_ARRAY, STRING_ARRAY):
        if isinstance(value, (str, bytes, Mapping)):
            raise bad
        try:
            items = list(value)
        except TypeError:
            raise bad from None
        if spec.length is not None and len(items) != spec.length:
            raise bad
        scalar = DOUBLE if spec.kind == DOUBLE_ARRAY else STRING
        if not all(_scalar_ok(scalar, spec, v) for v in items):
            raise bad
        return tuple(float(v) if scalar == DOUBLE else v for v in items)
    if not _scalar_ok(spec.kind, spec, value):
        raise bad
    if spec.kind == DOUBLE:
        return float(value)
    if spec.kind == INTEGER:
        return int(value)
    return value


def _scalar_ok(kind: str, spec: Spec, value: Any) -> bool:
    """Whether one scalar (or array element) is of `kind` and within the spec's range/choices."""
    if kind == DOUBLE:
        if isinstance(value, bool) or not isinstance(value, (float, int)):
            return False
        try:
            x = float(value)
        except OverflowError:  # an integer beyond the doubles
            return False
        return math.isfinite(x) and in_range(x, spec)
    if kind == STRING:
        return isinstance(value, str) and (bool(value) or spec.empty_ok) and (not spec.choices
                                                            or value in spec.choices)
    if kind == INTEGER:
        return not isinstance(value, bool) and isinstance(value, int) and in_range(value, spec)
    if kind == BOOL:
        return isinstance(value, bool)
    raise AssertionError(kind)  # pragma: no cover


def in_range(x: float, spec: Spec) -> bool:
    """Whether x lies within the spec's bounds (inclusive unless open)."""
    if spec.low is not None and (x < spec.low or (spec.low_open and x == spec.low)):
        return False
    if spec.high is not None and (x > spec.high or (spec.high_open and x == spec.high)):
        return False
    return True
