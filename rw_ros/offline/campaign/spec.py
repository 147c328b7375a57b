"""A campaign file (`rw-ros campaign FILE`, doc/interface.md): the base loop, what is dispersed.

    params_file: closed_loop.yaml   # the base closed loop (relative to this file), as rw-ros loop
    duration: 300.0                 # s of every run
    seed: 2024                      # the campaign seed: run k draws from (seed, k) alone
    runs: 200                       # how many runs (rw-ros campaign --runs overrides)
    settle_threshold: 0.01          # deg (optional; default rw-ros loop's)
    dispersions:
      - {node: /spacecraft_node, parameter: inertia, index: [0, 4, 8],
         distribution: normal, std: 0.05, apply: scale}
      - {node: wheels, per_wheel: true, parameter: wheel.axis, distribution: rotation,
         std_deg: 0.1}
      - {node: wheels, distribution: failure, fault: seized, probability: 0.1,
         time: [10.0, 290.0]}

Every entry is checked here, before any run, and a bad one is refused with a `ParameterError`
naming the entry's key, the value and what is allowed. A drawn value the node's own table
refuses (a friction drawn negative) fails that run only, with the table's message.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rw_ros.interface import names
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.offline.loop import CONTROLLER_NODE, SPACECRAFT_NODE, LoopSetup, wheel_node_name
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.input_files import read_text
from rw_ros.params.specs import BOOL, DOUBLE, DOUBLE_ARRAY, INTEGER, STRING

WHEELS = 'wheels'
"""`node: wheels`: every wheel of the loop (one value for all, or one each with per_wheel)."""
DISTRIBUTIONS = ('normal', 'uniform', 'truncated_normal', 'choice', 'rotation', 'failure')
APPLY = ('set', 'scale', 'add')
"""How a drawn number becomes the parameter: it is the value, a factor on the base value, or an
offset added to it."""
FROZEN = frozenset({'publish_rate', 'physics_rate', 'control_rate', 'wheels', 'joint_name',
                    'frame_id', 'command_mode', 'model'})
"""Parameters a campaign may not disperse: they shape the loop (its rates and wheel lists),
which every run must share."""
_KEYS = {'node', 'parameter', 'distribution', 'per_wheel', 'apply', 'index', 'symmetric', 'mean',
         'std', 'low', 'high', 'values', 'weights', 'std_deg', 'fault', 'value', 'probability',
         'time', 'name'}
_TOP_KEYS = {'params_file', 'duration', 'seed', 'runs', 'settle_threshold', 'dispersions'}


@dataclass(frozen=True)
class Dispersion:
    """One entry of `dispersions`, checked; `label` prefixes its columns in the table."""

    node: str                 # a node's fully qualified name, or WHEELS
    parameter: str            # dotted parameter name ('' for a failure: `fault` says which)
    distribution: str
    label: str
    per_wheel: bool = False
    apply: str = 'set'
    index: tuple[int, ...] = ()  # the array elements drawn (one value each); () for a scalar
    symmetric: bool = False   # a row-major square matrix: element (r, c) also sets (c, r)
    mean: float = 0.0
    std: float = 0.0
    low: float = -math.inf
    high: float = math.inf
    values: tuple[Any, ...] = ()
    weights: tuple[float, ...] = ()
    std_deg: float = 0.0      # rotation: std of each rotation-vector component, deg
    fault: str = ''           # failure: the fault.* parameter set at the drawn time
    value: Any = True         # failure: its value then
    probability: float = 0.0  # failure: that the run has one
    time_s: tuple[float, float] = (0.0, 0.0)  # failure: the uniform range of its time, s


@dataclass(frozen=True)
class CampaignSpec:
    """A checked campaign file: the base loop, the duration (s), the seed, the dispersions."""

    source: str
    params_file: Path
    setup: LoopSetup
    duration_s: float
    seed: int
    runs: int | None
    settle_threshold_deg: float
    dispersions: tuple[Dispersion, ...]

    def node_fqns(self, dispersion: Dispersion) -> tuple[str, ...]:
        """The nodes one dispersion acts on (every wheel's for `node: wheels`)."""
        if dispersion.node == WHEELS:
            return tuple(wheel_node_name(ns) for ns in self.setup.wheels)
        return (dispersion.node,)


def load_campaign(path: str | Path, default_settle_deg: float) -> CampaignSpec:
    """Read and check a campaign file and its base params file (`load_loop`)."""
    source = str(path)
    text = read_text(path, 'campaign file', ParamsFileError)  # refuses a FIFO, a directory
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ParamsFileError(f'campaign file {source!r} is not YAML: {exc}') from None
    return campaign_of(doc, source, Path(path).parent, default_settle_deg)


def campaign_of(doc: Any, source: str, folder: Path, default_settle_deg: float,
                params_file: Path | None = None) -> CampaignSpec:
    """Check a parsed campaign file (`source` names it in errors); its params_file is relative
    to `folder`, unless `params_file` is given instead (a kept copy, for a rerun)."""
    from rw_ros.offline.loop import load_loop

    if not isinstance(doc, Mapping):
        raise ParamsFileError(f'campaign file {source!r}: expected a mapping with the keys '
                              f'{sorted(_TOP_KEYS)}')
    _no_unknown(doc, _TOP_KEYS, source, '')
    base = doc.get('params_file')
    if not isinstance(base, str) or not base:
        raise ParameterError('params_file', base, 'the path of a closed-loop params file, '
                             'relative to the campaign file', source)
    params_file = params_file if params_file is not None else (folder / base).resolve()
    setup = load_loop(params_file)
    duration = _number(doc, 'duration', source, low=0.0, low_open=True, required=True)
    seed = doc.get('seed')
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError('seed', seed, 'an integer >= 0 (the campaign seed)', source)
    runs = doc.get('runs')
    if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
        raise ParameterError('runs', runs, 'an integer >= 1', source)
    settle = _number(doc, 'settle_threshold', source, low=0.0, low_open=True,
                     default=default_settle_deg)
    entries = doc.get('dispersions', [])
    if not isinstance(entries, list):
        raise ParameterError('dispersions', entries, 'a list of dispersions', source)
    spec = CampaignSpec(source, params_file, setup, duration, seed, runs, settle, ())
    dispersions = tuple(check_dispersion(spec, entry, f'dispersions[{i}]')
                        for i, entry in enumerate(entries))
    labels = [d.label for d in dispersions]
    for label in labels:
        if labels.count(label) > 1:
            raise ParameterError('dispersions', label, 'one entry per name (give `name:` to '
                                 'tell two apart)', source)
    return CampaignSpec(source, params_file, setup, duration, seed, runs, settle, dispersions)


def check_dispersion(spec: CampaignSpec, entry: Any, where: str) -> Dispersion:
    """One `dispersions` entry checked against the loop (nodes, parameters, numbers)."""
    source = spec.source
    if not isinstance(entry, Mapping):
        raise ParameterError(where, entry, 'a mapping (node, parameter, distribution, ...)',
                             source)
    _no_unknown(entry, _KEYS, source, where)
    dist = entry.get('distribution')
    if dist not in DISTRIBUTIONS:
        raise ParameterError(f'{where}.distribution', dist,
                             'one of ' + ', '.join(DISTRIBUTIONS), source)
    node = _node(spec, entry.get('node'), f'{where}.node')
    per_wheel = entry.get('per_wheel', False)
    if not isinstance(per_wheel, bool) or (per_wheel and node != WHEELS):
        raise ParameterError(f'{where}.per_wheel', per_wheel,
                             'true or false, and true only with node: wheels', source)
    if dist == 'failure':
        return _failure(spec, entry, where, node, per_wheel)
    parameter = entry.get('parameter')
    info = _parameter(spec, node, parameter, f'{where}.parameter')
    apply = entry.get('apply', 'set')
    numeric = info.kind in (DOUBLE, DOUBLE_ARRAY)
    if apply not in APPLY or (apply != 'set' and not numeric):
        raise ParameterError(f'{where}.apply', apply, 'one of ' + ', '.join(APPLY)
                             + ' (scale and add for a number only)', source)
    index, symmetric = _index(entry, info, where, source, dist)
    kw: dict[str, Any] = {}
    if dist in ('normal', 'truncated_normal'):
        default_mean = {'set': None, 'scale': 1.0, 'add': 0.0}[apply]
        kw['mean'] = _number(entry, 'mean', source, where, default=default_mean,
                             required=default_mean is None)
        kw['std'] = _number(entry, 'std', source, where, low=0.0,
                            low_open=dist == 'truncated_normal', required=True)
    if dist in ('uniform', 'truncated_normal'):
        kw['low'] = _number(entry, 'low', source, where, required=True)
        kw['high'] = _number(entry, 'high', source, where, required=True)
        if not kw['low'] < kw['high']:
            raise ParameterError(f'{where}.high', kw['high'],
                                 f'a number > low = {kw["low"]!r}', source)
    if dist == 'choice':
        kw.update(_choice(entry, where, source, info.kind if apply == 'set' else DOUBLE))
    if dist == 'rotation':
        if info.kind != DOUBLE_ARRAY or info.length not in (3, 4):
            raise ParameterError(f'{where}.parameter', parameter, 'with distribution '
                                 'rotation, a unit 3-vector (wheel.axis) or a quaternion x y z '
                                 'w (initial_attitude)', source)
        kw['std_deg'] = _number(entry, 'std_deg', source, where, low=0.0, low_open=True,
                                high=30.0, required=True)
    elif dist != 'choice' and not numeric:
        raise ParameterError(f'{where}.distribution', dist, f'choice for {parameter!r} (a '
                             f'{info.kind}, not a number)', source)
    label = _label(entry, where, source, node, parameter, apply, dist)
    return Dispersion(node, parameter, dist, label, per_wheel, apply, index, symmetric, **kw)


def _no_unknown(doc: Mapping[str, Any], known: set[str], source: str, where: str) -> None:
    for key in doc:
        if key not in known:
            name = f'{where}.{key}' if where else str(key)
            raise ParameterError(name, doc[key], 'not a key here; the keys are '
                                 + ', '.join(sorted(known)), source)


def _number(doc: Mapping[str, Any], key: str, source: str, where: str = '', *,
            low: float | None = None, high: float | None = None, low_open: bool = False,
            required: bool = False, default: float | None = None) -> float:
    """A finite number of an entry, within [low, high] (or (low, ...] with low_open)."""
    name = f'{where}.{key}' if where else key
    value = doc.get(key, default)
    if value is None and not required:
        return math.nan
    bounds = ''.join([f', > {low!r}' if low is not None and low_open else
                      f', >= {low!r}' if low is not None else '',
                      f', <= {high!r}' if high is not None else ''])
    allowed = f'a finite number{bounds}' + (' (required)' if required else '')
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise ParameterError(name, value, allowed, source)
    value = float(value)
    if low is not None and (value < low or (low_open and value == low)) \
            or high is not None and value > high:
        raise ParameterError(name, value, allowed, source)
    return value


def _node(spec: CampaignSpec, node: Any, name: str) -> str:
    nodes = [SPACECRAFT_NODE, CONTROLLER_NODE, WHEELS,
             *(wheel_node_name(ns) for ns in spec.setup.wheels)]
    if node not in nodes:
        raise ParameterError(name, node, 'one of ' + ', '.join(nodes), spec.source)
    return node


def node_table(node: str) -> Any:
    """The parameter table of a node (spacecraft_node, the controller, or a wheel_node)."""
    from rw_ros.model.attitude import CONTROLLER
    from rw_ros.model.spacecraft import SPACECRAFT

    return {SPACECRAFT_NODE: SPACECRAFT, CONTROLLER_NODE: CONTROLLER}.get(node, WHEEL)


def _parameter(spec: CampaignSpec, node: str, parameter: Any, name: str) -> Any:
    """The spec of a dispersed parameter of the node's table."""
    table = node_table(node)
    if not isinstance(parameter, str) or parameter not in table.specs \
            or parameter.split('.')[-1] in FROZEN or parameter.startswith('fault.'):
        what = 'a parameter of ' + (names.WHEEL_NODE if table is WHEEL else node.strip('/'))
        raise ParameterError(name, parameter, f'{what}, not one that shapes the loop ('
                             f'{", ".join(sorted(FROZEN))}) nor a fault (distribution failure '
                             'sets those)', spec.source)
    info = table.specs[parameter]
    spec_ = getattr(info, 'spec', info)
    if spec_.kind not in (DOUBLE, DOUBLE_ARRAY, INTEGER, BOOL, STRING):
        raise ParameterError(name, parameter, 'a number, a list of numbers, an integer, '
                             'true/false or a string', spec.source)
    return spec_


def _index(entry: Mapping[str, Any], info: Any, where: str, source: str,
           dist: str) -> tuple[tuple[int, ...], bool]:
    """The drawn elements of an array parameter (default: all), and whether mirrored."""
    index = entry.get('index')
    symmetric = entry.get('symmetric', False)
    if info.kind != DOUBLE_ARRAY or dist == 'rotation':
        if index is not None or symmetric:
            raise ParameterError(f'{where}.index', index, 'only for a list parameter (and not '
                                 'with rotation, which turns the whole vector)', source)
        return (), False
    n = info.length
    if n is None:
        raise ParameterError(f'{where}.parameter', entry.get('parameter'), 'a list of a fixed '
                             'length', source)
    index = list(range(n)) if index is None else index if isinstance(index, list) else [index]
    if not index or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < n
                        for i in index) or len(set(index)) != len(index):
        raise ParameterError(f'{where}.index', entry.get('index'),
                             f'distinct integers from 0 to {n - 1}', source)
    side = math.isqrt(n)
    if not isinstance(symmetric, bool) or (symmetric and side * side != n):
        raise ParameterError(f'{where}.symmetric', symmetric, 'true or false (true only for '
                             'a row-major square matrix such as inertia)', source)
    if symmetric:
        mirrored = {(i % side) * side + i // side for i in index}
        if mirrored & set(index) - {i for i in index if i % side == i // side}:
            raise ParameterError(f'{where}.index', index, 'with symmetric, one element of '
                                 'each mirrored pair (e.g. [1, 2, 5] for the products)', source)
    return tuple(index), symmetric


def _choice(entry: Mapping[str, Any], where: str, source: str, kind: str) -> dict[str, Any]:
    values = entry.get('values')
    want = {DOUBLE: (int, float), DOUBLE_ARRAY: (int, float), INTEGER: (int,), BOOL: (bool,),
            STRING: (str,)}[kind]
    if not isinstance(values, list) or not values or any(
            not isinstance(v, want) or (isinstance(v, bool) and bool not in want)
            or (isinstance(v, float) and not math.isfinite(v)) for v in values):
        raise ParameterError(f'{where}.values', values, f'a non-empty list of values of the '
                             f'parameter\'s kind ({kind})', source)
    if kind in (DOUBLE, DOUBLE_ARRAY):
        values = [float(v) for v in values]
    weights = entry.get('weights')
    if weights is None:
        return {'values': tuple(values), 'weights': (1.0 / len(values),) * len(values)}
    if not isinstance(weights, list) or len(weights) != len(values) or any(
            isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w)
            or w < 0.0 for w in weights) or sum(weights) <= 0.0:
        raise ParameterError(f'{where}.weights', weights, f'{len(values)} numbers >= 0, one '
                             'per value, not all zero', source)
    total = float(sum(weights))
    return {'values': tuple(values), 'weights': tuple(float(w) / total for w in weights)}


def _failure(spec: CampaignSpec, entry: Mapping[str, Any], where: str, node: str,
             per_wheel: bool) -> Dispersion:
    """A wheel failure: fault.NAME set to `value` at a uniform random time, with a probability."""
    source = spec.source
    if node in (SPACECRAFT_NODE, CONTROLLER_NODE):
        raise ParameterError(f'{where}.node', node, 'with distribution failure, a wheel node or '
                             'wheels (one wheel of them chosen at random)', source)
    fault = entry.get('fault')
    faults = sorted(n.removeprefix('fault.') for n in WHEEL.specs if n.startswith('fault.'))
    if fault not in faults:
        raise ParameterError(f'{where}.fault', fault, 'one of ' + ', '.join(faults), source)
    info = WHEEL.specs[f'fault.{fault}']
    value = entry.get('value', True if info.spec.kind == BOOL else None)
    try:
        WHEEL.check_value(f'fault.{fault}', value, source)
    except ParameterError as exc:
        raise ParameterError(f'{where}.value', value, exc.allowed, source) from None
    probability = _number(entry, 'probability', source, where, low=0.0, high=1.0, required=True)
    times = entry.get('time')
    ok = isinstance(times, list) and len(times) == 2 and all(
        not isinstance(t, bool) and isinstance(t, (int, float)) and math.isfinite(t)
        for t in times)
    if not ok or not 0.0 <= times[0] <= times[1] <= spec.duration_s:
        raise ParameterError(f'{where}.time', times, f'[first, last] s, 0 <= first <= last <= '
                             f'duration = {spec.duration_s!r}', source)
    label = _label(entry, where, source, node, f'fault.{fault}', 'set', 'failure')
    return Dispersion(node, '', 'failure', label, per_wheel, fault=fault, value=value,
                      probability=probability, time_s=(float(times[0]), float(times[1])))


def node_label(node: str) -> str:
    """Short name of a node in column names: spacecraft, controller, rw1, wheels."""
    return {SPACECRAFT_NODE: 'spacecraft', CONTROLLER_NODE: 'controller'}.get(
        node, node.removesuffix(names.fqn('/', names.WHEEL_NODE)).strip('/').replace('/', '.'))


def _label(entry: Mapping[str, Any], where: str, source: str, node: str, parameter: str,
           apply: str, dist: str) -> str:
    name = entry.get('name')
    if name is not None and (not isinstance(name, str) or not name.strip()):
        raise ParameterError(f'{where}.name', name, 'a non-empty string', source)
    if name is None:
        name = f'{node_label(node)}.{parameter}'
    return name if apply == 'set' or dist == 'rotation' else f'{name}.{apply}'
