"""The model tests' shared wheels: a wheel by model and rate, runs, the busy wheel, random cases.

Imported by the test modules of the physics core (and by test_model_reference.py run as a
script, whose directory is then on sys.path), so that no test module imports another.
"""

from __future__ import annotations

import random

import numpy as np

from rw_ros.model import Wheel, config_from_flat

I_SEED = 0.031  # kg·m², seed test case
TC_SEED = 0.002  # N·m, seed test case


def make(model: str = 'near_ideal', rate_hz: float = 1000.0, **flat: object) -> Wheel:
    """A wheel of `model` at `rate_hz` physics, publishing at 100 Hz; `a__b=x` sets a.b."""
    values = {'model': model, 'physics_rate': rate_hz, 'publish_rate': 100.0}
    values.update({k.replace('__', '.'): v for k, v in flat.items()})
    return Wheel(config_from_flat(values))


def run(wheel: Wheel, duration_s: float, rate_out_hz: float = 100.0) -> list:
    """Outputs at t = 0, 1/rate_out, ... duration (initial state first)."""
    n = round(wheel.config.physics_rate / rate_out_hz)
    outs = [wheel.initial_output()]
    for _ in range(round(duration_s * rate_out_hz)):
        outs.append(wheel.advance(n))
    return outs


def speeds(outs: list) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, speed_rad_s) arrays of a list of outputs."""
    return (np.array([o.time_s for o in outs]), np.array([o.speed_rad_s for o in outs]))


def busy_wheel(rate_hz: float = 1000.0) -> Wheel:
    """Every disturbance and limit on, for the balances."""
    return make('proposed', rate_hz, friction__coulomb=TC_SEED, friction__static=0.003,
                friction__viscous=1e-5, friction__stribeck_speed=0.2, motor__max_current=2.0,
                motor__ripple=0.02, motor__cogging=2e-4, motor__torque_noise=1e-4,
                motor__driver_time_constant=2e-3, motor__speed_limit=150.0,
                motor__speed_limit_gain=0.5, wheel__max_speed=200.0,
                imbalance__static=1.5e-5, imbalance__dynamic=4e-6, wheel__inertia=1e-3,
                wheel__position=(0.1, 0.2, -0.3), wheel__axis=(0.0, 0.6, 0.8))


def profile(w: Wheel) -> list:
    """Spin up hard, coast, reverse through zero, hold below breakaway: outputs of every cycle."""
    outs = [w.initial_output()]
    for mode, value, dur in (('torque', 0.05, 4.0), ('idle', 0.0, 2.0), ('torque', -0.05, 6.0),
                             ('current', 0.05, 1.0), ('speed', 50.0, 3.0), ('torque', 0.0, 1.0)):
        w.set_command(mode, value)
        outs.extend(run(w, dur)[1:])
    return outs


CHOICES = {
    'physics_rate': [100.0, 1000.0, 10000.0], 'wheel.inertia': [2e-5, 1e-3, 0.031],
    'friction.coulomb': [0.0, 0.002, 0.01], 'friction.viscous': [0.0, 1e-6, 1e-4],
    'friction.stribeck_speed': [0.05, 1.0], 'wheel.max_speed': [0.0, 50.0, 600.0],
    'wheel.max_torque': [0.0, 0.05], 'motor.max_current': [0.0, 1.0],
    'motor.bus_voltage': [5.0, 28.0], 'motor.resistance': [0.5, 2.0],
    'motor.driver_time_constant': [0.0, 0.002], 'motor.speed_limit': [0.0, 300.0],
    'motor.speed_limit_gain': [0.0, 5.0], 'motor.ripple': [0.0, 0.05],
    'motor.cogging': [0.0, 1e-3], 'motor.torque_noise': [0.0, 1e-4],
}


def random_case(rng: random.Random) -> tuple[dict, list[tuple[str, float, int]]]:
    """A random valid config and a command sequence of (mode, value, cycles)."""
    cfg = {k: rng.choice(v) for k, v in CHOICES.items()}
    cfg['model'] = rng.choice(['ideal', 'near_ideal', 'proposed'])
    cfg['friction.static'] = cfg['friction.coulomb'] * rng.choice([1.0, 1.5, 3.0])
    cfg.update({'publish_rate': 100.0, 'imbalance.static': 1e-5, 'imbalance.dynamic': 1e-6})
    modes = ['idle', 'torque'] + (['current', 'speed'] if cfg['model'] == 'proposed' else [])
    scale = {'idle': 0.0, 'torque': 0.1, 'current': 3.0, 'speed': 400.0}
    commands = []
    for _ in range(12):
        mode = rng.choice(modes)
        commands.append((mode, rng.uniform(-1.0, 1.0) * scale[mode], rng.randint(1, 40)))
    return cfg, commands
