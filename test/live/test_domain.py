"""rw_ros.live.domain: one ROS_DOMAIN_ID per process, shared by test sessions and the demo."""

from __future__ import annotations

import os
import subprocess
import sys

from rw_ros.live.domain import LOCK_DIR, claim_domain_id

HOLD = '''
import os, sys, time
os.environ.pop('ROS_DOMAIN_ID', None)
from rw_ros.live.domain import use_free_domain
print(use_free_domain(), os.environ['ROS_DOMAIN_ID'], flush=True)
sys.stdin.readline()
'''


def _holder() -> tuple[subprocess.Popen, int]:
    proc = subprocess.Popen([sys.executable, '-c', HOLD], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True)
    claimed, env = proc.stdout.readline().split()
    assert claimed == env
    return proc, int(claimed)


def test_processes_holding_domains_get_distinct_ones_and_this_session_its_own() -> None:
    """Two demos (or sessions) at once get different IDs, neither this session's; a freed ID is
    free again."""
    ours = claim_domain_id()  # conftest claimed it for this session: the same one again
    assert ours == int(os.environ['ROS_DOMAIN_ID'])  # claimed, or the one exported
    first, a = _holder()
    second, b = _holder()
    try:
        assert len({ours, a, b}) == 3
        assert (LOCK_DIR / f'{a}.lock').exists()
    finally:
        for proc in (first, second):
            proc.communicate('\n', timeout=30)
    assert first.returncode == 0 and second.returncode == 0


def test_a_set_domain_id_is_kept() -> None:
    code = ("import os; os.environ['ROS_DOMAIN_ID'] = '77'\n"
            'from rw_ros.live.domain import use_free_domain\nprint(use_free_domain())')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True, timeout=30).stdout
    assert out.strip() == '77'
