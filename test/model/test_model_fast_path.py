"""The wheel core's fast path gives the regime walk's state bit for bit, wherever it applies.

`Wheel._fast_steps` takes the steps that are certain to be one event-free `affine` segment and
evaluates the same formulas; every other step goes through `segments.run_step`. Each case runs
the same wheel twice, once with the fast path switched off, and compares every output field.
"""

from __future__ import annotations

import dataclasses
import random

import numpy as np
import pytest
from model_helpers import random_case

from rw_ros.model import Wheel, config_from_flat
from rw_ros.model.wheel import Output
from rw_ros.model.wheel.output import make_output

SEED_WHEEL = {'model': 'proposed', 'physics_rate': 1000.0, 'publish_rate': 100.0,
              'wheel.inertia': 0.031, 'wheel.max_speed': 680.0, 'wheel.max_torque': 0.08,
              'friction.coulomb': 0.002, 'friction.viscous': 1e-6, 'friction.static': 0.003,
              'motor.torque_constant': 0.029, 'motor.back_emf_constant': 0.029,
              'motor.resistance': 2.0, 'motor.max_current': 3.0, 'motor.bus_voltage': 28.0,
              'motor.speed_limit': 600.0, 'motor.speed_limit_gain': 18.05,
              'imbalance.static': 15e-6, 'imbalance.dynamic': 4e-6, 'command_timeout': 0.35,
              'wheel.initial_speed': 3.0}


def _slow(wheel: Wheel) -> Wheel:
    wheel._fast_steps = lambda count, jf: 0  # the regime walk only
    return wheel


def _same(a: Output, b: Output) -> None:
    for f in dataclasses.fields(Output):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert x.tobytes() == y.tobytes(), f.name
        else:
            assert x == y, (f.name, x, y)


def _run(flat: dict, script: list[tuple[str, float, int]], alpha: float = 0.0,
         inputs: bool = False) -> int:
    """Both wheels through the script; every cycle's outputs compared; fast steps taken."""
    config = config_from_flat(flat)
    fast, slow = Wheel(config, '/rw'), _slow(Wheel(config, '/rw'))
    taken = [0]
    fast_steps = fast._fast_steps

    def counting(count: int, jf: list) -> int:
        n = fast_steps(count, jf)
        taken[0] += n
        return n

    fast._fast_steps = counting
    n = config.steps_per_publish
    for k, (mode, value, cycles) in enumerate(script):
        for wheel in (fast, slow):
            wheel.set_body_acceleration([0.0, 0.0, alpha * (-1) ** k])
            if not inputs:
                wheel.set_command(mode, value)
        for _ in range(cycles):
            if inputs:  # a command in the middle of the interval
                outs = [w.advance(n, [(n // 2, lambda w=w, m=mode, v=value: w.set_command(m, v))])
                        for w in (fast, slow)]
            else:
                outs = [w.advance(n) for w in (fast, slow)]
            _same(*outs)
    return taken[0]


def test_seed_wheel_through_every_event() -> None:
    """Breakaway, the Stribeck band, zero crossings, the EMF and limiter pieces, the timeout."""
    script = [('torque', 0.05, 60), ('torque', -0.08, 120), ('idle', 0.0, 30),
              ('current', 2.5, 1500), ('torque', -0.02, 50), ('current', 0.0, 50)]
    assert _run(SEED_WHEEL, script) > 10000


def test_on_an_accelerating_body_and_with_inputs_inside_intervals() -> None:
    """A held body acceleration, commands at step 5 of 10."""
    assert _run(SEED_WHEEL, [('torque', 0.03, 40), ('torque', -0.05, 40)], alpha=0.02,
                inputs=True) > 500


@pytest.mark.parametrize('model', ['ideal', 'near_ideal'])
def test_models_without_a_motor(model: str) -> None:
    """The torque is the command itself."""
    flat = {k: v for k, v in SEED_WHEEL.items() if not k.startswith(('motor', 'imbalance'))}
    assert _run(dict(flat, model=model), [('torque', 0.05, 30), ('torque', -0.05, 60),
                                           ('idle', 0.0, 20)]) > 500


DRIVE_TERMS = {'motor.ripple': 0.02, 'motor.cogging': 2e-4, 'motor.torque_noise': 1e-5,
               'motor.driver_time_constant': 1e-3}


@pytest.mark.parametrize('terms', [['motor.ripple'], ['motor.cogging'], ['motor.torque_noise'],
                                   ['motor.driver_time_constant'], list(DRIVE_TERMS)])
def test_ripple_cogging_noise_and_a_lagging_driver(terms: list[str]) -> None:
    """The varying-drive loop (K_t and the added torque per step) and a settled lagging current:
    through breakaway, the limiter, the EMF piece and reversals, on an accelerating body."""
    flat = dict(SEED_WHEEL, **{name: DRIVE_TERMS[name] for name in terms})
    script = [('torque', 0.05, 60), ('torque', -0.08, 120), ('idle', 0.0, 30),
              ('current', 2.5, 1500), ('torque', -0.02, 50), ('current', 0.0, 50)]
    assert _run(flat, script, alpha=0.02) > 10000
    assert _run(flat, script[:2], inputs=True) > 500


@pytest.mark.parametrize('model', ['ideal', 'near_ideal', 'proposed', 'lagging'])
def test_at_rest_held_by_stiction(model: str) -> None:
    """From rest: idle, a torque within breakaway, breakaway, a coast back to rest, on a body
    at rest and on an accelerating one."""
    flat = dict(SEED_WHEEL, **{'wheel.initial_speed': 0.0, 'command_timeout': 0.0})
    if model == 'lagging':
        flat['motor.driver_time_constant'] = 2e-3
    else:
        flat['model'] = model
    script = [('idle', 0.0, 20), ('torque', 0.002, 20), ('torque', 0.05, 2), ('idle', 0.0, 400)]
    assert _run(flat, script) > 3000
    assert _run(flat, script, alpha=1e-3) > 400


@pytest.mark.parametrize('seed', range(20))
def test_random_wheels(seed: int) -> None:
    """The invariants' random wheels and command sequences (lag, noise, ripple included)."""
    cfg, commands = random_case(random.Random(seed))
    steps = sum(cycles for _, _, cycles in commands) * config_from_flat(cfg).steps_per_publish
    # the fast path ran (at least 40 % of the steps in every one of these cases): a wheel whose
    # fast path never takes a step would pass the comparison alone
    assert _run(cfg, commands, alpha=0.01 * (seed % 3)) > steps // 4


def test_the_wheels_output_is_the_dataclass_it_declares() -> None:
    """`make_output` (the wheel's cheap constructor) gives what `Output(...)` gives: the same
    type and fields, frozen, replaceable; a value too many or too few is an error."""
    out = Wheel(config_from_flat(SEED_WHEEL), '/rw').advance(10)
    values = [getattr(out, f.name) for f in dataclasses.fields(Output)]
    assert type(out) is Output
    _same(out, Output(*values))
    _same(make_output(*values), Output(*values))
    assert vars(out).keys() == vars(Output(*values)).keys()
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.speed_rad_s = 1.0  # type: ignore[misc]
    assert dataclasses.replace(out, mode='idle').mode == 'idle'
    with pytest.raises(ValueError):
        make_output(*values[:-1])
    with pytest.raises(ValueError):
        make_output(*values, 0.0)
