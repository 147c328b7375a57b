"""Every executable stops when told, at any moment of its start (issue 18, point 1).

Real processes through their console scripts, signalled at random moments of their first
seconds, several times each: a node or the recorder told to stop exits 0 (the recorder's bag
opens), `rw-ros launch` exits 0 with every node stopped, an interrupted offline run (`loop`,
`simulate`, `demo`) exits 130; never a traceback.

Two ways of starting. *Held*, as rw-ros launch starts its processes (`stopping.hold_in_child`):
the stop signals are blocked from the exec on, so every moment counts, the interpreter's own
start-up included. *Plain*, as a terminal or launch_ros starts them: the signal comes once the
process has its handler (before that, the disposition it inherited decides: doc/interface.md).
Whatever moment the signal meets, the expected status is the same, so no outcome depends on
scheduling; the waits are bounds, not timings.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rw_ros.files.bags import open_bag
from rw_ros.nodes import stopping
from rw_ros.resources import config_path

BIN = Path(sys.executable).parent
START_S = 2.5
"""The signals fall at random moments in this many seconds from the exec."""
EXIT_WAIT_S = 120.0
"""Bound of the wait for the exit (generous: the machine is shared; not a timing)."""
SEED = random.randrange(1 << 30)


def _programs(tmp: Path) -> dict[str, tuple[list[str], int]]:
    """name -> (command line, the exit status a stop or an interruption gives)."""
    wheel, loop = str(config_path('wheel.yaml')), str(config_path('closed_loop.yaml'))
    ros = ['--ros-args', '--params-file', loop]
    return {
        'wheel_node': ([str(BIN / 'wheel_node'), '--ros-args', '--params-file', wheel,
                        '-r', '__ns:=/t_any'], 0),
        'spacecraft_node': ([str(BIN / 'spacecraft_node'), *ros], 0),
        'attitude_controller_node': ([str(BIN / 'attitude_controller_node'), *ros], 0),
        'record': ([str(BIN / 'rw-ros'), 'record', '--out', str(tmp / 'bag')], 0),
        'launch': ([str(BIN / 'rw-ros'), 'launch', loop], 0),
        'view': ([str(BIN / 'rw-ros'), 'view', '--port', '0'], 0),
        'loop': ([str(BIN / 'rw-ros'), 'loop', '--params-file', loop, '--duration', '3000',
                  '--out', str(tmp / 'loop.csv')], 130),
        'simulate': ([str(BIN / 'rw-ros'), 'simulate', '--params-file', wheel, '--duration',
                      '3000', '--torque', '0.01', '--out', str(tmp / 'sim')], 130),
        'demo': ([str(BIN / 'rw-ros'), 'demo', '--out-dir', str(tmp / 'demo')], 130),
    }


REPEAT = {'launch': 2, 'demo': 2}
"""Runs per program and way of starting (3 unless named: these start many processes)."""


def _catches(pid: int, sig: int) -> bool:
    try:
        status = Path(f'/proc/{pid}/status').read_text(encoding='ascii')
    except OSError:
        return False
    line = next(x for x in status.splitlines() if x.startswith('SigCgt:'))
    return bool(int(line.split()[1], 16) >> (sig - 1) & 1)


def _run_once(command: list[str], log: Path, held: bool, delay_s: float,
              sigs: tuple[int, ...]) -> tuple[int, str]:
    """Start, signal after delay_s (plain: after the handler is in place), wait; status, log."""
    with open(log, 'wb') as out:
        proc = subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT,
                                preexec_fn=stopping.hold_in_child if held else None,
                                start_new_session=True)
        try:
            if not held:
                deadline = time.monotonic() + EXIT_WAIT_S
                while not _catches(proc.pid, signal.SIGTERM) and proc.poll() is None:
                    assert time.monotonic() < deadline, 'the stop handler never came'
                    time.sleep(0.002)
            time.sleep(delay_s)
            assert proc.poll() is None, 'ended before it was signalled'
            for sig in sigs:
                proc.send_signal(sig)
                time.sleep(0.01)
            code = proc.wait(EXIT_WAIT_S)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    return code, log.read_text(encoding='utf-8', errors='replace')


@pytest.mark.parametrize('held', [True, False], ids=['held', 'plain'])
@pytest.mark.parametrize('name', list(_programs(Path())))
def test_a_signal_at_any_moment_of_the_start_stops_it_cleanly(
        tmp_path: Path, name: str, held: bool) -> None:
    rng = random.Random(f'{SEED}-{name}-{held}')
    for i in range(REPEAT.get(name, 3)):
        run = tmp_path / f'run{i}'
        run.mkdir()
        command, expected = _programs(run)[name]
        sigs = rng.choice([(signal.SIGINT,), (signal.SIGTERM,), (signal.SIGINT, signal.SIGINT),
                           (signal.SIGINT, signal.SIGTERM)])
        delay = rng.uniform(0.0, START_S if held else START_S / 2)
        code, out = _run_once(command, run / 'out.log', held, delay, sigs)
        what = (f'{name} ({"held" if held else "plain"}), seed {SEED}, run {i}: '
                f'{"+".join(signal.Signals(s).name for s in sigs)} at {delay:.3f} s\n{out}')
        assert code == expected, what
        assert 'Traceback' not in out, what
        if name == 'record':
            open_bag(run / 'bag')  # closed readable, however early it was stopped
        if name == 'launch':
            assert 'did not stop' not in out and 'exited with status' not in out, what


def test_a_signal_held_by_the_launcher_reaches_the_handler_even_if_ignored() -> None:
    """The mechanism under the held start: a SIGINT sent while blocked and ignored (as a
    script's `&` leaves it) stays pending and reaches the handler `install` puts in place."""
    code = ('import os, signal\n'
            'signal.signal(signal.SIGINT, signal.SIG_IGN)\n'
            'signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT,))\n'
            'os.kill(os.getpid(), signal.SIGINT)\n'
            'from rw_ros.nodes import stopping\n'
            'stopping.install()\n'
            'print(stopping.received())\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=EXIT_WAIT_S)
    assert out.returncode == 0 and out.stdout.strip() == '(2,)', out.stdout + out.stderr


def test_a_signal_during_an_import_interrupts_once_the_import_is_done(tmp_path: Path) -> None:
    """An offline run's interruption is put off while an import is under way (inside one it can
    be lost: importlib's lock callback reports it as "ignored" and the run goes on), then
    raised: the module imports whole, the KeyboardInterrupt comes after it, no traceback."""
    (tmp_path / 'slow_module.py').write_text(
        'import os, signal\n'
        'os.kill(os.getpid(), signal.SIGTERM)\n'
        'total = sum(range(2_000_000))  # the signal arrives while this body runs\n'
        'DONE = True\n', encoding='utf-8')
    code = ('import sys\n'
            'from rw_ros.nodes import stopping\n'
            'stopping.install()\n'
            'try:\n'
            '    stopping.interrupt_from_now()\n'
            '    import slow_module\n'
            '    while True:\n'
            '        pass\n'
            'except KeyboardInterrupt:\n'
            '    print(slow_module.DONE, stopping.received())\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=EXIT_WAIT_S, cwd=tmp_path)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.strip() == 'True (15,)' and not out.stderr, out.stdout + out.stderr
