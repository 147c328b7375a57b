"""The write path of ``rw-ros record``: a thread that writes what the receive path queued.

The receive path (`rw_ros.files.record_node.Recorder`'s DDS callbacks) only appends ``(topic,
receive time ns, CDR bytes, monotonic s)`` to `Recording.queue`; this thread writes the queue to
the bag in batches, flushes it every FLUSH_PERIOD_S, and follows per topic the lag (receive time
minus the message's stamp) and the stamps (`rw_ros.files.gaps.StampTally`). A slow disk or a busy
CPU thus grows the queue, which `Recording.queue_age_s` and the recorder's status report, instead
of stalling the DDS readers until their history overflows. No ROS here: rosbags and the standard
library."""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path

from rosbags.interfaces import Qos

from rw_ros.files.bags import BagError, BagWriter, leading_stamp
from rw_ros.files.gaps import StampTally, cdr_stamp_ns, report_lines

FLUSH_PERIOD_S = 0.5
"""How often what is written is made SIGKILL-safe (`BagWriter.flush`)."""
WRITE_BATCH = 500
"""Messages written per hold of the bag's lock (the receive path adds topics under it)."""
WRITE_PERIOD_S = 0.02
"""How long the writer sleeps once it has emptied the queue. Waking per message instead would
hand the GIL between the two threads at every message; on a loaded machine a thread preempted
while it holds the GIL then delays the other's next receive by its time slice (tens of ms:
commands heard that late in test_bags_replay.py)."""
OTHER_CLOCK_S = 3600.0
"""A topic whose stamps are this far from the receive times is on another clock (no lag)."""


class Recording:
    """A bag being written from a queue by its own thread; ``start``, ``put``, ``finish``."""

    def __init__(self, out: str | Path, hurry: threading.Event | None = None) -> None:
        self.bag = BagWriter(out)
        self.hurry = hurry if hurry is not None else threading.Event()  # set: stop writing
        self.queue: deque[tuple[str, int, bytes, float]] = deque()
        self.tallies: dict[str, StampTally] = {}
        self.lost: dict[str, int] = {}  # samples DDS reported lost, per topic
        self.other_clock: set[str] = set()
        self.error: BagError | None = None
        self.unwritten = 0  # received, never written (closed at once on a second signal)
        self._stamped: set[str] = set()
        self._lag: dict[str, int] = {}  # the largest lag (ns) per topic since `take_lag`
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._finish = threading.Event()
        self._thread = threading.Thread(target=self._run, name='rw_ros_record_writer',
                                        daemon=True)

    @property
    def path(self) -> Path:
        """The bag directory."""
        return self.bag.path

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type name of what is recorded."""
        return self.bag.topics

    @property
    def message_count(self) -> int:
        """Messages written so far."""
        return self.bag.message_count

    def start(self) -> None:
        """Create the bag and start writing (BagError if it cannot be created)."""
        self.bag.open()
        self._thread.start()

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos],
                  msgdef: str | None) -> None:
        """Add a topic to the bag (BagError if its type cannot be recorded)."""
        with self._lock:
            self.bag.add_topic(topic, msgtype, offered_qos, msgdef)
            self.tallies.setdefault(topic, StampTally())
            if leading_stamp(self.bag.store, msgtype):
                self._stamped.add(topic)

    def put(self, topic: str, receive_ns: int, data: bytes) -> None:
        """Queue one message received (the receive path; the writer takes it within
        WRITE_PERIOD_S)."""
        self.queue.append((topic, receive_ns, data, time.monotonic()))

    def queue_age_s(self) -> float:
        """How long the oldest message queued has waited, s (0 with none)."""
        try:
            return max(0.0, time.monotonic() - self.queue[0][3])
        except IndexError:
            return 0.0

    def take_lag(self) -> tuple[float, str]:
        """The largest lag (receive time minus stamp, s) written since the last call, and the
        topic it was on (nan and '' without stamped messages)."""
        lag, self._lag = self._lag, {}
        if not lag:
            return math.nan, ''
        topic = max(lag, key=lag.__getitem__)
        return lag[topic] * 1e-9, topic

    def message_lost(self, topic: str, count: int) -> None:
        """DDS reported `count` more samples of `topic` lost."""
        self.lost[topic] = self.lost.get(topic, 0) + count

    def finish(self) -> None:
        """Write what is queued (all of it, unless `hurry` is set), close the bag, end the
        thread; raises the BagError that stopped the writing, if one did."""
        self._finish.set()
        self._wake.set()
        if self._thread.is_alive():
            self._thread.join()
        elif self.error is None:
            self.bag.close()  # never started
        if self.error is not None:
            raise self.error

    def report_lines(self) -> list[str]:
        """Per topic its count and the gaps its stamps prove; DDS's reported losses."""
        lines = report_lines(self.tallies, self.topics)
        lines += [f'  {t}: DDS reported {n} samples lost' for t, n in sorted(self.lost.items())]
        if self.unwritten:
            lines.append(f'  {self.unwritten} messages received were not written (stopped '
                         'by a second signal)')
        return lines

    # ------------------------------------------------------------------ the writer thread
    def _run(self) -> None:
        next_flush = time.monotonic() + FLUSH_PERIOD_S
        try:
            while not (self.hurry.is_set() or (self._finish.is_set() and not self.queue)):
                written = self._write_some()
                if time.monotonic() >= next_flush:
                    with self._lock:  # a topic added meanwhile writes its records to the file
                        self.bag.flush()
                    next_flush = time.monotonic() + FLUSH_PERIOD_S
                if written < WRITE_BATCH:
                    self._wake.wait(WRITE_PERIOD_S)
            self._finish.wait()
            self.unwritten = len(self.queue)
            self.queue.clear()
            with self._lock:
                self.bag.close()
        except BagError as exc:
            self.error = exc
            self._finish.wait()  # what the receive path still queues is not written
        except Exception as exc:  # noqa: BLE001 - a bug here must still end the recording
            self.error = BagError(f'{self.bag.file}: writing failed: {type(exc).__name__}: '
                                  f'{exc}')
            self._finish.wait()
            self.bag.close()

    def _write_some(self) -> int:
        """Write up to WRITE_BATCH queued messages; how many."""
        queue, tallies, stamped, lags = self.queue, self.tallies, self._stamped, self._lag
        n = 0
        with self._lock:
            while queue and n < WRITE_BATCH and not self.hurry.is_set():
                topic, receive_ns, data, _ = queue.popleft()
                self.bag.write(topic, receive_ns, data)
                n += 1
                stamp = cdr_stamp_ns(data) if topic in stamped else None
                tallies[topic].add(stamp)
                if stamp is None:
                    continue
                lag = receive_ns - stamp
                if abs(lag) > OTHER_CLOCK_S * 1e9:
                    self.other_clock.add(topic)
                elif lag > lags.get(topic, -(2**63)):
                    lags[topic] = lag
        return n
