"""`make soak` (issue 12, part 7): the four-wheel loop at 100 Hz, one wheel at 1 kHz and
`rw-ros record` alongside for 30 minutes; RSS growth, missed cycles and messages lost.

- the loop: `rw-ros launch config/closed_loop.yaml`; the extra wheel: wheel_node `/soak` at 1 kHz
  (config/wheel.yaml); the recorder: `rw-ros record` of the five wheels' `joint_states` and the
  spacecraft's `imu`;
- a separate subscriber process receives the five `joint_states` (missed and late cycles);
- RSS of every process is read every 10 s; growth is the last reading less the one at the end of
  the first tenth of the run (start-up allocations settle first). Target below 5 MB each;
- messages lost: cycles missing between the first and the last message of each topic in the bag
  (stamps read straight from the CDR header); `/imu`, which follows the wheels rather than a
  fixed grid in real time, against the spacecraft's own count of its publications
  (`periods_published` in its `status`, recorded too). Target 0.

Writes a run with part 7's table to benchmarks/RESULTS.md (the earlier runs kept below), exit 0.

    python benchmarks/_soak.py [--minutes 30] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import signal
import struct
import sys
import tempfile
import time
import traceback
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import numpy as np  # noqa: E402
from _harness import (  # noqa: E402
    Part,
    Proc,
    Row,
    cycle_indices,
    load_average,
    machine_lines,
    render_results,
    rss_mb,
    stop_all,
    verdict,
    wait_until,
)
from _live import LOOP_YAML, START_S, Ctx, Subscriber, launch_cmd, launched, stats_of, wheel  # noqa: E402
from bench_system import INTRO, RESULTS  # noqa: E402

from rw_ros.live.domain import use_free_domain  # noqa: E402

TOPICS = {**{f'/rw{i}/joint_states': 100.0 for i in range(1, 5)},
          '/soak/joint_states': 1000.0}
SPACECRAFT_STATUS = '/spacecraft_node/status'
RECORDED = [*TOPICS, '/imu', SPACECRAFT_STATUS]


def bag_losses(bag: Path) -> dict[str, tuple[int, int]]:
    """Per recorded topic: (messages, messages missing between its first and last)."""
    from rosbags.rosbag2 import Reader

    from rw_ros.files.bags import typestore
    store = typestore()
    stamps: dict[str, list[int]] = {}
    published: list[tuple[int, int]] = []  # (stamp, the spacecraft's periods_published)
    with Reader(bag) as reader:
        for conn, _, raw in reader.messages():
            sec, nsec = struct.unpack_from('<iI', raw, 4)  # after the 4-byte CDR header
            stamp = sec * 1_000_000_000 + nsec
            if conn.topic == SPACECRAFT_STATUS:
                published += _periods_published(store.deserialize_cdr(raw, conn.msgtype), stamp)
            else:
                stamps.setdefault(conn.topic, []).append(stamp)
    out = {}
    for topic, values in stamps.items():
        if topic == '/imu':
            out[topic] = _imu_losses(values, published)
        elif topic in TOPICS:
            idx = np.unique(cycle_indices(np.array(values, np.int64), TOPICS[topic]))
            out[topic] = (len(values), int(idx[-1] - idx[0] + 1 - idx.size))
    return out


def _periods_published(msg: object, stamp: int) -> list[tuple[int, int]]:
    """[(stamp, periods_published)] of a spacecraft_node status array, else []."""
    from rw_ros.interface.telemetry import status_node
    for status in msg.status:  # type: ignore[attr-defined]
        if status_node(status.name).endswith('spacecraft_node'):
            for kv in status.values:
                if kv.key == 'periods_published':
                    return [(stamp, int(kv.value))]
    return []


def _imu_losses(imu_stamps: list[int], published: list[tuple[int, int]]) -> tuple[int, int]:
    """(imu messages, imu publications missing) between the first and last spacecraft status
    recorded: the rise of its count, less the distinct imu stamps the bag holds there."""
    if len(published) < 2:
        raise RuntimeError('the bag holds fewer than two spacecraft statuses')
    (t0, c0), (t1, c1) = min(published), max(published)
    held = {t for t in imu_stamps if t0 <= t <= t1}
    return len(imu_stamps), (c1 - c0 + 1) - len(held)


def soak(ctx: Ctx, minutes: float) -> Part:
    """Run the soak; its table."""
    seconds = 60.0 * minutes
    part = Part('7. Soak', f'{minutes:g} min: `rw-ros launch config/closed_loop.yaml` (100 Hz), '
                'wheel_node `/soak` at 1 kHz, `rw-ros record` of the five `joint_states`, '
                '`/imu` and `/spacecraft_node/status`, a separate subscriber of the five '
                '`joint_states`. RSS growth: last reading less the one after the first tenth '
                'of the run. Lost in the bag: cycles missing between the first and last '
                'stamp of a topic; for '
                '`/imu`, which in real time follows the wheels\' stamps rather than a grid, '
                'the rise of the spacecraft\'s `periods_published` over the statuses recorded '
                'less the distinct imu stamps there.')
    bag = ctx.tmp / 'bag'
    loop = Proc(launch_cmd(LOOP_YAML), ctx.name('launch.log'))
    fast = wheel(ctx, '/soak', 1000.0)
    rec = Proc([sys.executable, '-m', 'rw_ros.cli', 'record', '--out', str(bag), *RECORDED],
               ctx.name('record.log'))
    sub = Subscriber(ctx, list(TOPICS))
    try:
        roles = wait_until(lambda: launched(loop, 6), START_S, 0.25)
        if roles is None:
            raise RuntimeError(f'rw-ros launch did not start its nodes: {loop.tail()}')
        sub.wait_all()
        # Not the subscriber's: it keeps every arrival in memory by design.
        pids = {**dict(sorted(roles.items())), '/soak wheel_node (1 kHz)': fast.pid,
                'rw-ros record': rec.pid}
        t_a, t_end = time.monotonic_ns(), time.monotonic() + seconds
        rss: dict[str, list[float]] = {name: [] for name in pids}
        while time.monotonic() < t_end:
            for name, pid in pids.items():
                rss[name].append(rss_mb(pid))
            time.sleep(min(10.0, max(0.0, t_end - time.monotonic())))
        t_b = time.monotonic_ns()
        for name, pid in pids.items():
            rss[name].append(rss_mb(pid))
        got = stats_of([sub], t_a, t_b, TOPICS)
    finally:
        rec.stop(signal.SIGINT, timeout=30.0)
        for p in (sub.proc, fast, loop):
            p.stop()
    for name, values in rss.items():
        first = values[max(1, len(values) // 10)] if len(values) > 1 else values[0]
        growth = values[-1] - first
        part.rows.append(Row(f'RSS growth: {name}', target='below 5 MB',
                             figure=f'{growth:+.1f} MB ({first:.0f} → {values[-1]:.0f} MB)',
                             verdict=verdict(growth < 5.0)))
    in_bag = bag_losses(bag)
    for topic, s in got.items():
        whole = (s.lost and topic in in_bag and in_bag[topic][1] == 0)
        part.rows.append(Row(f'missed cycles: {topic}', target='0',
                             figure=f'{s.lost} lost, {s.doubled} doubled of {s.expected}',
                             verdict=verdict(s.lost + s.doubled == 0),
                             note=f'{s.late} more than a period late; jitter p99 '
                             f'{s.jitter_p99_ms:.2f} ms, max {s.jitter_max_ms:.1f} ms'
                             + ('; the bag, written by another process, holds every cycle: '
                                'the measuring subscriber lost these' if whole else '')))
    for topic, (n, lost) in sorted(in_bag.items()):
        part.rows.append(Row(f'messages lost in the bag: {topic}', target='0',
                             figure=f'{lost} of {n + lost}', verdict=verdict(lost == 0),
                             note='against periods_published' if topic == '/imu' else ''))
    return part


def main() -> int:
    """Run the soak and write RESULTS.md; 0 even when it fails (the table says so)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--minutes', type=float, default=30.0, help='length of the soak')
    parser.add_argument('--out', type=Path, default=RESULTS, help='results file')
    args = parser.parse_args()
    if 'ROS_DOMAIN_ID' not in os.environ and use_free_domain() is None:
        print('soak: every ROS domain ID is held by another rw_ros process', file=sys.stderr)
        return 0
    ctx = Ctx(tmp=Path(tempfile.mkdtemp(prefix='rw_ros_soak_')))
    started, load_start = datetime.now(timezone.utc), load_average()
    try:
        part = soak(ctx, args.minutes)
    except Exception as exc:  # noqa: BLE001 - reported in the table
        traceback.print_exc()
        part = Part('7. Soak: failed', 'The soak did not complete.',
                    [Row('soak', verdict=f'failed: {type(exc).__name__}: {exc}')])
    finally:
        stop_all()
    title = f'Soak run of {started:%Y-%m-%d %H:%M} UTC ({args.minutes:g} min)'
    old = args.out.read_text(encoding='utf-8') if args.out.exists() else ''
    args.out.write_text(render_results(title, INTRO, machine_lines(load_start, load_average()),
                                       [part], old), encoding='utf-8')
    print(f'soak: wrote {args.out}; the bag and the logs are in {ctx.tmp}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
