"""The reaction-wheel physics core: numpy, scipy and PyYAML only, never ROS.

- `specs`: the parameter machinery every node shares: `Spec` (kind DOUBLE, DOUBLE_ARRAY, STRING,
  STRING_ARRAY, INTEGER, BOOL; unit, range, `length`, `required`, run-time flag), `ParamInfo`,
  `ParamTable(config_cls, relations)` with `.specs`, `.from_flat`, `.to_flat`, `.replace`,
  `.runtime`. Tables: `WHEEL` (parameters), `SPACECRAFT` (spacecraft), `CONTROLLER` (attitude).
- `parameters`: the frozen dataclass `WheelConfig` (groups `wheel`, `friction`, `motor`,
  `imbalance`, `speed_control`, named as the contract's dotted parameters), `parameter_specs()`
  (name, default as ROS declares it, `Spec` with kind, unit, description, range, runtime flag),
  `config_from_flat(values)` (strict types: a double is a float, never an int; ranges; relations
  between parameters), `replace_parameters(config, changes)` for run-time changes (read-only
  ones refused), `config_to_flat(config)`. `friction.static` defaults to `friction.coulomb`: a
  node declares it with the value of `friction.coulomb` as its default.
- `loader`: `read_params_file(path, node_fqn)` merges the sections of a ROS params file that
  match the node, as rcl does; `load_config(path, node_fqn)` also validates.
- `errors`: `ParameterError` (`.name`, `.value`, `.allowed`), `ParamsFileError`.
- `wheel`: `Wheel(config, namespace)`; `set_command(mode, value)` (idle, torque N·m, current A,
  speed rad/s) returns a `CommandResult`; `set_bus_voltage(v)`; `advance(n_steps)` returns the
  interval's `Output` (state at its end, reaction torque and wrench averaged over it, limits,
  faults, counters); `initial_output()`; `reset()`; `update_config(config)`.
- `speed_loop`: `speed_loop_radius(config)`, the growth per physics step of the discrete speed
  loop (stable below 1), and `speed_loop_warning(config)`, why it diverges, or None.
- `spacecraft`: `SpacecraftConfig`, `SPACECRAFT`, `Spacecraft(config)`, the rigid body of
  MODEL.md §9 fed with each wheel's `wrench` and `momentum` (`advance(t)` returns a `BodyState`).
- `attitude`: `ControllerConfig`, `CONTROLLER`, `AttitudeController(config)`, the MRP law,
  allocation and slew guidance of MODEL.md §10 (`tick(...)` returns a `ControlOutput`).
- `floatvec`: the spacecraft integrator's vector and quaternion algebra on float tuples.
- `friction`, `imbalance`: the reference formulas and the rotating radial frame.
"""

from rw_ros.model.attitude import CONTROLLER, AttitudeController, ControllerConfig, ControlOutput
from rw_ros.model.errors import ParameterError, ParamsFileError
from rw_ros.model.loader import load_config, read_params_file
from rw_ros.model.parameters import WHEEL, WheelConfig, config_from_flat, replace_parameters
from rw_ros.model.spacecraft import SPACECRAFT, BodyState, Spacecraft, SpacecraftConfig
from rw_ros.model.specs import ParamInfo, ParamTable, Spec
from rw_ros.model.wheel import CommandResult, Output, Wheel

__all__ = [
    'CONTROLLER', 'SPACECRAFT', 'WHEEL', 'AttitudeController', 'BodyState', 'CommandResult',
    'ControlOutput', 'ControllerConfig', 'Output', 'ParamInfo', 'ParamTable', 'ParameterError',
    'ParamsFileError', 'Spacecraft', 'SpacecraftConfig', 'Spec', 'Wheel', 'WheelConfig',
    'config_from_flat', 'load_config', 'read_params_file', 'replace_parameters',
]
