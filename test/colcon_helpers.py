"""A colcon workspace holding a copy of the package, built once per test module that asks.

The fixture `workspace` is module-scoped: a test module imports `workspace_fixture` (and
`Workspace` for the annotation); `run` runs a command with its output captured as text.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

VENV_BIN = Path(sys.executable).parent


def run(args: list[str], cwd: Path, env: dict[str, str], timeout: float = 300.0):
    """Run ``args`` and return the completed process, its output captured as text."""
    return subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True,
                          timeout=timeout)


class Workspace:
    """A colcon workspace holding a copy of the package, built once."""

    def __init__(self, root: Path, env: dict[str, str], listing: str) -> None:
        self.root = root
        self.env = env
        self.listing = listing
        self.prefix = root / 'install' / 'rw_ros'

    def sourced(self, *args: str) -> subprocess.CompletedProcess[str]:
        """Run ``args`` after ``source install/setup.bash``, as a ROS 2 user would."""
        script = 'source install/setup.bash && exec "$@"'
        return run(['bash', '-c', script, 'bash', *args], cwd=self.root, env=self.env)


@pytest.fixture(scope='module', name='workspace')
def workspace_fixture(tmp_path_factory: pytest.TempPathFactory, package_copy) -> Workspace:
    root = tmp_path_factory.mktemp('colcon_ws')
    package_copy(root / 'src' / 'rw_ros')
    env = dict(os.environ)
    env['PATH'] = os.pathsep.join([str(VENV_BIN), env.get('PATH', '')])
    env['COLCON_HOME'] = str(root / '.colcon')  # no user defaults.yaml or mixins
    env.pop('PYTHONPATH', None)
    colcon = str(VENV_BIN / 'colcon')

    listing = run([colcon, 'list', '--base-paths', 'src'], cwd=root, env=env)
    assert listing.returncode == 0, listing.stderr
    build = run([colcon, 'build', '--base-paths', 'src', '--event-handlers', 'console_direct+'],
                cwd=root, env=env)
    assert build.returncode == 0, f'colcon build failed:\n{build.stdout}\n{build.stderr}'
    return Workspace(root, env, listing.stdout)
