"""Packaging: package.xml as catkin_pkg reads it, and the `ros2 run` path through colcon build."""

from __future__ import annotations

import ast
import json
import os
import sys
import textwrap
import warnings
from pathlib import Path

import pytest
from catkin_pkg.package import parse_package
from colcon_helpers import Workspace, workspace_fixture  # noqa: F401 - the fixture workspace

import rw_ros

SOURCE_ROOT = Path(rw_ros.__file__).resolve().parent.parent

# rosdep keys of the Python modules that are not ROS packages of the same name.
ROSDEP_KEYS = {'numpy': 'python3-numpy', 'scipy': 'python3-scipy', 'yaml': 'python3-yaml',
               'matplotlib': 'python3-matplotlib', 'catkin_pkg': 'python3-catkin-pkg',
               'pytest': 'python3-pytest', 'hypothesis': 'python3-hypothesis',
               'serial': 'python3-serial', 'psutil': 'python3-psutil'}
# ROS packages whose Python module has the package's name.
ROS_PACKAGES = {'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'geometry_msgs',
                'sensor_msgs', 'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs',
                'rosidl_generator_py', 'ament_index_python', 'launch', 'launch_ros',
                'type_description_interfaces'}
# Imported modules without a rosdep key: pip dependencies, pinned in requirements.txt and named in
# the README's ROS 2 install steps (`rosdep install` cannot resolve them).
PIP_ONLY = {'rosbags': 'rosbags', 'foxglove': 'foxglove-sdk', 'websockets': 'websockets',
            'dask': 'dask', 'distributed': 'distributed', 'pyarrow': 'pyarrow'}
"""Module -> the PyPI distribution that installs it (rw-ros view's server, its tests' client;
rw-ros campaign's Dask and Parquet)."""
# Test tools the venv brings that have no rosdep key of their own (colcon runs the tests); xdist
# (pytest-xdist, pinned in requirements.txt) is `make test`'s workers: test/xdist_balance.py
# imports it only where it is installed.
NOT_ROSDEP = {'ruff', 'colcon_core', 'xdist'}
# The keys `rosdep install` resolves, as written in rosdistro: the ROS packages released in the
# distribution (distribution.yaml) and the system packages of rosdep/base.yaml and python.yaml.
# Written out here, not derived from the maps above, so that a made-up key (python3-rosbags)
# fails the check below.
RESOLVABLE_KEYS = {
    'rclpy', 'rcl_interfaces', 'builtin_interfaces', 'std_msgs', 'geometry_msgs', 'sensor_msgs',
    'diagnostic_msgs', 'std_srvs', 'rosgraph_msgs', 'rosidl_generator_py', 'ament_index_python',
    'launch', 'launch_ros', 'type_description_interfaces',
    'python3-numpy', 'python3-scipy', 'python3-yaml', 'python3-matplotlib',
    'python3-catkin-pkg', 'python3-pytest', 'python3-hypothesis', 'python3-serial',
    'python3-psutil',
}


def imported_modules(root: Path) -> set[str]:
    """Top-level modules imported anywhere in the .py files under root (function-local too)."""
    names: set[str] = set()
    for path in root.glob('**/*.py'):
        for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
            if isinstance(node, ast.Import):
                names.update(a.name.split('.')[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split('.')[0])
    return names - set(sys.stdlib_module_names) - {'rw_ros', '__future__'}


def _key(module: str) -> str:
    if module in ROSDEP_KEYS:
        return ROSDEP_KEYS[module]
    assert module in ROS_PACKAGES, f'{module}: imported, but neither a known ROS package nor ' \
        'in ROSDEP_KEYS: declare it in package.xml and name its rosdep key here (or, without ' \
        'a key, add it to PIP_ONLY, requirements.txt and the README)'
    return module


EXEC_DEPENDS = {_key(m) for m in (imported_modules(SOURCE_ROOT / 'rw_ros')
                                  | imported_modules(SOURCE_ROOT / 'launch')) - set(PIP_ONLY)}
# The console scripts setup.py installs, each with the module of its `main`.
CONSOLE_SCRIPTS = {
    'wheel_node': 'rw_ros/nodes/wheel_node.py',
    'spacecraft_node': 'rw_ros/nodes/spacecraft_node.py',
    'attitude_controller_node': 'rw_ros/nodes/attitude_controller_node.py',
    'rw-ros': 'rw_ros/cli/__init__.py',
}


def relative_files(root: Path, pattern: str) -> set[str]:
    """Return the files under ``root`` matching ``pattern``, relative to ``root``."""
    return {p.relative_to(root).as_posix() for p in root.glob(pattern) if p.is_file()}


def test_package_xml_parses_without_warnings() -> None:
    messages: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        package = parse_package(SOURCE_ROOT / 'package.xml', warnings=messages)
    assert messages == []
    assert package.name == 'rw_ros'
    assert package.package_format == 3
    assert package.get_build_type() == 'ament_python'
    assert package.version == rw_ros.__version__
    assert [str(lic) for lic in package.licenses] == ['Apache-2.0']
    assert {d.name for d in package.exec_depends} == EXEC_DEPENDS
    # The tests' own modules, and the benchmark harness that test_bench_harness.py imports.
    local = {p.stem for d in ('test', 'benchmarks') for p in (SOURCE_ROOT / d).glob('*.py')}
    test_only = {_key(m) for m in imported_modules(SOURCE_ROOT / 'test') - local - NOT_ROSDEP
                 - set(PIP_ONLY)}
    assert {d.name for d in package.test_depends} == test_only - EXEC_DEPENDS


def test_every_dependency_is_a_key_rosdep_resolves() -> None:
    """`rosdep install --from-paths src` fails on one unknown key: every key must resolve."""
    package = parse_package(SOURCE_ROOT / 'package.xml')
    declared = {d.name for group in (package.build_depends, package.buildtool_depends,
                                     package.build_export_depends, package.exec_depends,
                                     package.test_depends, package.doc_depends)
                for d in group}
    assert declared, 'package.xml declares no dependency'
    assert declared <= RESOLVABLE_KEYS, f'not rosdep keys: {sorted(declared - RESOLVABLE_KEYS)}'


def test_pip_only_dependencies_are_pinned_and_documented() -> None:
    """What rosdep cannot install is in requirements.txt and the README's ROS 2 install steps."""
    pinned = (SOURCE_ROOT / 'requirements.txt').read_text(encoding='utf-8')
    readme = (SOURCE_ROOT / 'README.md').read_text(encoding='utf-8')
    for module, distribution in PIP_ONLY.items():
        line = next(x for x in pinned.splitlines() if x.startswith(f'{distribution}=='))
        assert f'pip install {line.split()[0]}' in readme, module


def test_colcon_identifies_ament_python(workspace: Workspace) -> None:
    assert workspace.listing.split() == ['rw_ros', 'src/rw_ros', '(ros.ament_python)']


def test_ament_index_marker_and_package_xml_installed(workspace: Workspace) -> None:
    marker = workspace.prefix / 'share/ament_index/resource_index/packages/rw_ros'
    assert marker.is_file()
    assert (workspace.prefix / 'share/rw_ros/package.xml').is_file()


def test_config_and_launch_files_installed(workspace: Workspace) -> None:
    share = workspace.prefix / 'share' / 'rw_ros'
    for pattern in ('config/**/*.yaml', 'config/**/*.json', 'launch/*.py', 'doc/*.md'):
        assert relative_files(share, pattern) == relative_files(SOURCE_ROOT, pattern), pattern


@pytest.mark.parametrize('name', sorted(CONSOLE_SCRIPTS))
def test_console_script_installed_where_ros2_run_looks(workspace: Workspace, name: str) -> None:
    script = workspace.prefix / 'lib' / 'rw_ros' / name
    assert (SOURCE_ROOT / CONSOLE_SCRIPTS[name]).is_file()
    assert script.is_file() and os.access(script, os.X_OK), script


def test_an_installed_node_points_its_help_to_the_installed_doc(workspace: Workspace) -> None:
    """Not to the sources' doc/, which an installed package does not have."""
    result = workspace.sourced(str(workspace.prefix / 'lib' / 'rw_ros' / 'wheel_node'), '--help')
    assert result.returncode == 0, result.stderr
    doc = workspace.prefix / 'share' / 'rw_ros' / 'doc' / 'interface.md'
    assert f'Topics, units and the parameters below: {doc}\n' in result.stdout
    assert doc.is_file()


def test_installed_rw_ros_answers_help(workspace: Workspace) -> None:
    result = workspace.sourced(str(workspace.prefix / 'lib' / 'rw_ros' / 'rw-ros'), '--help')
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('usage: rw-ros')
    for command in ('simulate', 'plot', 'demo'):
        assert command in result.stdout


PROBE = textwrap.dedent("""
    import json
    from ament_index_python.packages import get_package_share_directory
    import rw_ros
    from rw_ros import resources
    location = resources.share_location()
    print(json.dumps({
        'module': rw_ros.__file__,
        'ament_share': get_package_share_directory('rw_ros'),
        'origin': location.origin,
        'path': str(location.path),
        'configs': {n: str(resources.config_path(n)) for n in resources.config_names()},
    }))
""")


def test_ament_index_finds_the_install(workspace: Workspace) -> None:
    result = workspace.sourced('python3', '-c', PROBE)
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout)
    share = workspace.prefix / 'share' / 'rw_ros'

    assert Path(found['module']).is_relative_to(workspace.prefix), 'imported from elsewhere'
    assert Path(found['ament_share']) == share
    assert (found['origin'], Path(found['path'])) == ('ament_index', share)
    assert set(found['configs']) == relative_files(SOURCE_ROOT / 'config', '**/*.yaml')
    for name, path in found['configs'].items():
        assert Path(path) == share / 'config' / name
