"""Wheel parameters: frozen dataclasses with the contract's defaults, units, ranges and validation.

Each default lives here once. The ROS node declares its parameters from `parameter_specs()`,
the offline simulator reads YAML through `rw_ros.model.loader`, and both build a `WheelConfig`
with `config_from_flat`, so a value is accepted or refused by the same rule everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from rw_ros.model.errors import ParameterError

MODELS = ('ideal', 'near_ideal', 'proposed')

# Kinds of parameter values, named as ROS names parameter types.
DOUBLE = 'double'
DOUBLE_ARRAY = 'double_array'
STRING = 'string'
INTEGER = 'integer'
BOOL = 'bool'


@dataclass(frozen=True)
class Spec:
    """How one parameter is described, typed and bounded (bounds are inclusive unless open)."""

    kind: str
    unit: str
    description: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    runtime: bool = False
    choices: tuple[str, ...] = ()

    def allowed(self) -> str:
        """Describe the allowed values in words, for error messages."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        what = {
            DOUBLE: 'a double (written with a decimal point, e.g. 1.0)',
            DOUBLE_ARRAY: 'a list of three doubles, e.g. [0.0, 0.0, 1.0]',
            STRING: 'a non-empty string',
            INTEGER: 'an integer',
            BOOL: 'true or false',
        }[self.kind]
        bounds = []
        if self.low is not None:
            bounds.append(('> ' if self.low_open else '>= ') + _fmt(self.low))
        if self.high is not None:
            bounds.append(('< ' if self.high_open else '<= ') + _fmt(self.high))
        unit = f' {self.unit}' if self.unit and self.unit != '-' else ''
        return what + (' ' + ' and '.join(bounds) + unit if bounds else '')


def _fmt(x: float) -> str:
    return repr(float(x)) if isinstance(x, float) else str(x)


def _p(default: Any, kind: str, unit: str, description: str, **kw: Any) -> Any:
    """Declare a dataclass field with its parameter spec as metadata."""
    return field(default=default, metadata={'spec': Spec(kind, unit, description, **kw)})


@dataclass(frozen=True)
class WheelParams:
    """The flywheel: inertia, axis and position in the body frame, initial state, hard limits."""

    inertia: float = _p(0.031, DOUBLE, 'kg·m²', 'flywheel inertia about the spin axis',
                        low=1e-9, high=10.0)
    axis: tuple[float, float, float] = _p(
        (0.0, 0.0, 1.0), DOUBLE_ARRAY, '-', 'spin axis in the body frame (normalised)',
        low=-1e3, high=1e3)
    position: tuple[float, float, float] = _p(
        (0.0, 0.0, 0.0), DOUBLE_ARRAY, 'm', 'wheel centre in the body frame', low=-1e3,
        high=1e3)
    initial_speed: float = _p(0.0, DOUBLE, 'rad/s', 'wheel speed relative to the body at start',
                              low=-1e4, high=1e4)
    initial_angle: float = _p(0.0, DOUBLE, 'rad', 'wheel angle at start', low=-1e4, high=1e4)
    max_speed: float = _p(0.0, DOUBLE, 'rad/s', 'hard speed limit in every model; 0.0 disables',
                          low=0.0, high=1e4, runtime=True)
    max_torque: float = _p(0.0, DOUBLE, 'N·m', 'limit of the commanded motor torque; 0.0 disables',
                           low=0.0, high=1e3, runtime=True)


@dataclass(frozen=True)
class FrictionParams:
    """Bearing friction: Coulomb, viscous, breakaway (static) and the Stribeck speed."""

    coulomb: float = _p(0.0, DOUBLE, 'N·m', 'Coulomb friction torque', low=0.0, high=1e3,
                        runtime=True)
    viscous: float = _p(0.0, DOUBLE, 'N·m·s/rad', 'viscous friction coefficient', low=0.0,
                        high=1e3, runtime=True)
    # None means "equal to coulomb"; `breakaway_nm` resolves it.
    static: float | None = _p(None, DOUBLE, 'N·m',
                              'breakaway torque, at least coulomb (default: = coulomb)', low=0.0,
                              high=1e3, runtime=True)
    stribeck_speed: float = _p(0.1, DOUBLE, 'rad/s', 'Stribeck speed of the breakaway term',
                               low=1e-6, high=1e4, runtime=True)

    @property
    def breakaway_nm(self) -> float:
        """Breakaway (static) friction torque, N·m."""
        return self.coulomb if self.static is None else self.static


@dataclass(frozen=True)
class MotorParams:
    """Current-mode motor drive of the proposed model (Bialke): constants, limits, disturbances."""

    torque_constant: float = _p(0.029, DOUBLE, 'N·m/A', 'motor torque constant K_t',
                                low=1e-6, high=100.0)
    back_emf_constant: float = _p(0.029, DOUBLE, 'V·s/rad', 'back-EMF constant K_e', low=0.0,
                                  high=100.0)
    resistance: float = _p(1.0, DOUBLE, 'Ω', 'winding resistance R', low=1e-6, high=1e6)
    max_current: float = _p(0.0, DOUBLE, 'A', 'current limit I_max; 0.0 disables', low=0.0,
                            high=1e4, runtime=True)
    bus_voltage: float = _p(28.0, DOUBLE, 'V', 'bus voltage V_bus', low=0.0, high=1e4,
                            runtime=True)
    driver_time_constant: float = _p(0.0, DOUBLE, 's',
                                     'current-loop time constant; 0.0 = instantaneous',
                                     low=0.0, high=1e3, runtime=True)
    speed_limit: float = _p(0.0, DOUBLE, 'rad/s', 'overspeed limiter threshold; 0.0 disables',
                            low=0.0, high=1e4, runtime=True)
    speed_limit_gain: float = _p(0.0, DOUBLE, 'A·s/rad', 'overspeed limiter gain', low=0.0,
                                 high=1e3, runtime=True)
    ripple: float = _p(0.0, DOUBLE, '-', 'torque ripple fraction c_r', low=0.0, high=1.0,
                       high_open=True, runtime=True)
    ripple_harmonic: float = _p(36.0, DOUBLE, 'per rev', 'ripple cycles per revolution', low=0.0,
                                high=1e3)
    cogging: float = _p(0.0, DOUBLE, 'N·m', 'cogging torque amplitude', low=0.0, high=1e3,
                        runtime=True)
    cogging_harmonic: float = _p(36.0, DOUBLE, 'per rev', 'cogging cycles per revolution',
                                 low=0.0, high=1e3)
    torque_noise: float = _p(0.0, DOUBLE, 'N·m/√Hz',
                             'one-sided amplitude spectral density of white torque noise',
                             low=0.0, high=1e3, runtime=True)
    quiescent_power: float = _p(0.0, DOUBLE, 'W', 'electronics power at zero current', low=0.0,
                                high=1e4, runtime=True)
    regenerative: bool = _p(False, BOOL, '-', 'whether braking returns power to the bus',
                            runtime=True)


@dataclass(frozen=True)
class ImbalanceParams:
    """Flywheel imbalance: static (force) and dynamic (torque), with their rotor phases."""

    static: float = _p(0.0, DOUBLE, 'kg·m', 'static imbalance U_s', low=0.0, high=1.0,
                       runtime=True)
    dynamic: float = _p(0.0, DOUBLE, 'kg·m²', 'dynamic imbalance U_d', low=0.0, high=1.0,
                        runtime=True)
    static_phase: float = _p(0.0, DOUBLE, 'rad', 'angular position of the static imbalance',
                             low=-1e4, high=1e4, runtime=True)
    dynamic_phase: float = _p(0.0, DOUBLE, 'rad', 'angular position of the dynamic imbalance',
                              low=-1e4, high=1e4, runtime=True)


@dataclass(frozen=True)
class SpeedControlParams:
    """Gains of the wheel's own speed loop (speed mode)."""

    kp: float = _p(12.0, DOUBLE, 'A·s/rad', 'proportional gain of the speed loop', low=0.0,
                   high=1e6, runtime=True)
    ki: float = _p(42.0, DOUBLE, 'A/rad', 'integral gain of the speed loop', low=0.0,
                   high=1e6, runtime=True)


@dataclass(frozen=True)
class WheelConfig:
    """Every parameter of one wheel simulation, validated; see INTERFACE.md for the contract."""

    model: str = _p('proposed', STRING, '-', 'wheel model: ideal, near_ideal or proposed',
                    choices=MODELS)
    publish_rate: float = _p(100.0, DOUBLE, 'Hz', 'telemetry rate', low=1e-3, high=1e4)
    physics_rate: float = _p(1000.0, DOUBLE, 'Hz',
                             'integration rate, an integer multiple of publish_rate',
                             low=1e-3, high=1e6)
    frame_id: str = _p('body', STRING, '-', 'header frame of the spacecraft body')
    joint_name: str = _p('wheel', STRING, '-', 'joint name in joint_states')
    command_timeout: float = _p(0.0, DOUBLE, 's', 'idle after this long without a command; '
                                '0.0 disables', low=0.0, high=1e6, runtime=True)
    random_seed: int = _p(0, INTEGER, '-', 'seed of every random disturbance', low=0,
                          high=2**63 - 1)
    wheel: WheelParams = field(default_factory=WheelParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    motor: MotorParams = field(default_factory=MotorParams)
    imbalance: ImbalanceParams = field(default_factory=ImbalanceParams)
    speed_control: SpeedControlParams = field(default_factory=SpeedControlParams)

    @property
    def steps_per_publish(self) -> int:
        """Physics steps per telemetry cycle."""
        return round(self.physics_rate / self.publish_rate)

    @property
    def has_motor(self) -> bool:
        """Whether the model has the current-mode motor (current and speed commands)."""
        return self.model == 'proposed'


_GROUPS = ('wheel', 'friction', 'motor', 'imbalance', 'speed_control')


@dataclass(frozen=True)
class ParamInfo:
    """One parameter as ROS sees it: dotted name, default and spec."""

    name: str
    default: Any
    spec: Spec


def parameter_specs() -> list[ParamInfo]:
    """List every parameter of the contract with its default (as ROS declares it) and spec."""
    out: list[ParamInfo] = []
    for f in dataclasses.fields(WheelConfig):
        if f.name in _GROUPS:
            for g in dataclasses.fields(f.default_factory()):  # type: ignore[misc]
                out.append(ParamInfo(f'{f.name}.{g.name}', _ros_default(g.default),
                                     g.metadata['spec']))
        else:
            out.append(ParamInfo(f.name, f.default, f.metadata['spec']))
    return out


def _ros_default(value: Any) -> Any:
    if isinstance(value, tuple):
        return list(value)
    if value is None:  # friction.static: = coulomb, whose default is 0.0
        return 0.0
    return value


SPECS: dict[str, ParamInfo] = {p.name: p for p in parameter_specs()}
RUNTIME_PARAMETERS = frozenset(n for n, p in SPECS.items() if p.spec.runtime)


def config_to_flat(config: WheelConfig) -> dict[str, Any]:
    """Flatten a config to dotted ROS parameter names (vectors as lists, static resolved)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(config):
        value = getattr(config, f.name)
        if f.name in _GROUPS:
            for g in dataclasses.fields(value):
                out[f'{f.name}.{g.name}'] = _ros_default(getattr(value, g.name))
        else:
            out[f.name] = value
    out['friction.static'] = config.friction.breakaway_nm
    return out


def check_value(name: str, value: Any, source: str = '') -> Any:
    """Check one value against its parameter's type and range; return it in canonical form."""
    info = SPECS.get(name)
    if info is None:
        raise ParameterError(name, value, 'unknown parameter; the known ones are listed in '
                             'INTERFACE.md (e.g. wheel.inertia, friction.coulomb)', source)
    spec = info.spec
    bad = ParameterError(name, value, spec.allowed(), source)
    if spec.kind == DOUBLE:
        if isinstance(value, bool) or not isinstance(value, float):
            raise bad
        if not math.isfinite(value) or not _in_range(value, spec):
            raise bad
        return float(value)
    if spec.kind == DOUBLE_ARRAY:
        if isinstance(value, (str, bytes)):
            raise bad
        try:
            items = list(value)
        except TypeError:
            raise bad from None
        if len(items) != 3 or any(isinstance(v, bool) or not isinstance(v, float) for v in items):
            raise bad
        if not all(math.isfinite(v) for v in items):
            raise bad
        return tuple(float(v) for v in items)
    if spec.kind == STRING:
        if not isinstance(value, str) or not value:
            raise bad
        if spec.choices and value not in spec.choices:
            raise bad
        return value
    if spec.kind == INTEGER:
        if isinstance(value, bool) or not isinstance(value, int) or not _in_range(value, spec):
            raise bad
        return int(value)
    if spec.kind == BOOL:
        if not isinstance(value, bool):
            raise bad
        return value
    raise AssertionError(spec.kind)  # pragma: no cover


def _in_range(x: float, spec: Spec) -> bool:
    if spec.low is not None and (x < spec.low or (spec.low_open and x == spec.low)):
        return False
    if spec.high is not None and (x > spec.high or (spec.high_open and x == spec.high)):
        return False
    return True


def config_from_flat(values: Mapping[str, Any], source: str = '',
                     base: WheelConfig | None = None) -> WheelConfig:
    """Build a validated config from dotted names over `base` (default: the contract defaults)."""
    base = base or WheelConfig()
    top: dict[str, Any] = {}
    groups: dict[str, dict[str, Any]] = {g: {} for g in _GROUPS}
    for name, value in values.items():
        checked = check_value(name, value, source)
        group, _, key = name.partition('.')
        if key:
            groups[group][key] = checked
        else:
            top[name] = checked
    replaced = {g: dataclasses.replace(getattr(base, g), **kv) for g, kv in groups.items() if kv}
    config = dataclasses.replace(base, **top, **replaced)
    _check_relations(config, source)
    return config


def _check_relations(c: WheelConfig, source: str) -> None:
    """Checks that involve more than one parameter."""
    ratio = c.physics_rate / c.publish_rate
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ParameterError('physics_rate', c.physics_rate,
                             f'an integer multiple of publish_rate = {c.publish_rate!r} Hz',
                             source)
    if math.fsum(a * a for a in c.wheel.axis) <= 0.0:
        raise ParameterError('wheel.axis', list(c.wheel.axis), 'a non-zero vector', source)
    if c.friction.static is not None and c.friction.static < c.friction.coulomb:
        raise ParameterError('friction.static', c.friction.static,
                             f'at least friction.coulomb = {c.friction.coulomb!r} N·m', source)
    if c.wheel.max_speed > 0.0 and abs(c.wheel.initial_speed) > c.wheel.max_speed:
        raise ParameterError('wheel.initial_speed', c.wheel.initial_speed,
                             f'at most wheel.max_speed = {c.wheel.max_speed!r} rad/s in '
                             'magnitude', source)


def replace_parameters(config: WheelConfig, changes: Mapping[str, Any],
                       source: str = 'runtime change') -> WheelConfig:
    """Apply run-time changes atomically; read-only parameters are refused with a reason."""
    for name, value in changes.items():
        if name in SPECS and name not in RUNTIME_PARAMETERS:
            raise ParameterError(name, value, 'read-only while running (structural: restart the '
                                 'node to change it)', source)
    return config_from_flat(changes, source, base=config)
