"""Every value the wheel's parameter table accepts keeps every output finite (issue 14, point 2).

Each bound of each parameter, alone and in random combinations with the others at theirs, is
run for a few simulated seconds with commands and bus voltage at the largest values the core
accepts (1e9): no output field may be NaN or infinite.
"""

from __future__ import annotations

import dataclasses
import math
import random
from typing import Any

import numpy as np
import pytest

from rw_ros.model.wheel import IMPLAUSIBLE, Output, Wheel
from rw_ros.model.wheel.parameters import HARMONIC_SETS, MODELS, TELEMETRY_RATES, WHEEL
from rw_ros.params.specs import DOUBLE, DOUBLE_ARRAY, in_range

# the cost of a run, not its finiteness (the telemetry rates do not reach the core's step)
FIXED = ('publish_rate', 'physics_rate', *(f'telemetry.{n}' for n in TELEMETRY_RATES))
COMMANDS = [('torque', IMPLAUSIBLE), ('torque', -IMPLAUSIBLE), ('current', IMPLAUSIBLE),
            ('speed', IMPLAUSIBLE), ('speed', -IMPLAUSIBLE)]


def _bounds(name: str) -> list[Any]:
    """The extreme values a parameter accepts (the open bound's nearest double inside)."""
    spec = WHEEL.specs[name].spec
    out = []
    for bound, is_open, toward in ((spec.low, spec.low_open, math.inf),
                                   (spec.high, spec.high_open, -math.inf)):
        if bound is not None:
            v = float(bound)
            out.append(math.nextafter(v, toward) if is_open else v)
    if spec.kind == DOUBLE_ARRAY:  # -v where the range allows it (not for non-negative ones)
        return ([[v, -v if in_range(-v, spec) else v, v] for v in out]
                + [[v, 0.0, 0.0] for v in out])
    return out


BOUNDED = [n for n, info in WHEEL.specs.items()
           if info.spec.kind in (DOUBLE, DOUBLE_ARRAY) and n not in FIXED]


def _finite(out: Output) -> str | None:
    for f in dataclasses.fields(out):
        v = getattr(out, f.name)
        if isinstance(v, float) and not math.isfinite(v):
            return f.name
        if isinstance(v, np.ndarray) and not np.isfinite(v).all():
            return f.name
    return None


def _run(flat: dict[str, Any], command: tuple[str, float], cycles: int = 200) -> str | None:
    """The first non-finite field over `cycles` cycles of 10 steps, or None."""
    config = WHEEL.from_flat(flat)
    wheel = Wheel(config)
    wheel.set_command(*command)
    wheel.set_bus_voltage(IMPLAUSIBLE)
    for k in range(cycles):
        bad = _finite(wheel.advance(10, []))
        if bad:
            return f'{bad} at cycle {k}'
    return None


def test_every_bounded_parameter_has_an_upper_bound() -> None:
    """Physical limits are stated for every double, so the descriptors carry them too."""
    unbounded = [n for n in BOUNDED if WHEEL.specs[n].spec.high is None]
    assert unbounded == []


@pytest.mark.parametrize('name', BOUNDED)
def test_each_bound_alone_keeps_the_output_finite(name: str) -> None:
    for value in _bounds(name):
        for model in MODELS:
            for command in COMMANDS:
                flat = {'model': model, name: value}
                if name == 'friction.coulomb':
                    flat['friction.static'] = value
                try:
                    WHEEL.from_flat(flat)
                except ValueError:
                    continue  # a relation refuses it (e.g. a zero axis)
                assert _run(flat, command, cycles=50) is None, (name, value, model, command)


def test_random_combinations_of_bounds_keep_the_output_finite() -> None:
    rng = random.Random(14)
    tried = 0
    for _ in range(50):  # about one in four is refused by a relation
        flat: dict[str, Any] = {'model': rng.choice(MODELS)}
        for name in BOUNDED:
            flat[name] = rng.choice([*_bounds(name), WHEEL.specs[name].default])
        flat['friction.static'] = max(flat['friction.static'], flat['friction.coulomb'])
        for kind in HARMONIC_SETS:  # a set's arrays are of one length (a relation)
            names = [f'imbalance.harmonics.{kind}_{what}'
                     for what in ('numbers', 'coefficients', 'phases')]
            n = len(flat[names[0]])
            for name in names[1:]:
                if len(flat[name]) != n:
                    flat[name] = _bounds(name)[-1][:n]
        if flat['wheel.max_speed'] > 0.0:
            flat['wheel.initial_speed'] = math.copysign(
                min(abs(flat['wheel.initial_speed']), flat['wheel.max_speed']),
                flat['wheel.initial_speed'])
        try:
            WHEEL.from_flat(flat)
        except ValueError:
            continue
        tried += 1
        command = rng.choice(COMMANDS)
        assert _run(flat, command) is None, (flat, command)
    assert tried >= 30
