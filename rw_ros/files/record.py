"""``rw-ros record``: a rosbag2 (MCAP) of ROS topics through rosbags, without the ros2 command.

Two paths (issue 18): `rw_ros.files.record_node.Recorder`, an rclpy node, receives: it subscribes
with
``raw=True`` (the serialized bytes are what a bag stores) to the topics given, or to every topic
the wheel, spacecraft and controller nodes publish or subscribe (commands included), found by
graph discovery twice a second so that nodes started later are recorded too, and its callbacks
only queue the bytes with their receive time. `rw_ros.files.record_writer.Recording` writes: a
thread that empties the queue into the bag, so a slow disk or a busy CPU grows the queue, which the
status reports, instead of overflowing the DDS readers. Each topic's offered QoS goes into
``metadata.yaml``; receive times come from the node's clock (``/clock`` with
``--use-sim-time``). At the end it prints per topic the count and the gaps its stamps prove.

The bag is flushed twice a second (`rw_ros.files.bags.BagWriter.flush`), so a recorder killed with
SIGKILL loses at most the last half second (plus what it had queued); ``rw-ros record --repair
DIR`` then makes the bag whole. SIGINT and SIGTERM close it normally. A full disk ends it with
one line naming the file and the error, the bag readable up to its last complete chunk, exit 1.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import IO

from rw_ros.files.bags import BagError, BagWriteError, repair_bag
from rw_ros.files.record_writer import Recording

DRAIN_LIMIT_S = 30.0
"""After a stop, how long the recorder goes on taking what DDS has already received."""

EXIT_USAGE = 2
EXIT_WRITE_FAILED = 1


class Status:
    """What the recorder has written: one line redrawn on a terminal, else a line every 5 s."""

    def __init__(self, stream: IO[str] | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._last = -1e9

    def line(self, text: str) -> None:
        """Print a line of its own (ending a redrawn status line first)."""
        self.stream.write(('\r\033[K' if self.tty else '') + text + '\n')
        self.stream.flush()

    def update(self, recording: Recording, final: bool = False) -> None:
        """Topics, messages, MB and queue so far."""
        now = time.monotonic()
        if not final and now - self._last < (0.5 if self.tty else 5.0):
            return
        self._last = now
        text = (f'recording {recording.path}: {len(recording.topics)} topics, '
                f'{recording.message_count} messages, '
                f'{recording.bag.bytes_written / 1e6:.1f} MB, {len(recording.queue)} queued')
        if self.tty and not final:
            self.stream.write('\r\033[K' + text)
            self.stream.flush()
        else:
            self.line(text)


def _error(message: object) -> int:
    print(f'rw-ros record: error: {message}', file=sys.stderr)
    return EXIT_USAGE


def record(out: str | Path, topics: Sequence[str] = (), all_topics: bool = False,
           use_sim_time: bool = False, duration_s: float | None = None,
           stop: threading.Event | None = None, status: Status | None = None) -> Recording:
    """Record until ``stop`` is set, SIGINT/SIGTERM, ``duration_s`` or a write the system
    refuses; return the closed recording (BagWriteError, the bag closed readable, on the last)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from rw_ros.files.record_node import Recorder
    from rw_ros.nodes import stopping

    stop = stop if stop is not None else threading.Event()
    status = status if status is not None else Status()
    hurry = threading.Event()  # a second signal: close now, without draining
    recording = Recording(out, hurry)
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)

    def on_signal(*_: object) -> None:
        (hurry if stop.is_set() else stop).set()

    previous = {s: signal.signal(s, on_signal)
                for s in (signal.SIGINT, signal.SIGTERM)
                if threading.current_thread() is threading.main_thread()}
    if stopping.requested():  # a signal while `rw-ros record` started (rw_ros.cli recorded it)
        stop.set()
    node = None
    try:
        recording.start()
        node = Recorder(recording, topics, all_topics, use_sim_time, status.line, context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        end = None if duration_s is None else time.monotonic() + duration_s
        while (not stop.is_set() and context.ok() and recording.error is None
               and (end is None or time.monotonic() < end)):
            executor.spin_once(timeout_sec=0.1)
            status.update(recording)
        if recording.error is None:
            _drain(executor, node, context, status, hurry)
    finally:
        if node is not None:
            node.destroy_node()
        context.try_shutdown()
        try:  # the handlers stay for the writing of the queue: a second signal cuts it short
            if len(recording.queue) > 10000 and not hurry.is_set():
                status.line(f'rw-ros record: stopping: writing the {len(recording.queue)} '
                            'messages queued (signal again to close now)')
            recording.finish()
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
    status.update(recording, final=True)
    return recording


def _drain(executor: object, node: object, context: object, status: Status,
           hurry: threading.Event) -> None:
    """Take what DDS has already received but the recorder has not yet taken (it fell behind).

    Ends at the first moments with nothing waiting (the recorder has caught up), on a second
    SIGINT/SIGTERM, or after DRAIN_LIMIT_S if it cannot catch up with a stream that goes on.
    """
    start = time.monotonic()
    idle = 0
    told = False
    while (context.ok() and not hurry.is_set() and time.monotonic() < start + DRAIN_LIMIT_S
           and idle < 3):
        before = node.received
        executor.spin_once(timeout_sec=0.0)
        idle = idle + 1 if node.received == before else 0
        if not told and time.monotonic() > start + 1.0:
            status.line('rw-ros record: stopping: taking the messages already received '
                        f'(at most {DRAIN_LIMIT_S:g} s; signal again to close now)')
            told = True


def main(args: argparse.Namespace) -> int:
    """``rw-ros record`` with parsed arguments; exit status."""
    if args.repair is not None:
        try:
            kept = repair_bag(args.repair)
        except BagError as exc:
            return _error(exc)
        print(f'repaired {args.repair}: {kept} messages')
        return 0
    if args.out is None:
        return _error('--out DIR is needed (or --repair DIR)')
    if Path(args.out).exists():
        return _error(f'{args.out!r} exists already; a bag is written into a new directory')
    if args.duration is not None and args.duration <= 0.0:
        return _error(f'--duration {args.duration!r}: expected a positive number of seconds')
    try:
        recording = record(args.out, args.topics, args.all, args.use_sim_time, args.duration)
    except BagWriteError as exc:
        print(f'rw-ros record: error: {exc}', file=sys.stderr)
        return EXIT_WRITE_FAILED
    except BagError as exc:
        return _error(exc)
    print(f'wrote {recording.path}: {len(recording.topics)} topics, '
          f'{recording.message_count} messages')
    print('\n'.join(recording.report_lines()))
    return 0
