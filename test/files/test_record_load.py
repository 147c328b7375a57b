"""rw-ros record through real processes under a CPU hog and on a full disk: nothing lost, said.

`test_a_1khz_wheel_recorded_for_60_s_under_a_cpu_hog_loses_nothing` is the suite's one long
test (60 s of recording is what issue 18 asks for; about 100 s in all); the other takes
seconds.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml
from node_helpers import WAIT_S, WheelProcess, record_command, stamp_ns, wait_for, write_params

from rw_ros.files import bags

HOG = [sys.executable, '-c', 'while 1: pass']
RATE_HZ = 1000.0


@pytest.fixture
def hog() -> Iterator[list[subprocess.Popen]]:
    """A CPU hog of twice the cores (started by the test when it wants it), killed after."""
    procs: list[subprocess.Popen] = []
    yield procs
    for p in procs:
        p.kill()
    for p in procs:
        p.wait(10.0)


def _wheel(tmp_path: Path) -> WheelProcess:
    params = write_params(tmp_path, 'fast.yaml', {'model': 'ideal', 'publish_rate': RATE_HZ,
                                                  'physics_rate': RATE_HZ})
    return WheelProcess(['--params-file', str(params), '-r', '__ns:=/rw1'],
                        tmp_path / 'wheel.log')


def _subscribed(log: Path, topics: list[str]) -> bool:
    text = log.read_text(encoding='utf-8', errors='replace') if log.exists() else ''
    return all(f'+ {t} [' in text for t in topics)


def _grid_of(stamps: list[int]) -> list[int]:
    """The 1 kHz grid from the first stamp to the last."""
    return list(range(stamps[0], stamps[-1] + 1, round(1e9 / RATE_HZ)))


def _recorded_s(out: Path) -> float:
    """Receive-time span of what the recorder has flushed so far (its metadata.yaml), s."""
    try:
        meta = yaml.safe_load((out / 'metadata.yaml').read_text(encoding='utf-8'))
    except (OSError, yaml.YAMLError):
        return 0.0
    return (meta or {}).get('rosbag2_bagfile_information', {}).get(
        'duration', {}).get('nanoseconds', 0) * 1e-9


def test_a_1khz_wheel_recorded_for_60_s_under_a_cpu_hog_loses_nothing(
        tmp_path: Path, hog: list[subprocess.Popen]) -> None:
    """The suite's one long test: 60 s of recording (issue 18), about 75-150 s in all."""
    out = tmp_path / 'hogged'
    topics = ['/rw1/joint_states', '/rw1/momentum', '/rw1/status', '/diagnostics']
    with _wheel(tmp_path) as wheel:
        recorder = WheelProcess([], tmp_path / 'rec.log', command=record_command(out, *topics))
        try:
            assert wait_for(lambda: _subscribed(recorder.log_path, topics), 3 * WAIT_S), \
                recorder.output()
            hog.extend(subprocess.Popen(HOG) for _ in range(2 * (os.cpu_count() or 1)))
            # 60 s of recording as the bag itself says (flushed twice a second), plus a margin
            # for the wheel, which under the hog falls behind its own schedule and catches up
            assert wait_for(lambda: _recorded_s(out) >= 61.0, 61.0 + 6 * WAIT_S, 0.5), \
                recorder.output()
        finally:
            status = recorder.stop(signal.SIGINT, timeout=60.0)
            for p in hog:
                p.kill()
        assert status == 0, recorder.output()
        assert wheel.proc.poll() is None, wheel.output()
    bag = bags.open_bag(out)
    report = recorder.output()
    assert _recorded_s(out) >= 60.0
    for topic in topics[:3]:
        received = bag.messages[topic]
        stamps = [stamp_ns(m) for _, m in received]
        assert stamps == _grid_of(stamps), f'{topic}: a cycle missing, doubled or off the grid'
        # The wheel itself may fall behind its schedule under the hog (its stamps then cover
        # less than the 60 s; it publishes every cycle late rather than none: 25 s behind at a
        # load average of 24, 45 s behind at 25 under `make test-under-load` beside other
        # work): the recording's span is in receive times, a sixth of it cycles. The span is the
        # bag's, over its topics, as waited for above: under the hog one topic's subscription
        # can match a second after another's (discovery), which is no sample lost.
        assert len(stamps) >= 10 * RATE_HZ
        assert f'  {topic} [{bag.types[topic]}]: {len(stamps)} messages, stamps every 1 ms, ' \
               'no gap' in report
        lag_s = max(t - stamp_ns(m) for t, m in received) * 1e-9
        if lag_s > 2.0:  # it said so (the status is WARN from 1 s; the line every 10 s)
            assert 'rw-ros record: warning: ' in report, (topic, lag_s)
    assert 'DDS reported' not in report
    # the recorder's own status went out on /diagnostics (and into the bag): lag and queue
    own = [s for _, m in bag.messages['/diagnostics'] for s in m.status
           if s.name == '/rw_ros_record: recorder']
    assert len(own) >= 50
    values = [{kv.key: kv.value for kv in s.values} for s in own]
    assert {'lag_s', 'lag_topic', 'queue', 'queue_age_s', 'received', 'written'} <= set(values[0])
    assert {'take_lag_s', 'lost'} <= set(values[0])
    total = sum(len(v) for v in bag.messages.values())
    assert total >= max(int(v['written']) for v in values) > total / 2


def _file_limit(limit_bytes: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return preexec


def test_a_full_disk_ends_the_recorder_in_one_line_with_the_bag_readable(
        tmp_path: Path) -> None:
    out = tmp_path / 'full'
    limit = 2**20 + 4321  # two chunks of 512 KiB, and the next one cut short
    topics = ['/rw1/joint_states', '/rw1/momentum']
    with _wheel(tmp_path) as wheel:
        log = tmp_path / 'rec.log'
        with open(log, 'wb') as sink:
            recorder = subprocess.Popen(record_command(out, *topics), stdout=sink,
                                        stderr=subprocess.STDOUT,
                                        preexec_fn=_file_limit(limit))
            try:
                status = recorder.wait(timeout=120.0)
            finally:
                if recorder.poll() is None:
                    recorder.kill()
                    recorder.wait(10.0)
        text = log.read_text(encoding='utf-8', errors='replace')
        assert wheel.proc.poll() is None
    assert status == 1, text
    assert 'Traceback' not in text
    errors = [line for line in text.splitlines() if 'error' in line.lower()]
    assert len(errors) == 1, text
    assert errors[0].startswith(f'rw-ros record: error: {out / "full.mcap"}: File too large')
    kept = int(errors[0].split('closed with the ')[1].split()[0])
    assert os.path.getsize(out / 'full.mcap') <= limit
    bag = bags.open_bag(out)
    assert sum(len(v) for v in bag.messages.values()) == kept > 1000
    for topic in topics:
        stamps = [stamp_ns(m) for _, m in bag.messages[topic]]
        assert stamps == _grid_of(stamps), f'{topic}: what was kept has a hole'
