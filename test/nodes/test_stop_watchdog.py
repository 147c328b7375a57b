"""The stop watchdog (rw_ros.nodes.stopping): a teardown that hangs after a stop request still
ends the process, and says where it hung."""

from __future__ import annotations

import subprocess
import sys

HANGING_TEARDOWN = """
import threading, time
from rw_ros.nodes import stopping
stopping.install()
stopping.start_watchdog(limit_s=0.5)
stopping.request()                      # as SIGTERM would
lock = threading.Lock(); lock.acquire()
def teardown_that_hangs():
    lock.acquire()                      # never released
teardown_that_hangs()
"""


def test_a_hanging_teardown_is_ended_with_every_stack() -> None:
    proc = subprocess.run([sys.executable, '-c', HANGING_TEARDOWN], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert 'teardown took over 0.5 s after the stop request' in proc.stderr
    assert 'teardown_that_hangs' in proc.stderr  # the main thread's stack, where it hung
    assert 'stop_watchdog' in proc.stderr or 'watch' in proc.stderr


def test_no_stop_request_no_exit() -> None:
    """Without a stop request the watchdog never acts: the program ends on its own, with its
    own status."""
    code = ('from rw_ros.nodes import stopping\nimport time\nstopping.start_watchdog(limit_s=0.1)'
            '\ntime.sleep(1.0)\nraise SystemExit(3)\n')
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 3, proc.stderr
    assert 'teardown took' not in proc.stderr
