"""The folders of rw_ros/ are layers (doc/architecture.md): a module imports only from below."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / 'rw_ros'
LAYERS = (
    ('interface', 'resources'),
    ('params',),
    ('model',),
    ('nsp',),
    ('nodes',),
    ('files',),
    ('offline',),
    ('plots', 'live'),
    ('cli',),
)
"""Bottom to top, as doc/architecture.md draws them; a package may import a lower layer's."""
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def part_of(module: str) -> str | None:
    """The top folder (or module) of rw_ros that a dotted module name is in, or None."""
    parts = module.split('.')
    return parts[1] if parts[0] == 'rw_ros' and len(parts) > 1 else None


def imports(path: Path) -> list[tuple[int, str]]:
    """(line, module) of every absolute import of rw_ros in a file, in functions too."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found += [(node.lineno, node.module)]
            found += [(node.lineno, f'{node.module}.{a.name}') for a in node.names
                      if node.module == 'rw_ros']
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
    return [(line, m) for line, m in found if part_of(m) is not None]


def upward(root: Path = PACKAGE) -> list[str]:
    """Every import in rw_ros/ of a layer above the importing module's, or of its own layer's
    other folder ('file:line: a -> b')."""
    found = []
    for path in sorted(root.rglob('*.py')):
        rel = path.relative_to(root).parts
        own = rel[0] if len(rel) > 1 else rel[0].removesuffix('.py')
        if own not in RANK:
            continue
        for line, module in imports(path):
            other = part_of(module)
            if other in RANK and other != own and RANK[other] >= RANK[own]:
                found.append(f'{path.relative_to(root)}:{line}: {own} -> {other}')
    return found


def test_every_folder_of_the_package_has_a_layer() -> None:
    folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and p.name != '__pycache__'}
    modules = {p.stem for p in PACKAGE.glob('*.py')} - {'__init__'}
    assert folders | modules == set(RANK), sorted((folders | modules) ^ set(RANK))


def test_no_import_runs_up_a_layer() -> None:
    assert upward() == []


def test_the_check_sees_an_import_that_runs_up(tmp_path: Path) -> None:
    """A model module that imports a node (even inside a function) is caught."""
    (tmp_path / 'model').mkdir()
    (tmp_path / 'model' / 'x.py').write_text(
        'import math\n\n\ndef f():\n    from rw_ros.nodes import wheel_node\n', encoding='utf-8')
    (tmp_path / 'cli').mkdir()
    (tmp_path / 'cli' / 'y.py').write_text('from rw_ros.model import Wheel\n', encoding='utf-8')
    assert upward(tmp_path) == ['model/x.py:5: model -> nodes']
