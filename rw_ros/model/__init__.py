"""The reaction-wheel physics core: numpy, scipy and PyYAML only, never ROS.

API overview (for node and CLI authors)


- `rw_ros.model.parameters`: frozen dataclass `WheelConfig` (fields model, publish_rate,
  physics_rate, frame_id, joint_name, command_timeout, random_seed, and groups
  wheel/friction/motor/imbalance/speed_control with fields named exactly as the contract's dotted
  parameter names); `config.steps_per_publish` (int), `config.has_motor`.
  `parameter_specs() -> list[ParamInfo]` (name dotted, default as ROS declares it: lists for
  vectors, spec: `Spec(kind in {'double','double_array','string','integer','bool'}, unit,
  description, low, high, low_open, high_open, runtime: bool, choices)` with `spec.allowed()`
  text); `SPECS: dict[name, ParamInfo]`; `RUNTIME_PARAMETERS: frozenset[str]`;
  `config_from_flat(values: Mapping[dotted name, value], source='', base=None) -> WheelConfig`
  validates types strictly (a double must be a Python float, never int; arrays are 3 floats),
  ranges and cross-field rules, raising `ParameterError(name, value, allowed, source)` whose str is
  `parameter 'x' = v (in source): allowed...`;
  `replace_parameters(config, changes) -> WheelConfig` (runtime changes; read-only ones raise
  ParameterError naming the reason); `config_to_flat(config) -> dict`; `check_value(name, value)`.
  NOTE friction.static: its contract default is "= friction.coulomb"; `parameter_specs()` lists 0.0
  as its default — a node must declare friction.static with default = the value of friction.coulomb
  (declare coulomb first).
- `rw_ros.model.loader`: `read_params_file(path, node_fqn='/wheel_node') -> dict` (flat dotted
  params of every matching section merged in file order, ROS's own keys like use_sim_time /
  qos_overrides.* removed; raises `ParamsFileError` when no section matches or the file is
  unreadable/invalid), `load_config(path, node_fqn) -> WheelConfig`, `node_matches(pattern, fqn)`,
  `namespace_of(fqn)`.
- `rw_ros.model.errors`: `ParameterError(ValueError)` (.name .value .allowed),
  `ParamsFileError(ValueError)`.
- `rw_ros.model.wheel.Wheel(config, namespace='/')`: the wheel. `set_command(mode, value) ->
  CommandResult(accepted, applied, clipped, reason)` with mode in 'idle','torque','current','speed'
  (non-finite values and current/speed commands without the proposed model are refused and counted;
  values beyond wheel.max_torque / motor.max_current / wheel.max_speed are clipped, flagged and
  counted); `set_bus_voltage(v) -> bool` (refuses non-finite/negative, counted);
  `count_rejected()`; `advance(n_steps) -> Output` integrates n physics steps (use
  `config.steps_per_publish` per publish cycle); `initial_output() -> Output` (cycle 0: the state
  now, averages zero); `reset()`; `update_config(new_config)` (keeps the state; call between
  advance calls with a config from replace_parameters); properties `time_s`, `mode`, `speed_rad_s`,
  `bus_voltage_v`, `config`. Command timeout (config.command_timeout, model time) is handled inside
  the core: the wheel goes idle and `Output.faults` contains 'command_timeout' until the next
  command.
- `Output` (frozen dataclass; vectors are numpy arrays shape (3,), body frame, SI): time_s,
  speed_rad_s, angle_rad (wrapped [-pi, pi)), motor_torque_nm, friction_torque_nm, current_a,
  bus_voltage_v, bus_power_w, bus_power_regen_w, momentum_body, reaction_torque_body (average over
  the interval, -ΔH/length; zero in initial_output), imbalance_force_body, imbalance_torque_body
  (instantaneous, incl. r×F), wrench_force_body, wrench_torque_body (interval averages of
  everything on the body), mode, command (applied value), command_clipped (bool), limits (tuple of
  'current','emf','torque','speed' active during the interval), faults (tuple), rejected_commands
  (int), clipped_commands (int), motor_work_j, friction_work_j, kinetic_energy_j.
- Config files: config/wheel.yaml (default, proposed model, `/**:` section) exists;
  config/seed_2015.yaml and config/presets/*.yaml are being written by the core engineer in the
  next ~30 minutes.
- Run things with the project venv: `/work/main/.venv/bin/python` (Jazzy) and
  `/work/main/.venv-kilted/bin/python` (Kilted). Another engineer is writing the packaging
  (setup.py, Makefile, test/conftest.py which sets a per-session ROS_DOMAIN_ID and
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, lint test with ruff line length 99); until `pip install
  -e .` has been run in .venv, use PYTHONPATH=/work/main. You may run `/work/main/.venv/bin/pip
  install -e /work/main` yourself if the package isn't installed (check with `.venv/bin/pip show
  rw_ros`).
"""

from rw_ros.model.errors import ParameterError, ParamsFileError
from rw_ros.model.loader import load_config, read_params_file
from rw_ros.model.parameters import WheelConfig, config_from_flat, replace_parameters
from rw_ros.model.wheel import CommandResult, Output, Wheel

__all__ = [
    'CommandResult', 'Output', 'ParameterError', 'ParamsFileError', 'Wheel', 'WheelConfig',
    'config_from_flat', 'load_config', 'read_params_file', 'replace_parameters',
]
