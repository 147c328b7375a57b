"""Parameters: defaults, validation messages, ROS-style YAML sections, shipped configs, purity."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.spacecraft import SPACECRAFT
from rw_ros.model.tables import load_config, read_node_params
from rw_ros.model.wheel.parameters import (
    RUNTIME_PARAMETERS,
    SPECS,
    WHEEL,
    WheelConfig,
    config_from_flat,
    config_to_flat,
    replace_parameters,
)
from rw_ros.params.errors import ParameterError, ParamsFileError
from rw_ros.params.loader import node_matches, read_params_file

REPO = Path(__file__).resolve().parents[2]
CONFIGS = sorted((REPO / 'config').glob('**/*.yaml'))


def write(tmp_path: Path, text: str, name: str = 'p.yaml') -> Path:
    """Write a params file from an indented literal."""
    path = tmp_path / name
    path.write_text(textwrap.dedent(text), encoding='utf-8')
    return path


def test_defaults_are_the_contracts() -> None:
    """A few contract defaults, and friction.static = coulomb when not given."""
    c = WheelConfig()
    assert (c.model, c.publish_rate, c.physics_rate, c.frame_id) == ('proposed', 100.0, 1000.0,
                                                                      'body')
    assert c.wheel.inertia == 0.031 and c.wheel.axis == (0.0, 0.0, 1.0)
    assert c.speed_control.kp == 12.0 and c.speed_control.ki == 42.0
    c = config_from_flat({'friction.coulomb': 0.002})
    assert c.friction.breakaway_nm == 0.002
    assert config_to_flat(c)['friction.static'] == 0.002


# Each bad file: (yaml body under ros__parameters, the parameter the message must name)
BAD = [
    ('wheel: {inertia: -0.031}', 'wheel.inertia'),
    ('wheel: {inertia: 0.0}', 'wheel.inertia'),
    ('wheel: {axis: [0.0, 0.0, 0.0]}', 'wheel.axis'),
    ('wheel: {axis: [0.0, 1.0]}', 'wheel.axis'),
    ('friction: {coulomb: 0.002, static: 0.001}', 'friction.static'),
    ('publish_rate: 0.0', 'publish_rate'),
    ('physics_rate: -1000.0', 'physics_rate'),
    ('{publish_rate: 300.0, physics_rate: 1000.0}', 'physics_rate'),
    ('wheel: {inertai: 0.031}', 'wheel.inertai'),
    ('wheel: {inertia: 11}', 'wheel.inertia'),  # an integer is its double, range and all
    ('wheel: {inertia: true}', 'wheel.inertia'),  # a bool is not a number here
    ("model: 'perfect'", 'model'),
    ('motor: {ripple: 1.5}', 'motor.ripple'),
    ('motor: {resistance: .nan}', 'motor.resistance'),
    ('random_seed: 1.5', 'random_seed'),
    ('motor: {regenerative: 1.0}', 'motor.regenerative'),
    ('{wheel: {max_speed: 10.0, initial_speed: 20.0}}', 'wheel.initial_speed'),
    ('friction: {stribeck_speed: 0.0}', 'friction.stribeck_speed'),
    ('colour: blue', 'colour'),
]


@pytest.mark.parametrize(('body', 'name'), BAD)
def test_bad_files_are_refused_by_name(tmp_path: Path, body: str, name: str) -> None:
    """One message naming the parameter, the value and what is allowed."""
    path = write(tmp_path, f'/**:\n  ros__parameters:\n    {body}\n')
    with pytest.raises(ParameterError) as info:
        load_config(path)
    err = info.value
    assert err.name == name
    message = str(err)
    assert repr(name) in message and str(path) in message
    assert err.allowed and err.allowed in message


def test_message_says_expected_versus_got(tmp_path: Path) -> None:
    """The message carries the value given and the rule."""
    path = write(tmp_path, '/**:\n  ros__parameters:\n    wheel: {inertia: -0.5}\n')
    with pytest.raises(ParameterError,
                       match=r"'wheel.inertia' = -0.5 .*>= 1e-09 and <= 10.0 kg·m²"):
        load_config(path)


@pytest.mark.parametrize('text', ['', 'just a string\n', '/**: [1, 2]\n', 'a: {b: 3}\n',
                                  '/**:\n  ros__parameters: 3\n', ': : :\n'])
def test_malformed_files(tmp_path: Path, text: str) -> None:
    """Empty, non-mapping or sectionless files are refused with the file named."""
    path = write(tmp_path, text)
    with pytest.raises(ParamsFileError, match=str(path)):
        read_params_file(path)


def test_missing_file(tmp_path: Path) -> None:
    """A missing file is named."""
    with pytest.raises(ParamsFileError, match='nope.yaml'):
        read_params_file(tmp_path / 'nope.yaml')


@pytest.mark.parametrize(('pattern', 'fqn', 'matches'), [
    ('/**', '/wheel_node', True),
    ('/**', '/rw1/wheel_node', True),
    ('/**/wheel_node', '/wheel_node', True),
    ('/**/wheel_node', '/a/b/wheel_node', True),
    ('/**/wheel_node', '/rw1/spacecraft_node', False),
    ('/rw1/wheel_node', '/rw1/wheel_node', True),
    ('/rw1/wheel_node', '/rw2/wheel_node', False),
    ('wheel_node', '/wheel_node', True),
    ('wheel_node', '/rw1/wheel_node', False),  # bare name: root namespace only
    ('/*/wheel_node', '/rw1/wheel_node', True),
    ('/*/wheel_node', '/wheel_node', False),
    ('/rw*/wheel_node', '/rw3/wheel_node', True),
])
def test_section_matching_like_ros(pattern: str, fqn: str, matches: bool) -> None:
    """Section keys match node names as rcl matches them."""
    assert node_matches(pattern, fqn) is matches


def test_sections_merge_in_order_and_ignore_others(tmp_path: Path) -> None:
    """Matching sections merge in file order; other nodes' sections and ROS keys are ignored."""
    path = write(tmp_path, """\
        /**:
          ros__parameters:
            use_sim_time: true
            qos_overrides./clock.subscription.depth: 5
            wheel: {inertia: 0.05}
            friction.coulomb: 0.001
        /rw1/wheel_node:
          ros__parameters:
            wheel: {inertia: 0.07, axis: [1.0, 0.0, 0.0]}
        /rw2/wheel_node:
          ros__parameters:
            wheel: {inertia: 0.09}
            not_a_wheel_key: 1
        /spacecraft_node:
          ros__parameters:
            inertia: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
        rw3:
          wheel_node:
            ros__parameters:
              wheel.inertia: 0.11
        """)
    c1 = load_config(path, '/rw1/wheel_node')
    assert c1.wheel.inertia == 0.07 and c1.wheel.axis == (1.0, 0.0, 0.0)
    assert c1.friction.coulomb == 0.001
    assert load_config(path, '/wheel_node').wheel.inertia == 0.05
    assert load_config(path, '/rw3/wheel_node').wheel.inertia == 0.11
    with pytest.raises(ParameterError, match='not_a_wheel_key'):
        load_config(path, '/rw2/wheel_node')


def test_bare_node_name_does_not_reach_a_namespaced_node(tmp_path: Path) -> None:
    """`wheel_node:` is /wheel_node; for /rw1/wheel_node no section matches."""
    path = write(tmp_path, 'wheel_node:\n  ros__parameters:\n    model: ideal\n')
    assert load_config(path).model == 'ideal'
    with pytest.raises(ParamsFileError, match='no section matches'):
        load_config(path, '/rw1/wheel_node')


def test_exponent_without_dot_is_a_double(tmp_path: Path) -> None:
    """`1e-6` is a double for ROS's parser; PyYAML alone would read a string."""
    path = write(tmp_path, '/**:\n  ros__parameters:\n    friction: {viscous: 1e-6}\n')
    assert load_config(path).friction.viscous == 1e-6


def test_integers_are_the_doubles_they_mean(tmp_path: Path) -> None:
    """`inertia: 1` and `axis: [0, 0, 1]` load as 1.0 and (0.0, 0.0, 1.0), floats; a
    `random_seed` stays an integer (1.5 is refused there, see BAD)."""
    path = write(tmp_path, '/**:\n  ros__parameters:\n    command_timeout: 2\n'
                 '    wheel: {inertia: 1, axis: [0, 0, 1]}\n    random_seed: 3\n')
    config = load_config(path)
    assert config.wheel.inertia == 1.0 and type(config.wheel.inertia) is float
    assert config.wheel.axis == (0.0, 0.0, 1.0)
    assert all(type(x) is float for x in config.wheel.axis)
    assert type(config.command_timeout) is float and config.command_timeout == 2.0
    assert config.random_seed == 3 and type(config.random_seed) is int
    with pytest.raises(ParameterError, match='wheel.inertia'):
        WHEEL.from_flat({'wheel.inertia': 10**400})  # beyond the doubles


def _wheel_nodes(path: Path) -> list[str]:
    """Wheel nodes a shipped file addresses: full wheel_node names, /wheel_node for `/**`."""
    doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    nodes = [k for k in doc if '*' not in k and k.rstrip('/').endswith('wheel_node')]
    if any(k in ('/**', '/**/wheel_node') for k in doc):
        nodes.append('/wheel_node')
    return nodes


# Each node's own table, by node name (the closed loop's files address all three).
TABLES = {'wheel_node': WHEEL, 'spacecraft_node': SPACECRAFT,
          'attitude_controller_node': CONTROLLER}


def _nodes(path: Path) -> list[str]:
    """Every node a shipped file addresses: its wheel nodes, then the loop's other nodes."""
    doc = yaml.safe_load(path.read_text(encoding='utf-8'))
    others = [k for k in doc if k.strip('/') in ('spacecraft_node', 'attitude_controller_node')]
    return _wheel_nodes(path) + others


@pytest.mark.parametrize('path', CONFIGS, ids=[p.name for p in CONFIGS])
def test_every_shipped_config_loads(path: Path) -> None:
    """Every section of config/**/*.yaml loads and validates with its own node's table
    (unknown keys refused, doubles as doubles)."""
    nodes = _nodes(path)
    if path.parent.name == 'presets' or path.name in ('wheel.yaml', 'seed_2015.yaml'):
        assert nodes == ['/wheel_node']
    if path.name.startswith('closed_loop'):
        assert {'/spacecraft_node', '/attitude_controller_node'} <= set(nodes)
    for node in nodes:
        table = TABLES[node.rsplit('/', 1)[1]]
        table.from_flat(read_params_file(path, node), source=str(path))


GUESSING_PRESETS = ('bct_rwp015', 'nanoavionics_rw0', 'sinclair_rw0_06', 'ithaco_type_a',
                    'masterson_harmonics')


def test_presets_label_their_sources() -> None:
    """Every preset of doc/model.md §7 names its source and labels its guesses."""
    presets = {p.stem: p.read_text(encoding='utf-8')
               for p in (REPO / 'config' / 'presets').glob('*.yaml')}
    assert set(presets) >= {'ithaco_type_a', 'honeywell_hr16_100', 'honeywell_hr12_12',
                            'bct_rwp015', 'nanoavionics_rw0', 'sinclair_rw0_06'}
    for name, text in presets.items():
        assert any(s in text for s in ('Basilisk', 'Bialke', 'datasheet')), name
    for name in GUESSING_PRESETS:
        assert 'guess' in presets[name] or 'assumption' in presets[name], name


def test_runtime_changes_validate_and_refuse_structural_ones() -> None:
    """Runtime changes go through the same validation; structural parameters are read-only."""
    c = WheelConfig()
    c2 = replace_parameters(c, {'friction.coulomb': 0.003, 'friction.static': 0.004})
    assert c2.friction.coulomb == 0.003 and c2.friction.breakaway_nm == 0.004
    with pytest.raises(ParameterError, match='read-only'):
        replace_parameters(c, {'wheel.inertia': 0.05})
    with pytest.raises(ParameterError, match='friction.static'):
        replace_parameters(c2, {'friction.static': 0.001})
    for name in ('friction.coulomb', 'imbalance.static', 'motor.torque_noise', 'motor.max_current',
                 'motor.bus_voltage', 'command_timeout', 'wheel.max_speed'):
        assert name in RUNTIME_PARAMETERS
    for name in ('model', 'physics_rate', 'publish_rate', 'wheel.inertia', 'wheel.axis',
                 'random_seed'):
        assert name not in RUNTIME_PARAMETERS


def test_every_spec_has_unit_and_description() -> None:
    """Each parameter carries a description and a unit for its ROS descriptor."""
    for name, info in SPECS.items():
        assert info.spec.description and info.spec.unit, name


def test_core_imports_no_ros() -> None:
    """The physics core and the offline loop load in a fresh interpreter without any ROS
    module."""
    code = textwrap.dedent("""
        import pkgutil, sys, importlib
        import rw_ros.model as m
        for info in pkgutil.iter_modules(m.__path__):
            importlib.import_module('rw_ros.model.' + info.name)
        import rw_ros.offline.loop  # the offline closed loop runs on the core alone
        bad = sorted(n for n in sys.modules if n.split('.')[0] in {
            'rclpy', 'rcl_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
            'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs', 'builtin_interfaces', 'rosidl_parser',
            'rpyutils', 'ament_index_python', 'rosbags'} or n.startswith('rosidl'))
        print(','.join(bad))
        """)
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, cwd=REPO)
    assert out.stdout.strip() == ''


# The parameter table of the interface (doc/interface.md), copied on purpose: a rename or a
# changed default in the code must fail here, since flight software and rigs depend on them.
CONTRACT_DEFAULTS = {
    'model': 'proposed', 'publish_rate': 100.0, 'physics_rate': 1000.0, 'frame_id': 'body',
    'joint_name': 'wheel', 'body_accel_topic': '', 'command_timeout': 0.0, 'random_seed': 0,
    'wheel.inertia': 0.031,
    'wheel.axis': [0.0, 0.0, 1.0], 'wheel.position': [0.0, 0.0, 0.0],
    'wheel.initial_speed': 0.0, 'wheel.initial_angle': 0.0, 'wheel.max_speed': 0.0,
    'wheel.max_torque': 0.0, 'friction.coulomb': 0.0, 'friction.viscous': 0.0,
    'friction.static': 0.0,  # "= coulomb"
    'friction.stribeck_speed': 0.1, 'motor.torque_constant': 0.029,
    'motor.back_emf_constant': 0.029, 'motor.resistance': 1.0, 'motor.max_current': 0.0,
    'motor.bus_voltage': 28.0, 'motor.driver_time_constant': 0.0, 'motor.speed_limit': 0.0,
    'motor.speed_limit_gain': 0.0, 'motor.ripple': 0.0, 'motor.ripple_harmonic': 36.0,
    'motor.cogging': 0.0, 'motor.cogging_harmonic': 36.0, 'motor.torque_noise': 0.0,
    'motor.quiescent_power': 0.0, 'motor.regenerative': False, 'imbalance.static': 0.0,
    'imbalance.dynamic': 0.0, 'imbalance.static_phase': 0.0, 'imbalance.dynamic_phase': 0.0,
    'speed_control.kp': 12.0, 'speed_control.ki': 42.0,
    # "Faults, sensor model and scenarios"
    'fault.friction_factor': 1.0, 'fault.seized': False, 'fault.torque_constant_factor': 1.0,
    'fault.bus_voltage': -1.0, 'fault.command_loss': False, 'fault.overspeed_latch_speed': 0.0,
    'fault.tachometer': 'none', 'fault.tachometer_bias': 0.0, 'fault.tachometer_noise': 0.0,
    'sensor.tachometer_pulses': 0.0, 'sensor.speed_noise': 0.0, 'sensor.latency_cycles': 0.0,
    'motor.command_resolution': 0.0, 'scenario_file': '',
    # Thermal drag, harmonic jitter and the imbalance switch (issue 11)
    'imbalance.enable': True,
    'imbalance.harmonics.force_numbers': [], 'imbalance.harmonics.force_coefficients': [],
    'imbalance.harmonics.force_phases': [], 'imbalance.harmonics.torque_numbers': [],
    'imbalance.harmonics.torque_coefficients': [], 'imbalance.harmonics.torque_phases': [],
    'thermal.enable': False, 'thermal.ambient_temperature_c': 20.0,
    'thermal.initial_temperature_c': 20.0, 'thermal.reference_temperature_c': 20.0,
    'thermal.viscous_activation': 3000.0, 'thermal.heat_capacity': 50.0,
    'thermal.thermal_resistance': 5.0,
    # Imbalance as an internal exchange, an addition (issue 25)
    'imbalance.coupling': 'simple',
    # The NSP line, an addition (issue 21): off
    'nsp.device': '', 'nsp.address': 1, 'nsp.baud': 460800, 'nsp.turnaround': 0.001,
    'nsp.frames': False,
    # Per-topic telemetry rates, an addition (issue 23): default publish_rate, every cycle
    'telemetry.status_rate': 100.0, 'telemetry.imbalance_rate': 100.0,
    'telemetry.temperature_rate': 100.0, 'telemetry.truth_rate': 100.0,
}


def test_parameters_are_the_contracts() -> None:
    """Exactly the contract's parameter names, with its defaults (friction.static = coulomb)."""
    assert set(SPECS) == set(CONTRACT_DEFAULTS)
    flat = config_to_flat(WheelConfig())
    for name, default in CONTRACT_DEFAULTS.items():
        assert flat[name] == default, name
        assert type(flat[name]) is type(default), name


# ------------------------------------------- shared sections, typos, where a value came from
SHARED = textwrap.dedent("""\
    /**:
      ros__parameters:
        wheel:
          inertia: 0.05
        publish_rate: 50.0
    /spacecraft_node:
      ros__parameters:
        wheels: ['/rw1']
        inertia: [10.0, 0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0, 10.0]
    """)


def test_a_shared_section_leaves_another_nodes_keys_to_it(tmp_path: Path) -> None:
    """`/**:` with wheel keys: the spacecraft ignores them (as a ROS node ignores keys it does
    not declare) and takes the keys it knows; the wheel takes its own."""
    path = tmp_path / 'shared.yaml'
    path.write_text(SHARED, encoding='utf-8')
    spacecraft = read_node_params(path, '/spacecraft_node', SPACECRAFT)
    assert sorted(spacecraft) == ['inertia', 'publish_rate', 'wheels']
    assert SPACECRAFT.from_flat(spacecraft, str(path)).publish_rate == 50.0
    wheel = WHEEL.from_flat(read_node_params(path, '/rw1/wheel_node', WHEEL))
    assert (wheel.wheel.inertia, wheel.publish_rate) == (0.05, 50.0)
    # without the node's own names, the reader keeps every key (the node's table decides)
    assert 'wheel.inertia' in read_params_file(path, '/spacecraft_node')


@pytest.mark.parametrize('section, key', [('/**', 'wheel.inertai'),
                                          ('/spacecraft_node', 'wheel.inertia')])
def test_a_key_no_node_knows_or_in_a_nodes_own_section_is_refused(tmp_path: Path, section: str,
                                                                   key: str) -> None:
    """A typo is refused even in a shared section (with "did you mean"), and another node's key
    in a section that names this node is refused as ever."""
    group, name = key.split('.')
    path = tmp_path / 'typo.yaml'
    path.write_text(f"{section}:\n  ros__parameters:\n    wheels: ['/rw1']\n"
                    f'    {group}:\n      {name}: 0.05\n', encoding='utf-8')
    with pytest.raises(ParameterError, match=f"'{key}'.*unknown parameter") as err:
        SPACECRAFT.from_flat(read_node_params(path, '/spacecraft_node', SPACECRAFT),
                             str(path))
    assert str(path) in str(err.value)
    if section == '/**':  # the closest names of every node, the wheel's among them
        assert "did you mean 'wheel.inertia'" in str(err.value)
    with pytest.raises(ParameterError, match="did you mean 'wheel.inertia'"):
        load_config(_write(tmp_path, "/**:\n  ros__parameters:\n    wheel:\n      inertai: 1\n"))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / 'wheel.yaml'
    path.write_text(text, encoding='utf-8')
    return path


def test_an_unknown_parameter_gets_the_closest_names() -> None:
    with pytest.raises(ParameterError, match="did you mean 'publish_rate'"):
        WHEEL.from_flat({'publish_rat': 100.0}, '-p')
    with pytest.raises(ParameterError, match="--help lists the known ones") as err:
        WHEEL.from_flat({'zzz_qqq': 1.0}, '-p')
    assert 'did you mean' not in str(err.value)


def test_a_rule_between_parameters_names_where_each_value_came_from(tmp_path: Path) -> None:
    """publish_rate given, physics_rate its default: the default is not blamed on the source."""
    with pytest.raises(ParameterError) as err:
        WHEEL.from_flat({'publish_rate': 300.0}, '-p')
    assert str(err.value) == ("parameter 'physics_rate' = 1000.0 (the default; publish_rate = "
                              "300.0 in -p): an integer multiple of publish_rate = 300.0 Hz")
    # the value the rule refuses is among those given: named by their source, as before
    with pytest.raises(ParameterError, match=r"'physics_rate' = 1050.0 \(in f.yaml\)"):
        WHEEL.from_flat({'physics_rate': 1050.0}, 'f.yaml')
    # a run-time change against a running value
    running = WHEEL.from_flat({'friction.static': 0.003, 'friction.coulomb': 0.002})
    with pytest.raises(ParameterError, match=r"'friction.static' = 0.003 \(the running value; "
                       r"friction.coulomb = 0.004 in runtime change\)"):
        WHEEL.replace(running, {'friction.coulomb': 0.004})
