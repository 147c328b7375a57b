"""The README's shell and Python blocks, run as shown, in order, from a copy of the checkout.

A user follows the README top to bottom in a fresh shell: nothing of the project is on PATH
until a block runs `source .venv/bin/activate`, and later blocks build on the files earlier ones
wrote (`out/...`). A block that cannot run here is preceded by an explicit marker,
`<!-- readme-test: skip (reason) -->`: one that needs a ROS 2 install, runs until stopped, or is
the set-up itself. The rclpy example (`<!-- readme-test: with wheel_node in /rw1, stopped by
Ctrl-C -->`) runs against the README's own wheel_node command (marked as its wheel), and both
must end cleanly on SIGINT.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from node_helpers import WheelProcess, stop_processes, wait_for

REPO_ROOT = Path(__file__).resolve().parents[2]
README = REPO_ROOT / 'README.md'
WITH_WHEEL = 'with wheel_node in /rw1, stopped by Ctrl-C'
THE_WHEEL = 'the wheel of the rclpy example below, stopped by Ctrl-C'
MAX_SKIPPED = 8
"""Blocks that may be skipped: the few that cannot run here. More is a README that lies."""

_BLOCK = re.compile(r'^(?:<!-- readme-test: (?P<marker>.*?) -->\n)?```(?P<lang>[a-z]*)\n'
                    r'(?P<body>.*?)^```$', re.M | re.S)


@dataclass(frozen=True)
class Block:
    """One fenced block of the README: its language, text, line and marker (or '')."""

    lang: str
    body: str
    line: int
    marker: str

    def __str__(self) -> str:
        return f'README.md:{self.line} ({self.lang})'


def blocks(text: str) -> list[Block]:
    """The README's sh and python blocks, in order."""
    return [Block(m['lang'], m['body'], text[:m.start('body')].count('\n') + 1,
                  m['marker'] or '')
            for m in _BLOCK.finditer(text) if m['lang'] in ('sh', 'python')]


BLOCKS = blocks(README.read_text(encoding='utf-8'))


@pytest.fixture(scope='module')
def checkout(tmp_path_factory: pytest.TempPathFactory, package_copy) -> Path:
    """A copy of the checkout with this session's environment as its `.venv`."""
    root = package_copy(tmp_path_factory.mktemp('readme') / 'rw_ros')
    (root / '.venv').symlink_to(sys.prefix, target_is_directory=True)
    return root


def fresh_shell_env() -> dict[str, str]:
    """This process's environment as a new shell has it: no venv on PATH, none active."""
    venv_bin = str(Path(sys.prefix) / 'bin')
    env = {k: v for k, v in os.environ.items() if k not in ('VIRTUAL_ENV', 'PYTHONPATH')}
    env['PATH'] = os.pathsep.join(p for p in env.get('PATH', '').split(os.pathsep)
                                  if p and p != venv_bin)
    return env


def test_every_block_runs_or_says_why_not() -> None:
    """Each sh/python block runs here, or its marker gives the reason; the skipped are few."""
    assert BLOCKS, 'no sh or python blocks found in README.md'
    skipped = [b for b in BLOCKS if b.marker.startswith('skip')]
    for b in BLOCKS:
        assert b.marker in ('', WITH_WHEEL, THE_WHEEL) or re.fullmatch(r'skip \(.+\)',
                                                                      b.marker), \
            f'{b}: unknown marker {b.marker!r}'
    assert len(skipped) <= MAX_SKIPPED, [str(b) for b in skipped]
    assert sum(b.marker == WITH_WHEEL for b in BLOCKS) == 1
    assert sum(b.marker == THE_WHEEL for b in BLOCKS) == 1


def test_the_blocks_run_as_shown_in_order(checkout: Path) -> None:
    """Top to bottom in a fresh shell: every block that can run here exits 0."""
    env = fresh_shell_env()
    activated = False
    for b in BLOCKS:
        if b.marker:
            continue
        if b.lang == 'sh':
            prefix = 'source .venv/bin/activate\n' if activated else ''
            cmd = ['bash', '-euo', 'pipefail', '-c', prefix + b.body]
            activated = activated or 'source .venv/bin/activate' in b.body
        else:
            cmd = [str(checkout / '.venv' / 'bin' / 'python'), '-c', b.body]
        result = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True,
                                timeout=600)
        assert result.returncode == 0, (f'{b} failed ({result.returncode}):\n{b.body}\n'
                                        f'--- stdout\n{result.stdout}\n--- stderr\n'
                                        f'{result.stderr}')
        assert 'Traceback' not in result.stderr, f'{b}:\n{result.stderr}'


def test_the_rclpy_example_prints_the_speed_and_stops_cleanly_on_ctrl_c(
        checkout: Path, tmp_path: Path) -> None:
    """The README's wheel in /rw1 and its rclpy example: speed lines once a second, then both
    exit 0 on SIGINT (Ctrl-C), without a traceback."""
    (block,) = [b for b in BLOCKS if b.marker == WITH_WHEEL]
    (wheel_block,) = [b for b in BLOCKS if b.marker == THE_WHEEL]
    script = f'cd {checkout}\nsource .venv/bin/activate\nexec {wheel_block.body.strip()}'
    wheel = WheelProcess([], tmp_path / 'wheel.log', command=['bash', '-c', script],
                         env=fresh_shell_env(), ros=False)
    out_path = tmp_path / 'example.out'
    try:
        with open(out_path, 'w') as out:
            example = subprocess.Popen([sys.executable, '-c', block.body], cwd=checkout,
                                       env=fresh_shell_env(), stdout=out,
                                       stderr=subprocess.STDOUT)
        try:
            assert wait_for(lambda: out_path.read_text().count(' rad/s') >= 2, timeout=60.0), \
                out_path.read_text() + wheel.output()
            example.send_signal(signal.SIGINT)
            code = example.wait(timeout=30.0)
        finally:
            if example.poll() is None:
                example.kill()
                example.wait()
    finally:
        codes = stop_processes([wheel])
    assert codes[wheel] == 0, wheel.output()
    assert 'started in namespace /rw1' in wheel.output()
    text = out_path.read_text()
    assert code == 0, text
    assert 'Traceback' not in text, text
    lines = [x for x in text.splitlines() if x.strip()]
    assert lines and all(re.fullmatch(r'-?\d+\.\d{3} rad/s', x) for x in lines), lines
