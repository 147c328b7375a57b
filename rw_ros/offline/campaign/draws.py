"""The draws of a campaign run: from (campaign seed, run id) alone, and what they change.

Run k's dispersion i draws from `numpy.random.SeedSequence(seed, spawn_key=(k, i))`: the same
numbers whatever the number of runs, of workers or the order they run in, and an entry added to
the file leaves the others' draws as they were. Each dispersion draws the same count of numbers
in every run (a failure draws its chance, its wheel and its time even when it does not happen),
so one entry's values never shift another's.

Every run also has its own noise: each wheel's `random_seed` (the seed of its torque noise and
its tachometer's, `rw_ros.model.wheel.state`) is drawn from the run's own stream
`SeedSequence(seed, spawn_key=(k, NOISE_STREAM))`, one per wheel in the loop's order, and recorded
in the table as `<wheel>.random_seed` (the base file's `random_seed` is not used). A dispersion
of `random_seed` sets it instead for the wheels it names (its own column then records it). The
wheels are the loop's only random source (spacecraft_node and the controller draw nothing).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation
from scipy.stats import truncnorm

from rw_ros.model.wheel.inputs import ParameterInput
from rw_ros.offline.campaign.spec import WHEELS, CampaignSpec, Dispersion, node_label, node_table
from rw_ros.offline.loop import LoopSetup, WheelEvent, wheel_node_name


@dataclass(frozen=True)
class RunDraw:
    """What run `run_id` drew: the table's values, the parameters to set, the wheel events."""

    run_id: int
    values: dict[str, Any]  # column -> drawn value, in the table's order
    overrides: dict[str, dict[str, Any]]  # node fqn -> {parameter: value}
    events: tuple[WheelEvent, ...]


NOISE_SEED = 'random_seed'
"""The wheels' noise seed parameter: each run draws its own unless a dispersion sets it."""
NOISE_STREAM = 2**32 - 1
"""The spawn key entry of a run's noise seeds (a dispersion's entry counts from 0)."""
NOISE_SEED_END = 2**53
"""Noise seeds are drawn in [0, 2**53): exact as a float too, in any tool that opens the table."""


def run_rng(seed: int, run_id: int, entry: int) -> np.random.Generator:
    """The random stream of dispersion `entry` in run `run_id` of a campaign with `seed`."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(run_id, entry)))


def sample(d: Dispersion, rng: np.random.Generator, size: int) -> NDArray[Any]:
    """`size` draws of a normal, uniform, truncated normal or choice dispersion."""
    if d.distribution == 'normal':
        return rng.normal(d.mean, d.std, size)
    if d.distribution == 'uniform':
        return rng.uniform(d.low, d.high, size)
    if d.distribution == 'truncated_normal':
        a, b = (d.low - d.mean) / d.std, (d.high - d.mean) / d.std
        return np.asarray(truncnorm.rvs(a, b, loc=d.mean, scale=d.std, size=size,
                                        random_state=rng))
    if d.distribution == 'choice':
        picks = rng.choice(len(d.values), size=size, p=np.asarray(d.weights))
        return np.array([d.values[i] for i in picks], dtype=object)
    raise ValueError(f'not a sampled distribution: {d.distribution!r}')


def rotation_deg(d: Dispersion, rng: np.random.Generator) -> NDArray[np.float64]:
    """A small random rotation's vector, deg: each component normal, std `std_deg`."""
    return rng.normal(0.0, d.std_deg, 3)


def draw_run(spec: CampaignSpec, run_id: int) -> RunDraw:
    """Run `run_id`'s draws of every dispersion, and the parameters and events they give."""
    values: dict[str, Any] = {}
    overrides: dict[str, dict[str, Any]] = {}
    events: list[WheelEvent] = []
    for i, d in enumerate(spec.dispersions):
        rng = run_rng(spec.seed, run_id, i)
        nodes = spec.node_fqns(d)
        targets = [(n,) for n in nodes] if d.per_wheel else [nodes]
        for target in targets:
            label = _column(d, target[0]) if d.per_wheel else d.label
            if d.distribution == 'failure':
                events += _failure(spec, d, rng, label, target, values)
                continue
            for fqn in target:  # a shared draw sets every node of the target alike
                overrides.setdefault(fqn, {})
            drawn = _draw_parameter(spec, d, rng, label, target, overrides)
            values.update(drawn)
    seeds = noise_seeds(spec, run_id, overrides)
    for fqn, seed in seeds.items():
        overrides.setdefault(fqn, {})[NOISE_SEED] = seed
    columns = {noise_column(fqn): seed for fqn, seed in seeds.items()}
    return RunDraw(run_id, {**columns, **values}, overrides, tuple(events))


def noise_column(wheel_fqn: str) -> str:
    """The table's column of a wheel's drawn noise seed: `rw1.random_seed`."""
    return f'{node_label(wheel_fqn)}.{NOISE_SEED}'


def noise_seeds(spec: CampaignSpec, run_id: int,
                overrides: dict[str, dict[str, Any]]) -> dict[str, int]:
    """Run `run_id`'s noise seed of every wheel whose `random_seed` no dispersion set (wheel
    fqn -> seed); one drawn per wheel of the loop in any case, so which wheels a dispersion
    seeds never shifts the others' seeds."""
    rng = run_rng(spec.seed, run_id, NOISE_STREAM)
    wheels = [wheel_node_name(ns) for ns in spec.setup.wheels]
    drawn = rng.integers(0, NOISE_SEED_END, size=len(wheels))
    return {fqn: int(s) for fqn, s in zip(wheels, drawn, strict=True)
            if NOISE_SEED not in overrides.get(fqn, {})}


def as_recorded(draw: RunDraw, row: Mapping[str, Any]) -> RunDraw:
    """Run `draw` as its table `row` recorded it: every drawn value the row holds must be the
    drawn one, to the last digit (a ValueError names the first that is not); a noise seed the
    row lacks (a table from before runs had their own) is left to the base file, as then."""
    values = dict(draw.values)
    overrides = {fqn: dict(flat) for fqn, flat in draw.overrides.items()}
    for fqn, flat in overrides.items():
        column = noise_column(fqn)
        if column in values and column not in row:
            del values[column], flat[NOISE_SEED]
    for column, value in values.items():
        held = row.get(column, value)
        same = held == value or (isinstance(held, float) and isinstance(value, float)
                                 and math.isnan(held) and math.isnan(value))
        if not same:
            raise ValueError(f'{column} is {held!r} in the table, {value!r} drawn again')
    return dataclasses.replace(draw, values=values, overrides=overrides)


def _column(d: Dispersion, wheel_fqn: str) -> str:
    """A per-wheel column: `rw1.friction.coulomb` for `wheels.friction.coulomb`."""
    prefix = f'{node_label(WHEELS)}.'
    own = node_label(wheel_fqn)
    return f'{own}.{d.label[len(prefix):]}' if d.label.startswith(prefix) else f'{d.label}.{own}'


def _draw_parameter(spec: CampaignSpec, d: Dispersion, rng: np.random.Generator, label: str,
                    target: Sequence[str], overrides: dict[str, dict[str, Any]]
                    ) -> dict[str, Any]:
    """Draw one value set and apply it to every node of `target`; the table's columns."""
    if d.distribution == 'rotation':
        rotvec = rotation_deg(d, rng)
        for fqn in target:
            base = _current(spec, fqn, d.parameter, overrides)
            overrides[fqn][d.parameter] = rotate(base, rotvec)
        return {**{f'{label}.rotvec_deg[{j}]': float(v) for j, v in enumerate(rotvec)},
                f'{label}.angle_deg': float(np.linalg.norm(rotvec))}
    drawn = sample(d, rng, max(1, len(d.index)))
    for fqn in target:
        base = _current(spec, fqn, d.parameter, overrides)
        if not d.index:
            overrides[fqn][d.parameter] = _applied(d, base, drawn[0])
            continue
        new = list(base)
        side = math.isqrt(len(new))
        for j, idx in enumerate(d.index):
            new[idx] = _applied(d, base[idx], drawn[j])
            if d.symmetric:
                new[(idx % side) * side + idx // side] = new[idx]
        overrides[fqn][d.parameter] = new
    if not d.index:
        return {label: _plain(drawn[0])}
    return {f'{label}[{idx}]': _plain(drawn[j]) for j, idx in enumerate(d.index)}


def _plain(value: Any) -> Any:
    """A drawn value as a plain Python value (float, int, bool or str)."""
    return value.item() if isinstance(value, np.generic) else value


def _applied(d: Dispersion, base: Any, x: Any) -> Any:
    x = _plain(x)
    if d.apply == 'scale':
        return float(base) * float(x)
    if d.apply == 'add':
        return float(base) + float(x)
    return x


def _current(spec: CampaignSpec, fqn: str, parameter: str,
             overrides: dict[str, dict[str, Any]]) -> Any:
    """The parameter's value so far in this run: an earlier dispersion's, else the base's."""
    if parameter in overrides.get(fqn, {}):
        return overrides[fqn][parameter]
    return _base_flat(spec, fqn)[parameter]


_BASE: dict[tuple[int, str], tuple[CampaignSpec, dict[str, Any]]] = {}


def _base_flat(spec: CampaignSpec, fqn: str) -> dict[str, Any]:
    """The base loop's flat parameters of a node, kept per spec (flattening costs more than
    every draw of a run)."""
    key = (id(spec), fqn)
    kept = _BASE.get(key)
    if kept is None or kept[0] is not spec:
        if len(_BASE) > 64:
            _BASE.clear()
        kept = _BASE[key] = (spec, node_table(fqn).to_flat(_config(spec.setup, fqn)))
    return kept[1]


def _config(setup: LoopSetup, fqn: str) -> Any:
    from rw_ros.offline.campaign.spec import CONTROLLER_NODE, SPACECRAFT_NODE

    if fqn == SPACECRAFT_NODE:
        return setup.spacecraft
    if fqn == CONTROLLER_NODE:
        return setup.controller
    return next(c for ns, c in setup.wheels.items() if wheel_node_name(ns) == fqn)


def rotate(base: Sequence[float], rotvec_deg: NDArray[np.float64]) -> list[float]:
    """A unit 3-vector turned by the rotation, or a quaternion (x y z w) composed with it (the
    rotation in the body frame: body' = body · δ)."""
    delta = Rotation.from_rotvec(np.radians(rotvec_deg))
    if len(base) == 3:
        axis = delta.apply(np.asarray(base, dtype=float))
        return (axis / np.linalg.norm(axis)).tolist()
    return (Rotation.from_quat(base) * delta).as_quat().tolist()


def _failure(spec: CampaignSpec, d: Dispersion, rng: np.random.Generator, label: str,
             target: Sequence[str], values: dict[str, Any]) -> list[WheelEvent]:
    """A failure's columns (`label.wheel` unless per wheel, `label.time_s`) and its event."""
    happens = bool(rng.random() < d.probability)
    pick = int(rng.integers(len(target)))
    time_s = float(rng.uniform(*d.time_s)) if d.time_s[1] > d.time_s[0] else d.time_s[0]
    fqn = target[pick]
    namespace = next(ns for ns in spec.setup.wheels if wheel_node_name(ns) == fqn)
    if not d.per_wheel:
        values[f'{label}.wheel'] = namespace if happens else ''
    values[f'{label}.time_s'] = time_s if happens else math.nan
    if not happens:
        return []
    fault = ParameterInput.of({f'fault.{d.fault}': d.value})
    return [WheelEvent(time_s, namespace, fault)]


def dispersed_setup(spec: CampaignSpec, draw: RunDraw) -> LoopSetup:
    """The base loop with run `draw`'s parameters, each node's validated by its own table."""
    source = f'run {draw.run_id} of campaign {spec.source}'
    setup = spec.setup
    wheels = dict(setup.wheels)
    changes: dict[str, Any] = {}
    for fqn, flat in draw.overrides.items():
        if not flat:
            continue
        config = node_table(fqn).from_flat(flat, source, base=_config(setup, fqn))
        if fqn in (wheel_node_name(ns) for ns in wheels):
            wheels[next(ns for ns in wheels if wheel_node_name(ns) == fqn)] = config
        else:
            changes['spacecraft' if config.__class__ is setup.spacecraft.__class__
                    else 'controller'] = config
    return dataclasses.replace(setup, wheels=wheels, **changes)
