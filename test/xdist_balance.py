"""How `make test` shares the suite between its xdist workers (`--dist loadscope`).

A test that starts no node or file once for a whole module (no module-, class- or
package-scoped fixture) is a unit of work of its own: the heavy files of live tests (each test
starts and stops its own loop) spread over both workers instead of keeping one busy alone for
four minutes. Tests that share such a fixture stay together, one group per file, so the
fixture starts once. The units go out heaviest first, by the seconds each test took in a run
of the suite (test/durations.json; `make test PYTEST_ARGS=--store-durations` writes it anew),
so that the last ones to start are short and both workers finish together. A test the file
does not name counts as a second. Only the order and the grouping change: every test runs, as
it is, on a worker in a ROS domain of its own (test/conftest.py).

A module fixture lives until its worker leaves the module, so the file's other tests may run
beside it, in any order: one whose nodes would disturb them (a loop in the root namespace, a
/clock) is class-scoped, with its tests in the class (test_closed_loop_live.py's TestOneSlew).
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import pytest

DURATIONS = Path(__file__).resolve().parent / 'durations.json'
"""Seconds per test (setup, call and teardown), from one run of the suite."""
UNKNOWN_S = 1.0
"""What a test the durations file does not name is counted as, s."""
SHARED_SCOPES = frozenset({'module', 'class', 'package'})


def _shared_fixtures(item: pytest.Item) -> set[str] | None:
    """The fixtures the test uses that are made once for more than one test of its file (None:
    not a plain test function: one unit with the others of its file)."""
    info = getattr(item, '_fixtureinfo', None)
    if info is None:
        return None
    return {name for name, defs in info.name2fixturedefs.items()
            if any(d.scope in SHARED_SCOPES for d in defs)}


def _groups(items: list[pytest.Item], root: Path) -> dict[str, str]:
    """The unit of work of every test: the tests of a file linked by a shared fixture (one
    using fixtures a and b joins those using a with those using b) are one unit; a test that
    shares none is a unit of its own."""
    owner: dict[tuple[str, str], str] = {}  # (file, fixture) -> its unit's name

    def find(key: tuple[str, str]) -> str:
        while owner[key] != key[1]:
            key = (key[0], owner[key])
        return key[1]

    uses: dict[str, tuple[str, set[str] | None]] = {}
    for item in items:
        path = item.path.relative_to(root).as_posix()
        shared = _shared_fixtures(item)
        names = {''} if shared is None else shared  # '' stands for the whole file
        uses[item.nodeid] = (path, names if names else None)
        if not names:
            continue
        for name in names:
            owner.setdefault((path, name), name)
        first, *rest = sorted(find((path, n)) for n in names)
        for other in rest:
            owner[(path, other)] = first
    out = {}
    for nodeid, (path, names) in uses.items():
        out[nodeid] = nodeid if names is None else f'{path}::{find((path, min(names)))}'
    return out


# xdist's own --dist loadgroup cannot carry the grouping here: it appends `@group` to
# `item._nodeid`, which pytest 9 no longer reads (a node's ID is `item._id`), so every test
# went out alone and a module fixture started on both workers. Each worker instead writes the
# group of every test it collected to a file the controller named (all workers collect the
# same tests), before it reports its collection finished; the scheduler reads it.
_GROUPS_KEY = 'rw_ros_groups_file'


def pytest_configure_node(node: Any) -> None:
    """The file the worker writes its tests' groups to (on the controller)."""
    node.workerinput[_GROUPS_KEY] = str(_groups_dir(node.config) / f'{node.gateway.id}.json')


def _groups_dir(config: pytest.Config) -> Path:
    if not hasattr(config, '_rw_ros_groups_dir'):
        config._rw_ros_groups_dir = Path(tempfile.mkdtemp(prefix='rw_ros_xdist_'))
    return config._rw_ros_groups_dir


def pytest_unconfigure(config: pytest.Config) -> None:
    """Remove the controller's folder of group files."""
    if hasattr(config, '_rw_ros_groups_dir'):
        shutil.rmtree(config._rw_ros_groups_dir, ignore_errors=True)


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook tells the controller it is done
def pytest_collection_finish(session: pytest.Session) -> None:
    """On a worker: write the group of every test collected."""
    path = getattr(session.config, 'workerinput', {}).get(_GROUPS_KEY)
    if path:
        groups = _groups(session.items, session.config.rootpath)
        Path(path).write_text(json.dumps(groups), encoding='utf-8')


def _load_durations() -> dict[str, float]:
    try:
        return {str(k): float(v) for k, v in json.loads(DURATIONS.read_text('utf-8')).items()}
    except (OSError, ValueError, AttributeError):
        return {}


def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """--dist loadscope with the units above, heaviest first; other modes as xdist has them."""
    if config.getoption('dist') != 'loadscope':
        return None
    from xdist.scheduler import LoadScopeScheduling

    durations = _load_durations()
    groups: dict[str, str] = {}

    class HeaviestFirst(LoadScopeScheduling):
        """xdist's loadscope with the workers' groups, its queue sorted by the units' seconds
        (most first) once built."""

        _sorted = False

        def _split_scope(self, nodeid: str) -> str:
            if not groups:  # every worker has collected (and written) by now
                for path in sorted(_groups_dir(config).glob('*.json')):
                    groups.update(json.loads(path.read_text(encoding='utf-8')))
            return groups.get(nodeid, nodeid.split('::')[0])

        def _assign_work_unit(self, node: Any) -> None:
            if not self._sorted:  # the first assignment comes once the whole queue is built
                self._sorted = True
                units = sorted(self.workqueue.items(), key=lambda unit: -sum(
                    durations.get(n, UNKNOWN_S) for n in unit[1]))
                self.workqueue = OrderedDict(units)
            super()._assign_work_unit(node)

    return HeaviestFirst(config, log)


def addoption(parser: pytest.Parser) -> None:
    """--store-durations: write this run's seconds per test to test/durations.json (called by
    test/conftest.py's pytest_addoption: options come before the plugin is registered)."""
    parser.addoption('--store-durations', action='store_true',
                     help='write the seconds each test took to test/durations.json (the order '
                          'in which `make test` hands the tests to its workers)')


_took: dict[str, float] = {}


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    """Add up the setup, call and teardown of every test (a worker's reports included)."""
    _took[report.nodeid] = _took.get(report.nodeid, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    """With --store-durations, write the seconds of this run (on the controller only)."""
    config = session.config
    if config.getoption('store_durations') and not hasattr(config, 'workerinput') and _took:
        DURATIONS.write_text(json.dumps({k: round(v, 2) for k, v in sorted(_took.items())},
                                        indent=0) + '\n', encoding='utf-8')

