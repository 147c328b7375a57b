"""doc/: the parameter tables of doc/interface.md against every node's declared parameters.

The documents are written text; this test only compares. Each table follows a marker line
`<!-- parameter table: NODE -->` and has the columns parameter, unit, default, range, at run
time, meaning. Names, units, defaults, ranges and the run-time flag must equal the node's table
(rw_ros.model), formatted by the rules below, so the doc cannot drift from the code.
"""

from __future__ import annotations

import re
import subprocess
from pathlib import Path
from typing import Any

import pytest

from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.wheel.parameters import TELEMETRY_RATES, WHEEL
from rw_ros.params.specs import DOUBLE, DOUBLE_ARRAY, INTEGER, ParamInfo, Spec

REPO_ROOT = Path(__file__).resolve().parents[2]
DOC = REPO_ROOT / 'doc'
TABLES = {'wheel_node': WHEEL, 'attitude_controller_node': CONTROLLER}
try:  # the spacecraft's table
    from rw_ros.model.spacecraft import SPACECRAFT
    TABLES['spacecraft_node'] = SPACECRAFT
except ImportError:  # pragma: no cover
    pass

# Defaults the doc states as a rule rather than a number (the table holds the resolved value).
RULES = {('wheel_node', 'friction.static'): '= friction.coulomb',
         **{('wheel_node', f'telemetry.{name}'): '= publish_rate' for name in TELEMETRY_RATES}}
_INT64_MAX = 2**63 - 1


def _num(x: float | int) -> str:
    return repr(float(x)) if isinstance(x, float) else str(x)


def range_text(spec: Spec) -> str:
    """The range column: [lo, hi] with ( ) for open bounds, ≥ / > / ≤ / <, choices, or –."""
    if spec.choices:
        return ', '.join(spec.choices)
    if spec.kind not in (DOUBLE, DOUBLE_ARRAY, INTEGER):
        return '–'
    low = spec.low
    high = None if spec.high == _INT64_MAX else spec.high
    if low is not None and high is not None:
        return (('(' if spec.low_open else '[') + f'{_num(low)}, {_num(high)}'
                + (')' if spec.high_open else ']'))
    if low is not None:
        return ('> ' if spec.low_open else '≥ ') + _num(low)
    if high is not None:
        return ('< ' if spec.high_open else '≤ ') + _num(high)
    return '–'


def default_text(info: ParamInfo) -> str:
    """The default column: required, true/false, the string ('' shown as ''), a number, a list."""
    value: Any = info.default
    if info.spec.required:
        return 'required'
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, str):
        return value or "''"
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_num(x) for x in value) + ']'
    return _num(value)


def expected_rows(node: str) -> dict[str, tuple[str, str, str, str]]:
    """name -> (unit, default, range, at run time) as the doc must show them."""
    rows = {}
    for name, info in TABLES[node].specs.items():
        unit = '–' if info.spec.unit == '-' else info.spec.unit
        default = RULES.get((node, name), default_text(info))
        rows[name] = (unit, default, range_text(info.spec), 'yes' if info.spec.runtime else '–')
    return rows


def doc_rows(text: str, node: str) -> dict[str, tuple[str, str, str, str]]:
    """The rows of the table after `<!-- parameter table: node -->`, backticks removed."""
    marker = f'<!-- parameter table: {node} -->'
    assert text.count(marker) == 1, f'doc/interface.md: one {marker!r} expected'
    lines = text.split(marker, 1)[1].lstrip('\n').splitlines()
    header = [c.strip() for c in lines[0].strip('|').split('|')]
    assert header == ['parameter', 'unit', 'default', 'range', 'at run time', 'meaning'], header
    rows: dict[str, tuple[str, str, str, str]] = {}
    for line in lines[2:]:
        if not line.startswith('|'):
            break
        cells = [c.strip().replace('`', '') for c in line.strip().strip('|').split('|')]
        assert len(cells) == 6, line
        assert cells[0] not in rows, f'{node}: {cells[0]} listed twice'
        assert cells[5], f'{node}: {cells[0]} has no meaning'
        rows[cells[0]] = (cells[1], cells[2], cells[3], cells[4])
    return rows


@pytest.mark.parametrize('node', sorted(TABLES))
def test_parameter_tables_match_the_declared_parameters(node: str) -> None:
    """Every declared parameter is in doc/interface.md with its unit, default, range and
    run-time flag, and the doc lists no parameter the node lacks."""
    text = (DOC / 'interface.md').read_text(encoding='utf-8')
    got, want = doc_rows(text, node), expected_rows(node)
    assert sorted(set(want) - set(got)) == [], f'{node}: missing from doc/interface.md'
    assert sorted(set(got) - set(want)) == [], f'{node}: in doc/interface.md, not declared'
    for name in want:
        assert got[name] == want[name], (node, name, 'doc:', got[name], 'declared:', want[name])


def test_the_table_format_is_what_the_test_reads() -> None:
    """The formatting rules on known cases, so a wrong rule cannot pass both sides."""
    specs = WHEEL.specs
    assert range_text(specs['wheel.inertia'].spec) == '[1e-09, 10.0]'
    assert range_text(specs['motor.ripple'].spec) == '[0.0, 1.0)'
    assert range_text(specs['random_seed'].spec) == '≥ 0'
    assert range_text(specs['model'].spec) == 'ideal, near_ideal, proposed'
    assert default_text(specs['wheel.axis']) == '[0.0, 0.0, 1.0]'
    assert default_text(specs['body_accel_topic']) == "''"


def _tracked_text_files() -> list[Path]:
    result = subprocess.run(['git', 'ls-files', '-z'], cwd=REPO_ROOT, capture_output=True,
                            text=True, timeout=60)
    if result.returncode != 0:
        pytest.skip('not a git checkout')
    return [REPO_ROOT / p for p in result.stdout.split('\0')
            if p and Path(p).suffix in ('.py', '.md', '.yaml', '.txt', '.xml', '.cfg', '')]


def test_nothing_points_to_documents_outside_the_repository() -> None:
    """Messages, docstrings and docs point to doc/, not to reference files users cannot open."""
    outside = re.compile(r'(?<![\w/])(INTERFACE|MODEL)\.md')
    me = Path(__file__).resolve()
    found = []
    for path in _tracked_text_files():
        if path.resolve() == me or not path.is_file():
            continue
        text = path.read_text(encoding='utf-8', errors='replace')
        found += [f'{path.relative_to(REPO_ROOT)}:{text[:m.start()].count(chr(10)) + 1}'
                  for m in outside.finditer(text)]
    assert found == []


def test_every_doc_link_of_the_readme_exists() -> None:
    """The README's links into doc/ (and other repository files) open."""
    readme = (REPO_ROOT / 'README.md').read_text(encoding='utf-8')
    targets = re.findall(r'\]\(((?!https?:|#)[^)#\s]+)', readme)
    missing = [t for t in targets if not (REPO_ROOT / t).exists()]
    assert missing == []
