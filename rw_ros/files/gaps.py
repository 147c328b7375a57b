"""Gaps a recording can prove: stamps missing from a topic's fixed-rate grid.

A wheel (and the spacecraft, the controller) stamps cycle k at ``t_start + round(k·1e9/rate)``,
so consecutive stamps of a topic differ by one period (±1 ns of rounding) and a difference of
m periods means m − 1 stamps are missing. `StampTally` follows one topic's stamps as they are
written, in constant memory (a soak records millions of messages): it counts the differences
(at most MAX_STEPS distinct values; more and the topic is not on a grid) and keeps the bounds of
the first MAX_NAMED large ones. Its `summary` names every gap with its first and last missing
stamp and their count, or says why none can be proved (no stamps, too few, stamps out of order,
no dominant period). `tally_bag` reads a bag's stamps the same way (`rw-ros record` prints it
at the end of a recording). Pure Python: no ROS.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

MAX_STEPS = 64
"""Distinct stamp differences a topic may show and still be taken as on a fixed-rate grid."""
MAX_OFF_GRID = 0.01
"""Share of the steps that may be off the grid (a clock jump, a restart) on a grid topic."""
MAX_NAMED = 1000
"""Gaps whose bounds are kept per topic (all are counted)."""
GRID_TOLERANCE_NS = 2
"""How far a difference may be from a whole number of periods (the grid rounds to 1 ns)."""


def cdr_stamp_ns(data: bytes | memoryview) -> int | None:
    """The builtin_interfaces/Time at the start of a CDR message (a Header's stamp), ns."""
    if len(data) < 12 or data[0] != 0:
        return None
    sec, nsec = struct.unpack_from('<iI' if data[1] & 1 else '>iI', data, 4)
    return sec * 1_000_000_000 + nsec


@dataclass(frozen=True)
class Gap:
    """Stamps missing between two consecutive recorded ones: first and last missing (ns)."""

    first_ns: int
    last_ns: int
    missing: int


@dataclass
class StampTally:
    """One topic's messages and stamps as they come, for the count and the provable gaps."""

    count: int = 0
    stamped: int = 0
    repeated: int = 0
    backwards: int = 0
    last_ns: int | None = None
    steps: Counter[int] = field(default_factory=Counter)
    too_many_steps: bool = False
    _smallest: int = 0
    _large: list[tuple[int, int]] = field(default_factory=list)

    def add(self, stamp_ns: int | None) -> None:
        """One more message, with its stamp (ns) or None for a message without one."""
        self.count += 1
        if stamp_ns is None:
            return
        self.stamped += 1
        last, self.last_ns = self.last_ns, stamp_ns
        if last is None:
            return
        step = stamp_ns - last
        if step == 0:
            self.repeated += 1
        elif step < 0:
            self.backwards += 1
        elif not self.too_many_steps:
            self._add_step(last, step)

    def _add_step(self, last: int, step: int) -> None:
        if step not in self.steps and len(self.steps) >= MAX_STEPS:
            self.too_many_steps = True
            self.steps.clear()
            self._large.clear()
            return
        self.steps[step] += 1
        if not self._smallest or step < self._smallest:
            self._smallest = step
        if step * 2 > self._smallest * 3 and len(self._large) < MAX_NAMED:
            self._large.append((last, last + step))

    def period_ns(self) -> float | None:
        """The grid's period (ns), or None when the stamps are not provably on one."""
        if self.backwards or self.too_many_steps or not self.steps:
            return None
        mode = self.steps.most_common(1)[0][0]
        near = {s: n for s, n in self.steps.items() if abs(s - mode) <= 1}
        regular = sum(near.values())
        total = sum(self.steps.values())
        if regular < 2 or 2 * regular < total:
            return None
        period = sum(s * n for s, n in near.items()) / regular
        off_grid = sum(n for s, n in self.steps.items() if self._periods(s, period) is None)
        return None if off_grid > max(1, int(total * MAX_OFF_GRID)) else period

    def _periods(self, step: int, period: float) -> int | None:
        """The whole number of periods a step is, or None if it is off the grid."""
        m = round(step / period)
        ok = m >= 1 and abs(step - m * period) <= GRID_TOLERANCE_NS + m * period * 1e-9
        return m if ok else None

    def gaps(self) -> tuple[int, int, list[Gap], int]:
        """(gaps, stamps missing, the gaps named (at most MAX_NAMED), steps off the grid)."""
        period = self.period_ns()
        if period is None:
            return 0, 0, [], 0
        count = missing = off_grid = 0
        for step, n in self.steps.items():
            m = self._periods(step, period)
            if m is None:
                off_grid += n
            elif m >= 2:
                count += n
                missing += (m - 1) * n
        named = []
        for before, after in self._large:
            m = self._periods(after - before, period)
            if m is not None and m >= 2:
                named.append(Gap(before + round(period), after - round(period), m - 1))
        return count, missing, named, off_grid

    def summary(self) -> str:
        """The count and the gaps (or why none can be proved), one line and one per gap."""
        text = f'{self.count} messages'
        if self.repeated:
            text += f' ({self.repeated} repeating the stamp before)'
        if not self.stamped:
            return text + ', no stamps: no gap provable'
        period = self.period_ns()
        if period is None:
            return text + f', {self._why_no_grid()}: no gap provable'
        count, missing, named, off_grid = self.gaps()
        text += f', stamps every {period * 1e-6:.6g} ms'
        if off_grid:
            text += f', {off_grid} steps off the grid (not counted)'
        if not missing:
            return text + ', no gap'
        lines = [text + f', {count} gaps, {missing} stamps missing:']
        lines += [f'    {g.missing} missing from {_s(g.first_ns)} to {_s(g.last_ns)} s'
                  for g in named]
        unnamed = missing - sum(g.missing for g in named)
        if unnamed:
            lines.append(f'    {unnamed} more missing in {count - len(named)} gaps not listed')
        return '\n'.join(lines)

    def _why_no_grid(self) -> str:
        if self.backwards:
            return f'{self.backwards} stamps older than the one before'
        if self.too_many_steps or self.steps:
            return 'stamps not on a fixed-rate grid'
        return 'too few stamps'


def _s(t_ns: int) -> str:
    """Stamp ns as seconds with all nine decimals."""
    sec, nsec = divmod(t_ns, 1_000_000_000)
    return f'{sec}.{nsec:09d}'


def report_lines(tallies: dict[str, StampTally], types: dict[str, str]) -> list[str]:
    """Per topic (sorted) its type, count and provable gaps, as `rw-ros record` prints them."""
    return [f'  {topic} [{types.get(topic, "?")}]: {tallies[topic].summary()}'
            for topic in sorted(tallies)]


def tally_messages(records: Iterable[tuple[str, bytes | memoryview]],
                   stamped: set[str]) -> dict[str, StampTally]:
    """A tally per topic of (topic, CDR bytes) records; stamps read of the `stamped` topics."""
    tallies: dict[str, StampTally] = {}
    for topic, data in records:
        tally = tallies.get(topic)
        if tally is None:
            tally = tallies[topic] = StampTally()
        tally.add(cdr_stamp_ns(data) if topic in stamped else None)
    return tallies


def tally_bag(path: str | Path) -> tuple[dict[str, StampTally], dict[str, str]]:
    """(tally per topic, topic -> type) of a bag, its messages in the order they were written."""
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    from rw_ros.files.bags import BagError, leading_stamp, open_bag, typestore

    open_bag(path, topics=())  # its one-line errors (not a bag, truncated) before reading
    store = typestore()
    try:
        with Reader(Path(path)) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            stamped = {t for t, k in types.items() if leading_stamp(store, k)}
            tallies = tally_messages(((c.topic, raw) for c, _, raw in reader.messages()),
                                     stamped)
    except (ReaderError, KeyError, ValueError, struct.error, OSError) as exc:
        raise BagError(f'{str(path)!r}: cannot read the bag: {exc}') from None
    return {t: tallies.get(t, StampTally()) for t in types}, types
