"""Wheel parameters: frozen dataclasses with the contract's defaults, units, ranges and validation.

Each default lives here once. The table `WHEEL` (machinery in `rw_ros.params.specs`) is what
wheel_node declares its parameters from and what the offline tools validate YAML with, so a
value is accepted or refused by the same rule everywhere. The older module-level names
(`parameter_specs`, `SPECS`, `config_from_flat`, ...) are aliases of the table's methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from rw_ros.interface.telemetry import (
    IMBALANCE_TOPIC,
    STATUS_TOPIC,
    TEMPERATURE_TOPIC,
    TRUTH_TOPIC,
)
from rw_ros.params.errors import ParameterError
from rw_ros.params.specs import (  # noqa: F401 (re-exported: the names the wheel's code uses)
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    INTEGER,
    STRING,
    STRING_ARRAY,
    ParamInfo,
    ParamTable,
    Spec,
    param,
)

MODELS = ('ideal', 'near_ideal', 'proposed')


def _p(default: Any, kind: str, unit: str, description: str, **kw: Any) -> Any:
    """Declare a wheel parameter field with its spec; the wheel's vectors are three doubles."""
    if kind == DOUBLE_ARRAY:
        kw.setdefault('length', 3)
    return param(default, kind, unit, description, **kw)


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
    command_resolution: float = _p(0.0, DOUBLE, 'N·m, A or rad/s', 'one LSB of the applied '
                                   'command (it is rounded to a multiple); 0.0: exact', low=0.0,
                                   high=1e3, runtime=True)


@dataclass(frozen=True)
class HarmonicParams:
    """Masterson's harmonic imbalance terms (doc/model.md §5), added to the fundamental.

    Harmonic i of a set adds `C_i ω² û(h_i θ + α_i)`: the force and the torque sets are flat
    arrays of equal length each (numbers, coefficients, phases), as ROS parameters carry them.
    """

    force_numbers: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'per rev', 'harmonic numbers h_i of the radial force terms',
        length=None, low=0.0, high=1e3, runtime=True)
    force_coefficients: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'kg·m', 'coefficients C_i of the radial force terms, N/(rad/s)²',
        length=None, low=0.0, high=1.0, runtime=True)
    force_phases: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'rad', 'phases α_i of the radial force terms', length=None,
        low=-1e4, high=1e4, runtime=True)
    torque_numbers: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'per rev', 'harmonic numbers h_i of the radial torque terms',
        length=None, low=0.0, high=1e3, runtime=True)
    torque_coefficients: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'kg·m²', 'coefficients C_i of the radial torque terms, '
        'N·m/(rad/s)²', length=None, low=0.0, high=1.0, runtime=True)
    torque_phases: tuple[float, ...] = _p(
        (), DOUBLE_ARRAY, 'rad', 'phases α_i of the radial torque terms', length=None,
        low=-1e4, high=1e4, runtime=True)


HARMONIC_SETS = ('force', 'torque')
"""The two sets of harmonic terms; each has `<set>_numbers`, `_coefficients` and `_phases`."""


COUPLINGS = ('simple', 'full')


@dataclass(frozen=True)
class ImbalanceParams:
    """Flywheel imbalance: static (force) and dynamic (torque), their rotor phases, harmonics.

    It acts in every model while `enable` is true (a property of the flywheel, not the motor).
    """

    enable: bool = _p(True, BOOL, '-', 'whether the imbalance (fundamental and harmonics) acts '
                      'on the body, in every model', runtime=True)
    static: float = _p(0.0, DOUBLE, 'kg·m', 'static imbalance U_s', low=0.0, high=1.0,
                       runtime=True)
    dynamic: float = _p(0.0, DOUBLE, 'kg·m²', 'dynamic imbalance U_d', low=0.0, high=1.0,
                        runtime=True)
    static_phase: float = _p(0.0, DOUBLE, 'rad', 'angular position of the static imbalance',
                             low=-1e4, high=1e4, runtime=True)
    dynamic_phase: float = _p(0.0, DOUBLE, 'rad', 'angular position of the dynamic imbalance',
                              low=-1e4, high=1e4, runtime=True)
    harmonics: HarmonicParams = field(default_factory=HarmonicParams)
    coupling: str = _p('simple', STRING, '-', 'simple: the imbalance is an external wrench on '
                       'the body (the seed paper, Basilisk simple jitter); full: an internal '
                       'exchange, the rotor\'s off-axis momentum in the momentum topic and '
                       'the wrench, so total momentum is conserved (doc/model.md §5)',
                       choices=COUPLINGS)

    @property
    def acting(self) -> bool:
        """Whether any imbalance term acts: enabled and a coefficient non-zero."""
        h = self.harmonics
        return self.enable and bool(self.static or self.dynamic or any(h.force_coefficients)
                                    or any(h.torque_coefficients))


@dataclass(frozen=True)
class ThermalParams:
    """Lumped bearing temperature and the viscous law b(T) of doc/model.md §3 (off by default).

    Heat from friction and the winding's I²R flows into one heat capacity and out through one
    thermal resistance to ambient (time constant C·R). Off, the bearing stays at the reference
    temperature, where `friction.viscous` is b.
    """

    enable: bool = _p(False, BOOL, '-', 'lumped bearing temperature on; off: the bearing stays '
                      'at reference_temperature_c')
    ambient_temperature_c: float = _p(20.0, DOUBLE, '°C', 'ambient temperature the bearing '
                                      'relaxes to', low=-150.0, high=300.0, runtime=True)
    initial_temperature_c: float = _p(20.0, DOUBLE, '°C', 'bearing temperature at start and '
                                      'after a reset', low=-150.0, high=300.0)
    reference_temperature_c: float = _p(20.0, DOUBLE, '°C', 'temperature T_ref at which '
                                        'friction.viscous is the viscous coefficient',
                                        low=-150.0, high=300.0, runtime=True)
    viscous_activation: float = _p(3000.0, DOUBLE, 'K', 'k_b of b(T) = b_ref exp(k_b (1/T - '
                                   '1/T_ref)), T in kelvin; 3000 K (illustrative, not a measured '
                                   "wheel's): b about halves from 20 to 40 °C", low=0.0,
                                   high=1e5, runtime=True)
    heat_capacity: float = _p(50.0, DOUBLE, 'J/K', 'heat capacity of the bearing lump',
                              low=1e-6, high=1e7, runtime=True)
    thermal_resistance: float = _p(5.0, DOUBLE, 'K/W', 'thermal resistance from the bearing '
                                   'to ambient', low=1e-6, high=1e6, runtime=True)

    @property
    def time_constant_s(self) -> float:
        """Thermal time constant C·R to ambient, s."""
        return self.heat_capacity * self.thermal_resistance


@dataclass(frozen=True)
class SpeedControlParams:
    """Gains of the wheel's own speed loop (speed mode)."""

    kp: float = _p(12.0, DOUBLE, 'A·s/rad', 'proportional gain of the speed loop', low=0.0,
                   high=1e6, runtime=True)
    ki: float = _p(42.0, DOUBLE, 'A/rad', 'integral gain of the speed loop', low=0.0,
                   high=1e6, runtime=True)


TACHOMETER_FAULTS = ('none', 'frozen', 'bias', 'noise')


@dataclass(frozen=True)
class FaultParams:
    """Injected faults (doc/faults.md); defaults: none."""

    friction_factor: float = _p(1.0, DOUBLE, '-', 'bearing degradation: Coulomb, static and '
                                'viscous friction multiplied by this; 1.0: healthy', low=1e-6,
                                high=1e3, runtime=True)
    seized: bool = _p(False, BOOL, '-', 'rotor seized: stopped within one step, then no exchange '
                      'torque', runtime=True)
    torque_constant_factor: float = _p(1.0, DOUBLE, '-', 'motor derating: K_t and K_e multiplied '
                                       'by this; 1.0: healthy', low=1e-6, high=1.0,
                                       runtime=True)
    bus_voltage: float = _p(-1.0, DOUBLE, 'V', 'bus undervoltage: bus voltage forced to this '
                            'value; negative: off', low=-1e4, high=1e4, runtime=True)
    command_loss: bool = _p(False, BOOL, '-', 'commands ignored as if the link were cut',
                            runtime=True)
    overspeed_latch_speed: float = _p(0.0, DOUBLE, 'rad/s', 'above this speed the drive trips to '
                                      'idle until ~/clear_faults; 0.0 disables', low=0.0,
                                      high=1e4, runtime=True)
    tachometer: str = _p('none', STRING, '-', 'tachometer fault: none, frozen (reading held), '
                         'bias (+ tachometer_bias), noise (+ white noise of tachometer_noise)',
                         choices=TACHOMETER_FAULTS, runtime=True)
    tachometer_bias: float = _p(0.0, DOUBLE, 'rad/s', 'measured-speed bias of the bias fault',
                                low=-1e4, high=1e4, runtime=True)
    tachometer_noise: float = _p(0.0, DOUBLE, 'rad/s', 'standard deviation of the noise fault',
                                 low=0.0, high=1e4, runtime=True)


@dataclass(frozen=True)
class SensorParams:
    """The tachometer model of the measured speed and angle (off by default: measured = true)."""

    tachometer_pulses: float = _p(0.0, DOUBLE, 'per rev', 'tachometer pulses per revolution; '
                                  '0.0: exact speed and angle', low=0.0, high=1e6, runtime=True)
    speed_noise: float = _p(0.0, DOUBLE, 'rad/s', 'standard deviation of white noise on the '
                            'measured speed', low=0.0, high=1e4, runtime=True)
    latency_cycles: float = _p(0.0, DOUBLE, 'cycles', 'latency of the measurement, whole '
                               'telemetry cycles (a double, e.g. 2.0)', low=0.0, high=1e3,
                               runtime=True)


def _rate(topic: str) -> Any:
    """A per-topic telemetry rate (None: publish_rate); `telemetry.TOPIC_RATES` names them."""
    return _p(None, DOUBLE, 'Hz', f'rate of the {topic} topic, a divisor of publish_rate '
              '(publish_rate / n for a whole n; default: publish_rate)', low=0.0,
              low_open=True, high=1e4, runtime=True)


@dataclass(frozen=True)
class TelemetryParams:
    """Per-topic rates of the telemetry a controller does not need (None: publish_rate).

    Each topic is sent in the cycles k = 0, n, 2n, ... of the publish_rate grid, n = publish_rate
    / rate, with that cycle's stamp; `rw_ros.interface.telemetry.TOPIC_RATES` maps the topics.
    """

    status_rate: float | None = _rate(STATUS_TOPIC)
    imbalance_rate: float | None = _rate(IMBALANCE_TOPIC)
    temperature_rate: float | None = _rate(TEMPERATURE_TOPIC)
    truth_rate: float | None = _rate(TRUTH_TOPIC)


TELEMETRY_RATES = ('status_rate', 'imbalance_rate', 'temperature_rate', 'truth_rate')
"""The fields of `TelemetryParams`, as `telemetry.<name>` parameters."""


def whole_ratio(high: float, low: float) -> int | None:
    """n if high = n · low for a whole n >= 1 (to 1e-9 relative), else None (rates in Hz)."""
    ratio = high / low
    if not math.isfinite(ratio):  # a rate so small that the quotient overflows
        return None
    n = round(ratio)
    return n if n >= 1 and abs(ratio - n) <= 1e-9 * ratio else None


@dataclass(frozen=True)
class NspParams:
    """The NSP line of wheel_node (the NRWA-T6 protocol, doc/interface.md): off by default."""

    device: str = _p('', STRING, '-', 'NSP line: a serial device, or a path to link a '
                     "pseudo-terminal's slave to; '' = off", empty_ok=True)
    address: int = _p(1, INTEGER, '-', 'NSP address (the redundant port answers at +0x80)',
                      low=1, high=7)
    baud: int = _p(460800, INTEGER, 'bit/s', 'line rate: set on a serial device; on a pty only '
                   'the pacing of replies', low=300, high=12_000_000)
    turnaround: float = _p(0.001, DOUBLE, 's', 'delay of a reply past the wire time of request '
                           'and reply', low=0.0, high=1.0)
    frames: bool = _p(False, BOOL, '-', 'publish every chunk of bytes in and out on nsp/frames')


@dataclass(frozen=True)
class WheelConfig:
    """Every parameter of one wheel simulation, validated; doc/interface.md lists them."""

    model: str = _p('proposed', STRING, '-', 'wheel model: ideal, near_ideal or proposed',
                    choices=MODELS)
    publish_rate: float = _p(100.0, DOUBLE, 'Hz', 'telemetry rate', low=1e-3, high=1e4)
    physics_rate: float = _p(1000.0, DOUBLE, 'Hz',
                             'integration rate, an integer multiple of publish_rate',
                             low=1e-3, high=1e6)
    frame_id: str = _p('body', STRING, '-', 'header frame of the spacecraft body')
    joint_name: str = _p('wheel', STRING, '-', 'joint name in joint_states')
    body_accel_topic: str = _p('', STRING, '-', 'geometry_msgs/AccelStamped topic of the body '
                               "angular acceleration (body frame) the wheel follows, e.g. "
                               "'/accel'; '' = a fixed base", empty_ok=True)
    command_timeout: float = _p(0.0, DOUBLE, 's', 'idle after this long without a command; '
                                '0.0 disables', low=0.0, high=1e6, runtime=True)
    random_seed: int = _p(0, INTEGER, '-', 'seed of every random disturbance', low=0,
                          high=2**63 - 1)
    wheel: WheelParams = field(default_factory=WheelParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    motor: MotorParams = field(default_factory=MotorParams)
    imbalance: ImbalanceParams = field(default_factory=ImbalanceParams)
    speed_control: SpeedControlParams = field(default_factory=SpeedControlParams)
    fault: FaultParams = field(default_factory=FaultParams)
    sensor: SensorParams = field(default_factory=SensorParams)
    thermal: ThermalParams = field(default_factory=ThermalParams)
    nsp: NspParams = field(default_factory=NspParams)
    telemetry: TelemetryParams = field(default_factory=TelemetryParams)
    scenario_file: str = _p('', STRING, '-', "YAML timeline of timed parameter changes, faults "
                            "and commands played from model time 0 (wheel_node); '' = none",
                            empty_ok=True)

    @property
    def steps_per_publish(self) -> int:
        """Physics steps per telemetry cycle."""
        return round(self.physics_rate / self.publish_rate)

    def topic_rate(self, name: str) -> float:
        """The rate of `telemetry.<name>` (a TELEMETRY_RATES field) in force, Hz."""
        rate = getattr(self.telemetry, name)
        return self.publish_rate if rate is None else rate

    def topic_divisor(self, name: str) -> int:
        """Telemetry cycles per message of `telemetry.<name>`: publish_rate / its rate."""
        return whole_ratio(self.publish_rate, self.topic_rate(name)) or 1

    @property
    def has_motor(self) -> bool:
        """Whether the model has the current-mode motor (current and speed commands)."""
        return self.model == 'proposed'


def _check_relations(c: WheelConfig, source: str) -> None:
    """Checks that involve more than one parameter."""
    if whole_ratio(c.physics_rate, c.publish_rate) is None:
        raise ParameterError('physics_rate', c.physics_rate,
                             f'an integer multiple of publish_rate = {c.publish_rate!r} Hz',
                             source)
    for name in TELEMETRY_RATES:
        rate = getattr(c.telemetry, name)
        if rate is not None and whole_ratio(c.publish_rate, rate) is None:
            examples = ', '.join(repr(c.publish_rate / n) for n in (1, 10, 100))
            raise ParameterError(f'telemetry.{name}', rate, f'a divisor of publish_rate = '
                                 f'{c.publish_rate!r} Hz: publish_rate / n for a whole n >= 1, '
                                 f'e.g. {examples}', source)
    if math.fsum(a * a for a in c.wheel.axis) <= 0.0:
        raise ParameterError('wheel.axis', list(c.wheel.axis), 'a non-zero vector', source)
    if c.friction.static is not None and c.friction.static < c.friction.coulomb:
        raise ParameterError('friction.static', c.friction.static,
                             f'at least friction.coulomb = {c.friction.coulomb!r} N·m', source)
    factor = c.fault.friction_factor
    for name, value in (('coulomb', c.friction.coulomb), ('viscous', c.friction.viscous),
                        ('static', c.friction.breakaway_nm)):
        high = WHEEL.specs[f'friction.{name}'].spec.high
        if value * factor > high:
            raise ParameterError('fault.friction_factor', factor, f'at most {high / value!r}, so '
                                 f'that friction.{name} = {value!r} times it stays within its '
                                 f'range (<= {high!r})', source)
    if c.sensor.latency_cycles != round(c.sensor.latency_cycles):
        raise ParameterError('sensor.latency_cycles', c.sensor.latency_cycles,
                             'a whole number of cycles, e.g. 2.0', source)
    _check_harmonics(c.imbalance.harmonics, source)


def _check_start(c: WheelConfig, source: str) -> None:
    """Checks of a starting configuration only: a later wheel.max_speed below the speed is a
    limit lowered under a spinning wheel, which comes down on friction and the drive (§2)."""
    if c.wheel.max_speed > 0.0 and abs(c.wheel.initial_speed) > c.wheel.max_speed:
        raise ParameterError('wheel.initial_speed', c.wheel.initial_speed,
                             f'at most wheel.max_speed = {c.wheel.max_speed!r} rad/s in '
                             'magnitude', source)


def _check_harmonics(h: HarmonicParams, source: str) -> None:
    """Each harmonic set has as many coefficients and phases as harmonic numbers."""
    for kind in HARMONIC_SETS:
        n = len(getattr(h, f'{kind}_numbers'))
        for what in ('coefficients', 'phases'):
            values = getattr(h, f'{kind}_{what}')
            if len(values) != n:
                raise ParameterError(f'imbalance.harmonics.{kind}_{what}', list(values),
                                     f'{n} values, as many as imbalance.harmonics.{kind}_numbers '
                                     '(change them together, atomically)', source)


def _flat_overrides(c: WheelConfig) -> dict[str, Any]:
    """`friction.static` is stored as None for "= coulomb", and a `telemetry.*_rate` as None
    for "= publish_rate"; ROS sees the resolved values."""
    return {'friction.static': c.friction.breakaway_nm,
            **{f'telemetry.{name}': c.topic_rate(name) for name in TELEMETRY_RATES}}


WHEEL: ParamTable[WheelConfig] = ParamTable(WheelConfig, _check_relations, _flat_overrides,
                                             _check_start)
"""The wheel's parameter table (wheel_node, `rw-ros simulate`, `rw-ros loop`)."""

# The names the wheel's code and tests used before the tables were shared; thin aliases.
SPECS: dict[str, ParamInfo] = WHEEL.specs
RUNTIME_PARAMETERS = WHEEL.runtime
config_from_flat = WHEEL.from_flat
config_to_flat = WHEEL.to_flat
replace_parameters = WHEEL.replace
check_value = WHEEL.check_value


def parameter_specs() -> list[ParamInfo]:
    """List every wheel parameter with its default (as ROS declares it) and spec."""
    return list(WHEEL.specs.values())
