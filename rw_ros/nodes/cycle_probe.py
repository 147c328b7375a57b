"""A probe of a telemetry loop's timing, for the benchmarks (issue 23, point 3).

Per published cycle four monotonic times (ns): when the cycle was due, when the loop woke to it,
when its physics was done, and when its last message had been handed to rclpy. From them
`benchmarks/_live.py` splits the arrival jitter a subscriber sees into the loop's wake-up
lateness (the OS timer and the GIL), its own work before the first publish, the publishing, and
what is left for the transport and the receiver. Off unless the environment variable
RW_ROS_CYCLE_PROBE names a file: then `wheel_node` on the wall clock keeps the rows in memory and
writes them there (numpy `.npy`, int64, shape (n, 4)) when it stops. The bare floor publisher of
the benchmarks writes the same rows, so the two loops are split alike.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

PROBE_ENV = 'RW_ROS_CYCLE_PROBE'
COLUMNS = ('due_ns', 'woke_ns', 'computed_ns', 'published_ns')
CAPACITY = 1 << 20
"""Rows kept at most (over 17 minutes at 1 kHz); later cycles are not recorded."""


class CycleProbe:
    """The rows of one loop, written to `path` by `save`."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._rows: list[tuple[int, int, int, int]] = []

    @classmethod
    def from_env(cls) -> CycleProbe | None:
        """The probe RW_ROS_CYCLE_PROBE asks for, or None (the normal case: no cost)."""
        path = os.environ.get(PROBE_ENV, '')
        return cls(Path(path)) if path else None

    def note(self, due_ns: int, woke_ns: int, computed_ns: int, published_ns: int) -> None:
        """Record one cycle's four monotonic times, ns."""
        if len(self._rows) < CAPACITY:
            self._rows.append((due_ns, woke_ns, computed_ns, published_ns))

    def save(self) -> None:
        """Write the rows (int64, shape (n, 4), columns COLUMNS) to the probe's file."""
        rows = np.array(self._rows, dtype=np.int64).reshape(-1, len(COLUMNS))
        with open(self.path, 'wb') as out:
            np.save(out, rows)


def load(path: Path) -> dict[str, np.ndarray]:
    """A probe file's columns by name (monotonic ns)."""
    rows = np.load(path).reshape(-1, len(COLUMNS))
    return {name: rows[:, i] for i, name in enumerate(COLUMNS)}
