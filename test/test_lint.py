"""Lint: ruff over the whole repository, with ruff.toml (line length 99)."""

import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def test_ruff_check_passes() -> None:
    """Every Python file of the repository passes ``ruff check`` (the venv's ruff)."""
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--no-cache', '--output-format=concise', '.'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=120,
    )
    assert result.returncode == 0, f'ruff check failed:\n{result.stdout}{result.stderr}'


def test_ruff_uses_the_project_configuration() -> None:
    """The ruff that runs reads ruff.toml: line length 99."""
    result = subprocess.run(
        [sys.executable, '-m', 'ruff', 'check', '--show-settings', 'setup.py'],
        cwd=REPO_ROOT, capture_output=True, text=True, timeout=60, check=True,
    )
    assert f'Settings path: "{REPO_ROOT / "ruff.toml"}"' in result.stdout, result.stdout[:500]
    assert 'linter.line_length = 99\n' in result.stdout, result.stdout[:500]
