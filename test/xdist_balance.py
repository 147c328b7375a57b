"""How `make test` shares the suite between its xdist workers (`--dist loadgroup`).

A test that starts no node or file once for a whole module (no module-, class- or
package-scoped fixture) is a unit of work of its own: the heavy files of live tests (each test
starts and stops its own loop) spread over both workers instead of keeping one busy alone for
four minutes. Tests that share such a fixture stay together, one group per file, so the
fixture starts once. The units go out heaviest first, by the seconds each test took in a run
of the suite (test/durations.json; `make test PYTEST_ARGS=--store-durations` writes it anew),
so that the last ones to start are short and both workers finish together. A test the file
does not name counts as a second. Only the order and the grouping change: every test runs, as
it is, on a worker in a ROS domain of its own (test/conftest.py).
"""

from __future__ import annotations

import json
from collections import OrderedDict
from pathlib import Path
from typing import Any

import pytest

DURATIONS = Path(__file__).resolve().parent / 'durations.json'
"""Seconds per test (setup, call and teardown), from one run of the suite."""
UNKNOWN_S = 1.0
"""What a test the durations file does not name is counted as, s."""
SHARED_SCOPES = frozenset({'module', 'class', 'package'})


def _plain_nodeid(nodeid: str) -> str:
    """The test's own node ID, without the `@group` that --dist loadgroup appends."""
    return nodeid.split('@')[0] if nodeid.rfind('@') > nodeid.rfind(']') else nodeid


def _shares_a_fixture(item: pytest.Item) -> bool:
    """Whether the test uses a fixture made once for more than one test of its file."""
    info = getattr(item, '_fixtureinfo', None)
    if info is None:
        return True  # not a plain test function: keep it with its file
    return any(d.scope in SHARED_SCOPES for defs in info.name2fixturedefs.values() for d in defs)


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook reads the marks into the node IDs
def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Group every test that shares a file's fixture with the rest of its file."""
    for item in items:
        if not any(True for _ in item.iter_markers('xdist_group')) and _shares_a_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.path.relative_to(
                config.rootpath).as_posix()))


def _load_durations() -> dict[str, float]:
    try:
        return {str(k): float(v) for k, v in json.loads(DURATIONS.read_text('utf-8')).items()}
    except (OSError, ValueError, AttributeError):
        return {}


def pytest_xdist_make_scheduler(config: pytest.Config, log: Any) -> Any:
    """--dist loadgroup with its units of work heaviest first; other modes as xdist has them."""
    if config.getoption('dist') != 'loadgroup':
        return None
    from xdist.scheduler import LoadGroupScheduling

    durations = _load_durations()

    class HeaviestFirst(LoadGroupScheduling):
        """xdist's loadgroup, its queue sorted by the units' seconds (most first) once built."""

        _sorted = False

        def _assign_work_unit(self, node: Any) -> None:
            if not self._sorted:  # the first assignment comes once the whole queue is built
                self._sorted = True
                units = sorted(self.workqueue.items(), key=lambda unit: -sum(
                    durations.get(_plain_nodeid(n), UNKNOWN_S) for n in unit[1]))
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
    nodeid = _plain_nodeid(report.nodeid)
    _took[nodeid] = _took.get(nodeid, 0.0) + report.duration


def pytest_sessionfinish(session: pytest.Session) -> None:
    """With --store-durations, write the seconds of this run (on the controller only)."""
    config = session.config
    if config.getoption('store_durations') and not hasattr(config, 'workerinput') and _took:
        DURATIONS.write_text(json.dumps({k: round(v, 2) for k, v in sorted(_took.items())},
                                        indent=0) + '\n', encoding='utf-8')
