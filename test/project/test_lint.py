"""Lint: ruff over the repository's tracked Python files, with ruff.toml (line length 99).

Only files git tracks are checked, so a scratch file in a checkout does not fail `make test`.
Outside a git checkout (a source copy) every Python file of the tree is checked.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def python_files(root: Path) -> list[str] | None:
    """The tracked `*.py` files under root that exist, or None if root is not a git checkout."""
    if shutil.which('git') is None:
        return None
    result = subprocess.run(['git', 'ls-files', '-z', '--cached', '--', '*.py'], cwd=root,
                            capture_output=True, text=True, timeout=60)
    if result.returncode != 0:
        return None
    return [p for p in result.stdout.split('\0') if p and (root / p).is_file()]


def ruff_check(root: Path) -> subprocess.CompletedProcess[str]:
    """Run the venv's `ruff check` on root's tracked Python files (all of them outside git)."""
    files = python_files(root)
    targets = ['.'] if files is None else files
    return subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', '--output-format=concise',
         '--force-exclude', *targets],
        cwd=root, capture_output=True, text=True, timeout=120,
    )


def test_ruff_check_passes() -> None:
    """Every tracked Python file of the repository passes ``ruff check``."""
    result = ruff_check(REPO_ROOT)
    assert result.returncode == 0, f'ruff check failed:\n{result.stdout}{result.stderr}'


def test_an_untracked_scratch_file_is_not_linted(tmp_path: Path) -> None:
    """In a checkout, a tracked file with an error fails the check; an untracked one does not."""
    if shutil.which('git') is None:
        return  # the listing falls back to the whole tree; nothing to tell apart
    shutil.copy(REPO_ROOT / 'ruff.toml', tmp_path / 'ruff.toml')
    (tmp_path / 'good.py').write_text('"""A tracked module."""\n')
    (tmp_path / 'scratch.py').write_text('import os\n')  # F401, untracked
    subprocess.run(['git', 'init', '-q'], cwd=tmp_path, check=True)
    subprocess.run(['git', 'add', 'good.py', 'ruff.toml'], cwd=tmp_path, check=True)
    assert python_files(tmp_path) == ['good.py']
    assert ruff_check(tmp_path).returncode == 0
    subprocess.run(['git', 'add', 'scratch.py'], cwd=tmp_path, check=True)
    tracked = ruff_check(tmp_path)
    assert tracked.returncode == 1 and 'scratch.py' in tracked.stdout


def test_ruff_uses_the_project_configuration() -> None:
    """The ruff that runs reads ruff.toml: line length 99."""
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--show-settings', 'setup.py'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=True,
    )
    assert f'Settings path: "{REPO_ROOT / "ruff.toml"}"' in result.stdout, result.stdout[:500]
    assert 'linter.line_length = 99\n' in result.stdout, result.stdout[:500]
