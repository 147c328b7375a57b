"""Packaging of rw_ros as a ROS 2 ament_python package (colcon) and a pip-installable one."""

import re
from collections import defaultdict
from pathlib import Path

from setuptools import find_packages, setup

PACKAGE = 'rw_ros'
HERE = Path(__file__).resolve().parent

# The console scripts: the three nodes (for `ros2 run rw_ros NODE`) and the command line.
CONSOLE_SCRIPTS = {
    'wheel_node': 'rw_ros.nodes.wheel_node:main',
    'spacecraft_node': 'rw_ros.nodes.spacecraft_node:main',
    'attitude_controller_node': 'rw_ros.nodes.attitude_controller_node:main',
    'rw-ros': 'rw_ros.cli:main',
}


def read_version() -> str:
    """Return ``__version__`` from rw_ros/__init__.py, the one place the version is written."""
    text = (HERE / PACKAGE / '__init__.py').read_text(encoding='utf-8')
    match = re.search(r"^__version__ = '([^']+)'$", text, re.MULTILINE)
    if match is None:
        raise RuntimeError('rw_ros/__init__.py: no line of the form __version__ = \'X.Y.Z\'')
    return match.group(1)


def data_files() -> list[tuple[str, list[str]]]:
    """Return the ament index marker, package.xml, config/**/*.yaml and *.json, launch/*.py and
    doc/*.md.

    Config files keep their subfolders: config/presets/a.yaml goes to share/rw_ros/config/presets.
    Paths are relative to this file's folder, as setuptools requires.
    """
    share = f'share/{PACKAGE}'
    files = [
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (share, ['package.xml']),
    ]
    groups: dict[str, list[str]] = defaultdict(list)
    # config/foxglove/*.json: the saved Foxglove layouts (issue 22)
    for path in sorted([*(HERE / 'config').glob('**/*.yaml'),
                        *(HERE / 'config').glob('**/*.json')]):
        rel = path.relative_to(HERE)
        groups[f'{share}/{rel.parent.as_posix()}'].append(rel.as_posix())
    for path in sorted((HERE / 'launch').glob('*.py')):
        groups[f'{share}/launch'].append(path.relative_to(HERE).as_posix())
    for path in sorted((HERE / 'doc').glob('*.md')):  # what a node's --help points to
        groups[f'{share}/doc'].append(path.relative_to(HERE).as_posix())
    files.extend(sorted(groups.items()))
    return files


def console_scripts() -> list[str]:
    """Return the entry points, `NAME = module:function`."""
    return [f'{name} = {target}' for name, target in CONSOLE_SCRIPTS.items()]


setup(
    name=PACKAGE,
    version=read_version(),
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=data_files(),
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Rwros maintainers',
    maintainer_email='maintainers@users.noreply.rwros.example',
    description='Simulated satellite reaction wheel for ROS 2',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={'console_scripts': console_scripts()},
)
