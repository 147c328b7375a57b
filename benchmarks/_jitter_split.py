"""Where a telemetry loop's arrival jitter comes from: its cycles' own times (issue 23.3).

`wheel_node` and the bare floor publisher, run with RW_ROS_CYCLE_PROBE, write per cycle when it
was due, when the loop woke to it, when its work before the first publish was done and when its
last message was handed to rclpy (`rw_ros.nodes.cycle_probe`). Part 1 of `make bench` puts the
split beside the arrival jitter its subscriber measured: wake-up lateness (the OS timer, the GIL
held by another thread), the loop's work before its first publish (the physics cycle), the
publishing itself, and the jitter of the publish instants, which is what the loop hands to the
transport; the arrival jitter's excess over it is the transport's and the receiver's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from _harness import percentile

from rw_ros.nodes.cycle_probe import load


@dataclass(frozen=True)
class JitterSplit:
    """One loop's timing over a window, ms."""

    cycles: int
    wake_late_p50_ms: float   # woke - due
    wake_late_p99_ms: float
    work_p99_ms: float        # computed - woke: the physics cycle before the first publish
    publish_p99_ms: float     # published - computed: building and handing over the messages
    sent_jitter_p99_ms: float  # |interval of the publish instants - period|


def split(path: Path, t_a: int, t_b: int, rate_hz: float) -> JitterSplit:
    """The split of the probe file's cycles due between t_a and t_b (monotonic ns)."""
    c = load(path)
    keep = (c['due_ns'] >= t_a) & (c['due_ns'] <= t_b)
    due, woke, computed, published = (c[k][keep] for k in
                                      ('due_ns', 'woke_ns', 'computed_ns', 'published_ns'))
    ms = 1e-6
    sent = np.abs(np.diff(published) - 1e9 / rate_hz) * ms
    return JitterSplit(cycles=int(due.size),
                       wake_late_p50_ms=percentile((woke - due) * ms, 50),
                       wake_late_p99_ms=percentile((woke - due) * ms, 99),
                       work_p99_ms=percentile((computed - woke) * ms, 99),
                       publish_p99_ms=percentile((published - computed) * ms, 99),
                       sent_jitter_p99_ms=percentile(sent, 99))


def text(s: JitterSplit) -> str:
    """The split as a table cell."""
    return (f'wake-up late {s.wake_late_p50_ms:.3f} / {s.wake_late_p99_ms:.3f} ms, work '
            f'{s.work_p99_ms:.3f} ms, publishing {s.publish_p99_ms:.3f} ms, sent jitter '
            f'{s.sent_jitter_p99_ms:.3f} ms')
