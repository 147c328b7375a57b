"""Every file rw_ros is handed, on every entry point (the rw-ros verbs and the nodes), is refused
at once in one line naming it when it is not a regular file: a FIFO that no one writes would
otherwise hang the reader for ever (issue 19). Each case runs as a process with a timeout, so a
regression fails instead of hanging the suite.
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

from rw_ros.params.errors import ParamsFileError
from rw_ros.params.input_files import NOT_REGULAR, read_bytes, read_text

CONFIG = Path(__file__).resolve().parents[2] / 'config'
WHEEL = str(CONFIG / 'wheel.yaml')
LOOP = str(CONFIG / 'closed_loop.yaml')
RW_ROS = [sys.executable, '-m', 'rw_ros.cli']
TIMEOUT_S = 60.0
"""Generous: a refusal takes a process start (about a second); a hang never ends."""


def _bag_with(fifo_name: str) -> Callable[[Path], tuple[Path, Path]]:
    """A bag directory whose MCAP file is a FIFO: (the path given, the FIFO)."""
    def make(tmp: Path) -> tuple[Path, Path]:
        bag = tmp / 'bag'
        bag.mkdir()
        (bag / 'metadata.yaml').write_text('rosbag2_bagfile_information: {}\n', encoding='utf-8')
        os.mkfifo(bag / fifo_name)
        return bag, bag / fifo_name
    return make


def _fifo(name: str) -> Callable[[Path], tuple[Path, Path]]:
    def make(tmp: Path) -> tuple[Path, Path]:
        os.mkfifo(tmp / name)
        return tmp / name, tmp / name
    return make


def _kept_campaign(tmp: Path) -> tuple[Path, Path]:
    (tmp / 'camp').mkdir()
    os.mkfifo(tmp / 'camp' / 'campaign.yaml')
    return tmp / 'camp', tmp / 'camp' / 'campaign.yaml'


def _node(module: str, *args: str) -> list[str]:
    return [sys.executable, '-m', f'rw_ros.nodes.{module}', '--ros-args', *args]


# (what, how to make the FIFO: (argument, FIFO), the command line with {} for the argument)
CASES: dict[str, tuple[Callable[[Path], tuple[Path, Path]], list[str]]] = {
    'simulate --params-file': (_fifo('p.yaml'), [*RW_ROS, 'simulate', '--params-file', '{}',
                                                 '--idle', '--duration', '1', '--out', '-']),
    'simulate --profile': (_fifo('p.csv'), [*RW_ROS, 'simulate', '--params-file', WHEEL,
                                            '--profile', '{}', '--duration', '1', '--out', '-']),
    'simulate --scenario': (_fifo('s.yaml'), [*RW_ROS, 'simulate', '--params-file', WHEEL,
                                              '--idle', '--scenario', '{}', '--duration', '1',
                                              '--out', '-']),
    'simulate --replay': (_bag_with('bag_0.mcap'), [*RW_ROS, 'simulate', '--params-file', WHEEL,
                                                    '--replay', '{}', '--out', '-']),
    'loop --params-file': (_fifo('l.yaml'), [*RW_ROS, 'loop', '--params-file', '{}',
                                             '--duration', '1', '--out', '-']),
    'launch --params-file': (_fifo('l.yaml'), [*RW_ROS, 'launch', '--params-file', '{}',
                                               '--duration', '1']),
    'campaign FILE': (_fifo('c.yaml'), [*RW_ROS, 'campaign', '{}', '--out', 'unused']),
    'campaign rerun DIR': (_kept_campaign, [*RW_ROS, 'campaign', 'rerun', '{}', '0', '--out',
                                            'unused.csv']),
    'plot CSV': (_fifo('run.csv'), [*RW_ROS, 'plot', '{}', '--out', 'unused.png']),
    'plot BAG': (_bag_with('bag_0.mcap'), [*RW_ROS, 'plot', '{}', '--out', 'unused.png']),
    'record --repair': (_bag_with('bag_0.mcap'), [*RW_ROS, 'record', '--repair', '{}']),
    'wheel_node --params-file': (_fifo('w.yaml'), _node('wheel_node', '--params-file', '{}')),
    'wheel_node scenario_file': (_fifo('s.yaml'), _node('wheel_node', '-p',
                                                        'scenario_file:={}')),
    'spacecraft_node --params-file': (_fifo('s.yaml'), _node('spacecraft_node',
                                                             '--params-file', '{}')),
    'attitude_controller_node --params-file': (_fifo('a.yaml'),
                                               _node('attitude_controller_node',
                                                     '--params-file', '{}')),
}


@pytest.mark.parametrize('case', CASES)
def test_a_fifo_is_refused_at_once_in_one_line_naming_it(tmp_path: Path, case: str) -> None:
    make, command = CASES[case]
    given, fifo = make(tmp_path)
    argv = [a.replace('{}', str(given)) for a in command]
    try:
        run = subprocess.run(argv, capture_output=True, text=True, timeout=TIMEOUT_S,
                             cwd=tmp_path, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        pytest.fail(f'{case}: still waiting on the FIFO {fifo} after {TIMEOUT_S:g} s')
    lines = (run.stderr + run.stdout).strip().splitlines()
    assert run.returncode in (1, 2), (run.returncode, lines)
    assert len(lines) == 1, lines
    assert str(fifo) in lines[0] and 'not a regular file' in lines[0], lines[0]
    assert 'Traceback' not in run.stderr


# ------------------------------------------------------------------- the helper itself
def test_the_helper_refuses_a_fifo_a_directory_and_a_device(tmp_path: Path) -> None:
    os.mkfifo(tmp_path / 'fifo')
    for path in (tmp_path / 'fifo', tmp_path, Path('/dev/zero')):
        with pytest.raises(ParamsFileError, match='not a regular file') as err:
            read_text(path, 'scenario', ParamsFileError)
        assert str(err.value) == f'scenario {str(path)!r}: {NOT_REGULAR}'


def test_the_helper_reads_a_regular_file_and_bounds_it(tmp_path: Path) -> None:
    path = tmp_path / 'f.txt'
    path.write_bytes('caf\u00e9\n'.encode())
    assert read_text(path, 'CSV', ValueError) == 'caf\u00e9\n'
    assert read_bytes(path, 'CSV', ValueError, max_bytes=6) == 'caf\u00e9\n'.encode()
    with pytest.raises(ValueError, match='6 bytes or more, over the limit of 5 bytes'):
        read_bytes(path, 'CSV', ValueError, max_bytes=5)
    path.write_bytes(b'caf\xe9\n')
    with pytest.raises(ValueError, match=r'not UTF-8 text \(byte 0xe9 at offset 3\)'):
        read_text(path, 'CSV', ValueError)
    with pytest.raises(ValueError, match="cannot read CSV .*none.csv': No such file"):
        read_text(tmp_path / 'none.csv', 'CSV', ValueError)
