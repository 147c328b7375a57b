"""The recorder's gap report against bags with holes cut in them, and a bag on a full disk."""

from __future__ import annotations

import os
import random
import resource
import signal
import subprocess
import sys
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64

from rw_ros.files import bags
from rw_ros.files.gaps import StampTally, tally_bag
from rw_ros.nodes.conversions import time_from_ns

T0_NS = 1_700_000_000_123_456_789
"""A wall-clock-like start, so that the bounds are checked with all their digits."""


def _vector(stamp_ns: int) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = time_from_ns(stamp_ns)
    return msg


def _grid(rate_hz: float, cycles: range) -> list[int]:
    return [T0_NS + round(k * 1e9 / rate_hz) for k in cycles]


def _write(path: Path, topics: dict[str, list[int]]) -> None:
    records = [(topic, stamp + 500_000, _vector(stamp))
               for topic, stamps in topics.items() for stamp in stamps]
    records.sort(key=lambda r: r[1])
    bags.write_messages(path, records)


def _seconds(t_ns: int) -> str:
    return f'{t_ns // 1_000_000_000}.{t_ns % 1_000_000_000:09d}'


def test_a_hole_cut_in_a_bag_is_named_with_its_bounds_and_count(tmp_path: Path) -> None:
    rate = 300.0  # a period of 3333333.3 ns: the stamps step by 3333333 and 3333334 ns
    stamps = _grid(rate, range(3000))
    holed = stamps[:1000] + stamps[1100:2500] + stamps[2501:]  # 100 cut, then 1
    _write(tmp_path / 'cut', {'/rw1/momentum': holed, '/rw1/reaction_torque': stamps})
    tallies, types = tally_bag(tmp_path / 'cut')
    assert types['/rw1/momentum'] == 'geometry_msgs/msg/Vector3Stamped'
    cut, whole = tallies['/rw1/momentum'], tallies['/rw1/reaction_torque']
    assert cut.count == 2899 and whole.count == 3000
    count, missing, named, off_grid = cut.gaps()
    assert (count, missing, off_grid) == (2, 101, 0)
    # the first and last stamp missing, to the grid's rounding (1 ns)
    expected = [(stamps[1000], stamps[1099], 100), (stamps[2500], stamps[2500], 1)]
    assert [g.missing for g in named] == [100, 1]
    for gap, (first, last, _) in zip(named, expected, strict=True):
        assert abs(gap.first_ns - first) <= 1 and abs(gap.last_ns - last) <= 1
    text = cut.summary()
    for gap in named:
        assert (f'{gap.missing} missing from {_seconds(gap.first_ns)} to '
                f'{_seconds(gap.last_ns)} s') in text
    assert '2899 messages' in text and '101 stamps missing' in text
    assert whole.gaps()[:2] == (0, 0) and whole.summary().endswith('no gap')


def test_what_cannot_be_proved_is_not_called_a_gap(tmp_path: Path) -> None:
    jitter = random.Random(1)  # a timer's wall-clock stamps: 100 Hz, give or take 1 ms
    irregular = [T0_NS + k * 10_000_000 + round(jitter.uniform(-1e6, 1e6)) for k in range(200)]
    nearly = [T0_NS + k * 10_000_000 + 500_000 * (k % 20 == 7) for k in range(200)]
    interleaved = sorted(_grid(100.0, range(100)) + _grid(30.0, range(30)))  # two publishers
    _write(tmp_path / 'odd', {'/wall': irregular, '/two': interleaved, '/few': [T0_NS],
                              '/nearly': nearly})
    bags.write_messages(tmp_path / 'cmd', [('/rw1/cmd/torque', T0_NS + k, Float64(data=1.0))
                                           for k in range(3)])
    tallies, _ = tally_bag(tmp_path / 'odd')
    for topic in ('/wall', '/two', '/few', '/nearly'):
        assert tallies[topic].gaps()[:2] == (0, 0), topic
        assert tallies[topic].summary().endswith('no gap provable'), topic
    commands, types = tally_bag(tmp_path / 'cmd')
    assert types['/rw1/cmd/torque'] == 'std_msgs/msg/Float64'
    assert commands['/rw1/cmd/torque'].summary() == '3 messages, no stamps: no gap provable'


def test_repeated_stamps_and_a_second_grid_after_a_jump() -> None:
    tally = StampTally()
    stamps = _grid(10.0, range(50))
    for s in [stamps[0], stamps[0], *stamps[1:20], *stamps[25:], stamps[-1] + 123_456_789,
              *(stamps[-1] + 123_456_789 + round(k * 1e8) for k in range(1, 30))]:
        tally.add(s)
    count, missing, named, off_grid = tally.gaps()
    assert (count, missing, off_grid) == (1, 5, 1)
    assert named[0].first_ns == stamps[20] and named[0].last_ns == stamps[24]
    assert '(1 repeating the stamp before)' in tally.summary()


def test_a_diagnostic_array_stamp_is_read_from_its_bytes(tmp_path: Path) -> None:
    msg = DiagnosticArray()
    msg.header.stamp = time_from_ns(T0_NS)
    bags.write_messages(tmp_path / 'd', [('/rw1/status', T0_NS, msg)])
    tallies, _ = tally_bag(tmp_path / 'd')
    assert tallies['/rw1/status'].last_ns == T0_NS


def _limited(limit_bytes: int):
    def preexec() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit_bytes, limit_bytes))
    return preexec


WRITE_UNTIL_FULL = '''
import sys
from rw_ros.files.bags import BagWriteError, BagWriter
from rw_ros.nodes.conversions import time_from_ns
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import serialize_message
msg = Vector3Stamped()
bag = BagWriter(sys.argv[1])
bag.open()
bag.add_topic('/v', 'geometry_msgs/msg/Vector3Stamped')
try:
    for k in range(10**7):
        msg.header.stamp = time_from_ns(1_000_000_000 + k * 1_000_000)
        bag.write('/v', 1_000_000_000 + k * 1_000_000, serialize_message(msg))
        if k % 1000 == 999:
            bag.flush()
except BagWriteError as exc:
    print(exc)
    sys.exit(1)
'''


def test_a_bag_writer_on_a_full_disk_closes_what_it_has_readable(tmp_path: Path) -> None:
    out = tmp_path / 'full'
    limit = 3 * 2**20 + 12345  # past a few chunks, inside the next one
    run = subprocess.run([sys.executable, '-c', WRITE_UNTIL_FULL, str(out)], text=True,
                         capture_output=True, preexec_fn=_limited(limit), timeout=300,
                         env=dict(os.environ))
    assert run.returncode == 1, run.stderr
    line = run.stdout.strip()
    assert '\n' not in line and str(out / 'full.mcap') in line and 'File too large' in line
    kept = int(line.split('the ')[-1].split()[0])
    assert os.path.getsize(out / 'full.mcap') <= limit
    bag = bags.open_bag(out)  # a footer: not refused as truncated
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, m in bag.messages['/v']]
    assert len(stamps) == kept == bag.metadata['message_count'] > 20000
    assert stamps == [1_000_000_000 + k * 1_000_000 for k in range(kept)]  # from the first on
    tallies, _ = tally_bag(out)
    assert tallies['/v'].summary().endswith('no gap')


def test_no_room_even_for_the_end_of_the_file_is_said_in_one_line(tmp_path: Path) -> None:
    out = tmp_path / 'tight'
    limit = 48  # the MCAP header fits, an end after it does not
    run = subprocess.run([sys.executable, '-c', WRITE_UNTIL_FULL, str(out)], text=True,
                         capture_output=True, preexec_fn=_limited(limit), timeout=300)
    assert run.returncode == 1, run.stderr
    assert run.stdout.strip() == (f'{out / "tight.mcap"}: File too large (EFBIG): closed with '
                                  'the 0 messages of its complete chunks')
    assert os.path.getsize(out / 'tight.mcap') <= limit


def _status(stamp_ns: int) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = time_from_ns(stamp_ns)
    return msg


def test_a_down_rated_topic_is_on_its_own_grid_not_gaps(tmp_path: Path) -> None:
    """A 1 kHz wheel on the HIL profile (config/wheel_hil_1khz.yaml): momentum in every cycle,
    status in every 100th, temperature in every 1000th, stamps on the one 1 kHz grid. Each topic
    is measured against its own period, so the sparse ones show no gap; a status lost is one
    stamp missing of its 100 ms grid."""
    grid = _grid(1000.0, range(5001))
    status = grid[::100]
    holed = status[:15] + status[16:]  # cycle 1500's status lost
    records = [('/rw1/momentum', s + 500_000, _vector(s)) for s in grid]
    records += [('/rw1/temperature', s + 500_000, _vector(s)) for s in grid[::1000]]
    records += [('/rw1/status', s + 500_000, _status(s)) for s in status]
    records += [('/rw2/status', s + 500_000, _status(s)) for s in holed]
    bags.write_messages(tmp_path / 'hil', sorted(records, key=lambda r: r[1]))
    tallies, _ = tally_bag(tmp_path / 'hil')
    for topic, period_ms in (('/rw1/momentum', 1.0), ('/rw1/status', 100.0),
                             ('/rw1/temperature', 1000.0)):
        tally = tallies[topic]
        assert tally.gaps()[:2] == (0, 0) and tally.summary().endswith('no gap'), topic
        assert f'stamps every {period_ms:g} ms' in tally.summary(), tally.summary()
    count, missing, named, off_grid = tallies['/rw2/status'].gaps()
    assert (count, missing, off_grid) == (1, 1, 0)
    assert abs(named[0].first_ns - grid[1500]) <= 1 and named[0].last_ns == named[0].first_ns
