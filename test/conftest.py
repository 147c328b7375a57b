"""Test scaffolding: a ROS domain of its own per session, numpy warnings as errors, helpers,
and the `ros` marker on every test that needs ROS 2."""

from __future__ import annotations

import ast
import functools
import importlib.abc
import os
import re
import shutil
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import pytest
import xdist_balance

from rw_ros.live.domain import DOMAIN_IDS, claim_domain_id, lock_domain_id, release_domain_id

REPO_ROOT = Path(__file__).resolve().parent.parent
TEST_DIR = REPO_ROOT / 'test'


# The IDs ROS 2 accepts at all (the DDS port formula leaves the port range above 232).
VALID_DOMAIN_IDS = range(0, 233)
_domain_source = 'claimed'  # or 'from the environment'
_SESSION_DOMAIN = 'RW_ROS_SESSION_DOMAIN_ID'
"""The domain a session set for itself (so that its xdist workers know it is not the user's)."""


def _exported_domain_id(text: str) -> int:
    """The ROS_DOMAIN_ID the user exported, locked for this session; a usage error if unusable.

    An exported ID is the user's choice (a domain kept free for tests, say), so the session runs
    in it. Two sessions in one domain would hear each other's nodes, so a second session with
    the same exported ID is refused, not silently shared.
    """
    try:
        domain_id = int(text)
    except ValueError:
        domain_id = -1
    if domain_id not in VALID_DOMAIN_IDS:
        raise pytest.UsageError(f'ROS_DOMAIN_ID={text!r}: ROS 2 accepts an integer from 0 to '
                                '232; unset it to let the session claim a free one')
    if not lock_domain_id(domain_id):
        raise pytest.UsageError(f'ROS_DOMAIN_ID={domain_id} (exported) is in use by another '
                                'rw_ros test session; export another, or unset it to let each '
                                'session claim a free one')
    return domain_id


def pytest_addoption(parser: pytest.Parser) -> None:
    """The options of test/xdist_balance.py."""
    xdist_balance.addoption(parser)


def pytest_configure(config: pytest.Config) -> None:
    """Set the ROS environment before any test module imports rclpy; subprocesses inherit it.

    An exported ROS_DOMAIN_ID is used as it is; without one the session claims a free ID in
    1-101, so that parallel sessions (and the machine's other ROS processes, in domain 0) do not
    hear each other.
    """
    global _domain_source
    if config.pluginmanager.hasplugin('xdist'):  # how `make test` shares the suite out
        config.pluginmanager.register(xdist_balance, 'rw_ros_xdist_balance')
    if os.environ.get('RW_ROS_BLOCK_ROS') == '1':
        sys.meta_path.insert(0, _NoRos())
    exported = os.environ.get('ROS_DOMAIN_ID', '').strip()
    if hasattr(config, 'workerinput') and exported == os.environ.get(_SESSION_DOMAIN):
        # an xdist worker (`make test` runs several): the ID it inherited is its controller's,
        # and two workers in one domain would hear each other's nodes; each claims its own
        exported = ''
    if exported:
        _domain_source = 'from the environment'
        domain_id = _exported_domain_id(exported)
    else:
        _domain_source = 'claimed'
        domain_id = claim_domain_id()
        if domain_id is None:
            raise RuntimeError(f'every ROS_DOMAIN_ID in {DOMAIN_IDS} is held by a test session')
    os.environ['ROS_DOMAIN_ID'] = str(domain_id)
    os.environ[_SESSION_DOMAIN] = str(domain_id)
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_LOCALHOST_ONLY', None)  # deprecated; conflicts with the line above
    # The ROS 2 wheels install share/ under the venv prefix; ament_index_python needs it listed.
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if sys.prefix not in prefixes:
        os.environ['AMENT_PREFIX_PATH'] = os.pathsep.join([sys.prefix, *prefixes])


def pytest_unconfigure(config: pytest.Config) -> None:
    """Release the session's domain lock."""
    release_domain_id()


def pytest_report_header(config: pytest.Config) -> str:
    """Show the ROS environment of the session in pytest's header."""
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} ({_domain_source}) "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']} "
        f'python={sys.prefix}'
    )


@pytest.fixture(autouse=True)
def numpy_errors_raise() -> Iterator[None]:
    """Make numpy's floating-point warnings errors in every test (in this process).

    Division by zero, overflow and invalid operations raise FloatingPointError; underflow stays
    ignored as numpy's default, since a result rounding to zero is not a fault.
    """
    with np.errstate(divide='raise', over='raise', invalid='raise', under='ignore'):
        yield


# ---------------------------------------------------------------------------- the `ros` marker
# A test needs ROS 2 when its module imports rclpy, a ROS interface package or the ament/colcon
# tools, directly or through a module of this repository (at any depth, an import inside a
# function included), or names a node program to run (`python -m` a node module).
# Everything else is the pure core and its tooling: `pytest -m "not ros"` runs it alone.
ROS_PACKAGES = frozenset({'rclpy', 'rcl_interfaces', 'rosidl_runtime_py', 'rosidl_generator_py',
                          'rosidl_parser', 'builtin_interfaces', 'rosgraph_msgs', 'rmw',
                          'ament_index_python', 'catkin_pkg', 'colcon_core', 'launch',
                          'launch_ros'})
"""Top-level packages of ROS 2 besides the `*_msgs`, `*_srvs` and `*_interfaces` families."""
_NODE_PROGRAM = re.compile(r'rw_ros\.nodes\.(\{|\w+_node\b)')
# Where this repository's own modules live: the source tree, test/ (helpers and other test
# modules), benchmarks/ (which test_bench_harness puts on sys.path).
_LOCAL_ROOTS = (REPO_ROOT, TEST_DIR, REPO_ROOT / 'benchmarks')


def is_ros_package(module: str) -> bool:
    """Whether a dotted module name belongs to ROS 2 (not to this repository)."""
    top = module.split('.')[0]
    return top in ROS_PACKAGES or top.endswith(('_msgs', '_srvs', '_interfaces'))


def _local_module(module: str) -> Path | None:
    """The file of one of this repository's modules, or None (a third-party or stdlib one)."""
    parts = module.split('.')
    for root in _LOCAL_ROOTS:
        for candidate in (root.joinpath(*parts).with_suffix('.py'),
                          root.joinpath(*parts, '__init__.py')):
            if candidate.is_file():
                return candidate
    return None


@functools.cache
def _direct_use(path: Path) -> tuple[str | None, tuple[Path, ...]]:
    """(what ROS 2 the file itself uses, or None; the repository modules it imports), from
    every import anywhere in it (functions included) and the node programs it names."""
    text = path.read_text(encoding='utf-8')
    names: set[str] = set()
    for node in ast.walk(ast.parse(text, str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f'{node.module}.{alias.name}' for alias in node.names)
    names |= {'.'.join(n.split('.')[:i]) for n in names for i in range(1, n.count('.') + 1)}
    ros = sorted(n for n in names if is_ros_package(n))
    # Inside the package a node module's name is a lookup (the stop handler's list of node
    # programs); in a test or benchmark it is a process to start.
    runs_node = not path.is_relative_to(REPO_ROOT / 'rw_ros') and _NODE_PROGRAM.search(text)
    use = f'imports {ros[0]}' if ros else 'runs a node program' if runs_node else None
    local = {m for m in map(_local_module, sorted(names)) if m is not None and m != path}
    return use, tuple(sorted(local))


@functools.cache
def ros_reason(path: Path) -> str | None:
    """Why the module at `path` needs ROS 2 (the chain of imports to it), or None."""
    start = path.resolve()
    parent: dict[Path, Path | None] = {start: None}
    queue = [start]
    for module in queue:  # breadth first: the shortest chain
        use, imported = _direct_use(module)
        if use is not None:
            chain = [module]
            while parent[chain[-1]] is not None:
                chain.append(parent[chain[-1]])
            names = [str(m.relative_to(REPO_ROOT) if m.is_relative_to(REPO_ROOT) else m)
                     for m in reversed(chain)]
            return f'{" -> ".join(names)} {use}'
        for m in imported:
            if m not in parent:
                parent[m] = module
                queue.append(m)
    return None


def _markexpr_excludes_ros(config: pytest.Config) -> bool:
    """Whether the session runs with `-m "not ros"` (the pure core alone)."""
    return ' '.join(str(config.option.markexpr).split()) == 'not ros'


def pytest_ignore_collect(collection_path: Path, config: pytest.Config) -> bool | None:
    """With `-m "not ros"`, do not even import a module that needs ROS 2."""
    if (_markexpr_excludes_ros(config) and collection_path.suffix == '.py'
            and collection_path.name.startswith('test_') and ros_reason(collection_path)):
        return True
    return None


def pytest_collection_modifyitems(config: pytest.Config, items: Sequence[pytest.Item]) -> None:
    """Mark every test whose module needs ROS 2 with `ros`."""
    for item in items:
        if ros_reason(item.path) is not None:
            item.add_marker(pytest.mark.ros)


class _NoRos(importlib.abc.MetaPathFinder):
    """Refuses every ROS 2 import (RW_ROS_BLOCK_ROS=1): proves a selection runs without ROS."""

    def find_spec(self, fullname: str, path: object, target: object = None) -> None:
        if is_ros_package(fullname):
            raise ImportError(f'{fullname}: ROS 2 imports are blocked (RW_ROS_BLOCK_ROS=1)')


@pytest.fixture(autouse=True)
def non_ros_tests_import_no_ros(request: pytest.FixtureRequest) -> Iterator[None]:
    """A test not marked `ros` that imports rclpy fails (seen where nothing had imported it)."""
    watch = 'rclpy' not in sys.modules and request.node.get_closest_marker('ros') is None
    yield
    if watch and 'rclpy' in sys.modules:
        pytest.fail(f'{request.node.nodeid} is not marked ros but imported rclpy: '
                    'see ros_reason in test/conftest.py')


# Source-tree entries that are not part of the package (environments, build output, caches).
_NOT_PACKAGE = ('.git', '.venv*', 'build', 'install', 'log', 'out', 'dist', '*.egg-info',
                '__pycache__', '.pytest_cache', '.ruff_cache')


def copy_package(destination: Path) -> Path:
    """Copy the package's source tree to ``destination`` (created) and return it."""
    shutil.copytree(REPO_ROOT, destination, ignore=shutil.ignore_patterns(*_NOT_PACKAGE))
    return destination


@pytest.fixture(scope='session')
def package_copy() -> Callable[[Path], Path]:
    """Return :func:`copy_package`, to build the package away from the shared source tree."""
    return copy_package


@pytest.fixture(scope='session')
def repo_root() -> Path:
    """Return the root of the source tree."""
    return REPO_ROOT
