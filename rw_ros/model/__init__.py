"""The reaction-wheel physics core: numpy, scipy and PyYAML only, never ROS.

Parameters (their specs, validation errors and the params-file rules) live in `rw_ros.params`,
one layer below; wheel parameters, the wheel step and its physics in the sub-package `wheel`.

- `wheel.parameters`: the frozen dataclass `WheelConfig` (groups `wheel`, `friction`, `motor`,
  `imbalance`, `speed_control`, named as the contract's dotted parameters), `parameter_specs()`
  (name, default as ROS declares it, `Spec` with kind, unit, description, range, runtime flag),
  `config_from_flat(values)` (strict types: a double is a float, never an int; ranges; relations
  between parameters), `replace_parameters(config, changes)` for run-time changes (read-only
  ones refused), `config_to_flat(config)`. `friction.static` defaults to `friction.coulomb`: a
  node declares it with the value of `friction.coulomb` as its default.
- `wheel`: `Wheel(config, namespace)`; `set_command(mode, value)` (idle, torque N·m, current A,
  speed rad/s) returns a `CommandResult`; `set_bus_voltage(v)`; `advance(n_steps)` returns the
  interval's `Output` (state at its end, reaction torque and wrench averaged over it, limits,
  faults, counters); `initial_output()`; `reset()`; `update_config(config)`.
  `set_body_acceleration(accel_body_rad_s2)`: the body's angular acceleration (3-vector, body
  frame), held until changed (zero: a fixed base).
  Its parts: `wheel.commands` (modes, refusals, the command current), `wheel.state` (the rotor's
  state, the noise stream), `wheel.fast_path` (steps without the regime walk), `wheel.output`.
- `wheel.segments`: one physics step as a walk over `REGIMES` (stick, hold, over, lagging, affine,
  numerical) with its `EVENTS`; `drive` (the current as affine pieces in |ω|, swept-angle means),
  `rotor` (closed-form segments, Dormand–Prince sub-steps), `friction` (the only friction
  formulas).
- `wheel.sampling`: `sampling_warning(config)`, when the physics rate under-samples ripple or
  cogging
  at the configured top speed, and `required_physics_rate_hz(config)`.
- `wheel.speed_loop`: `speed_loop_radius(config)`, the growth per physics step of the discrete
  speed
  loop (stable below 1), and `speed_loop_warning(config)`, why it diverges, or None.
- `spacecraft`: `SpacecraftConfig`, `SPACECRAFT`, `Spacecraft(config)`, the rigid body of
  doc/model.md §9 fed with each wheel's `wrench` and `momentum` (`advance(t)` returns a
  `BodyState`).
- `attitude`: `ControllerConfig`, `CONTROLLER`, `AttitudeController(config)`, the MRP law,
  allocation and slew guidance of doc/model.md §10 (`tick(...)` returns a `ControlOutput`).
- `floatvec`: the spacecraft integrator's vector and quaternion algebra on float tuples.
- `bounds`: the closed loop's physical bounds and the checks `spacecraft` and `attitude` share
  (inertia, quaternion, wheel namespaces, wheel axes).
- `wheel.imbalance`: the rotating radial frame and the imbalance wrench.
"""

from rw_ros.model.attitude import CONTROLLER, AttitudeController, ControllerConfig, ControlOutput
from rw_ros.model.spacecraft import SPACECRAFT, BodyState, Spacecraft, SpacecraftConfig
from rw_ros.model.wheel import CommandResult, Output, Wheel
from rw_ros.model.wheel.parameters import WHEEL, WheelConfig, config_from_flat, replace_parameters
from rw_ros.params.errors import ParameterError, ParamsFileError

__all__ = [
    'CONTROLLER', 'SPACECRAFT', 'WHEEL', 'AttitudeController', 'BodyState', 'CommandResult',
    'ControlOutput', 'ControllerConfig', 'Output', 'ParameterError', 'ParamsFileError',
    'Spacecraft', 'SpacecraftConfig', 'Wheel', 'WheelConfig', 'config_from_flat',
    'replace_parameters',
]
