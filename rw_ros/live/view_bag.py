"""`rw-ros view BAG`: a recorded bag served over the Foxglove WebSocket protocol, as a live run.

The bag's topics become the channels the live view would advertise (cdr, ros2msg, the same
schema text: `rw_ros.live.view.schema_text`), each message its stored CDR bytes with its
receive time as log time, and `/tf` is built from the bag's `pose` as the live view builds it
(`inertial` -> `body` only: a bag holds no wheel parameters). The server declares ranged
playback over the bag's time span: it starts paused at the first message; the client's play,
pause, seek and speed (Foxglove's player controls) are `BagPlayer.on_playback_control_request`;
a thread sends the messages paced at `speed` model seconds per wall second and the current time
with them, and says `Ended` at the last.
"""

from __future__ import annotations

import bisect
import heapq
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rw_ros.interface.closed_loop import TF_TOPIC
from rw_ros.live.view import BACKLOG, POSE_TYPE, schema_text, transforms_message

TIME_EVERY_NS = 50_000_000
"""The current time is broadcast at most this often (bag time), and at every pause or seek."""
WAIT_SLICE_S = 0.05
"""Longest sleep before looking again for a client's request."""


class BagPlayer:
    """The bag's messages in time order, played on a server as its clients ask."""

    def __init__(self, path: str | Path, host: str, port: int,
                 say: Callable[[str], None], backlog: int = BACKLOG) -> None:
        import foxglove
        from foxglove import Channel, Schema
        from foxglove.channels import FrameTransformsChannel
        from foxglove.websocket import Capability

        from rw_ros.files.bags import open_bag, typestore
        from rw_ros.live.view_frames import FrameTree

        bag = open_bag(path)
        self._store = typestore()
        self._fox = foxglove.Context()
        channels = {}
        for topic, type_name in sorted(bag.types.items()):
            try:
                text = schema_text(self._store, type_name)
            except (ValueError, KeyError, ImportError) as exc:
                say(f'rw-ros view: warning: not serving {topic} [{type_name}]: {exc}')
                continue
            channels[topic] = Channel(topic, schema=Schema(
                name=type_name, encoding='ros2msg', data=text.encode()),
                message_encoding='cdr', context=self._fox)
        self._pose_topics = {t for t, k in bag.types.items() if k == POSE_TYPE}
        merged = heapq.merge(*([(t, topic, raw) for t, raw in bag.messages.raw(topic)]
                               for topic in channels), key=lambda m: m[0])
        self.events = list(merged)
        self.times = [e[0] for e in self.events]
        self.start_ns = self.times[0] if self.times else 0
        self.end_ns = self.times[-1] if self.times else 0
        self._channels = channels
        self._tf = FrameTransformsChannel(TF_TOPIC, context=self._fox)
        self._tree = FrameTree()
        self._cond = threading.Condition()
        self._playing = False
        self._speed = 1.0
        self._index = 0  # the next event to send
        self._anchor: tuple[float, int] | None = None  # (wall s, bag ns) of the pace
        self._stop = False
        self.sent = 0
        self.server = foxglove.start_server(
            name=f'rw_ros bag {Path(path).name}', host=host, port=port, context=self._fox,
            server_listener=self, playback_time_range=(self.start_ns, self.end_ns),
            capabilities=[Capability.PlaybackControl, Capability.Time],
            message_backlog_size=backlog)
        self._thread = threading.Thread(target=self._play, name='bag_player', daemon=True)
        self._thread.start()

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return self.server.port

    # ------------------------------------------------------------------ the client's controls
    def on_playback_control_request(self, request: Any) -> Any:
        """Play or pause at the speed asked, after a seek if asked (SDK thread); the state."""
        from foxglove.websocket import PlaybackCommand, PlaybackState, PlaybackStatus

        with self._cond:
            did_seek = request.seek_time is not None
            if did_seek:
                self._index = bisect.bisect_left(self.times, int(request.seek_time))
            elif request.playback_command == PlaybackCommand.Play and \
                    self._index >= len(self.events):
                self._index = 0  # play after the end: from the start again
            if request.playback_speed > 0.0:
                self._speed = float(request.playback_speed)
            self._playing = request.playback_command == PlaybackCommand.Play
            self._anchor = None
            self._cond.notify_all()
            status = (PlaybackStatus.Ended if self._index >= len(self.events) else
                      PlaybackStatus.Playing if self._playing else PlaybackStatus.Paused)
            return PlaybackState(status=status, current_time=self._now_ns(),
                                 playback_speed=self._speed, did_seek=did_seek,
                                 request_id=request.request_id)

    def _now_ns(self) -> int:
        """Bag time of the position (the next message's, or the end)."""
        return self.times[self._index] if self._index < len(self.times) else self.end_ns

    # ------------------------------------------------------------------ the player's thread
    def _play(self) -> None:
        last_time = -TIME_EVERY_NS
        while True:
            with self._cond:
                while not self._stop and not (self._playing and self._index < len(self.events)):
                    self._cond.wait(WAIT_SLICE_S)
                if self._stop:
                    return
                t_ns, topic, raw = self.events[self._index]
                if self._anchor is None:
                    self._anchor = (time.monotonic(), t_ns)
                wall0, bag0 = self._anchor
                due = wall0 + (t_ns - bag0) * 1e-9 / self._speed - time.monotonic()
                if due > 0.0:  # not yet: wait (a request may change what is next)
                    self._cond.wait(min(due, WAIT_SLICE_S))
                    continue
                self._index += 1
                ended = self._index >= len(self.events)
            self._send(t_ns, topic, raw)
            if t_ns - last_time >= TIME_EVERY_NS or ended:
                self.server.broadcast_time(t_ns)
                last_time = t_ns
            if ended:
                self._ended()

    def _send(self, t_ns: int, topic: str, raw: bytes) -> None:
        self._channels[topic].log(raw, log_time=t_ns)
        self.sent += 1
        if topic in self._pose_topics and self._tf.has_sinks():
            msg = self._store.deserialize_cdr(raw, POSE_TYPE)
            self._tf.log(transforms_message(self._tree, msg), log_time=t_ns)

    def _ended(self) -> None:
        from foxglove.websocket import PlaybackState, PlaybackStatus

        with self._cond:
            self._playing = False
        self.server.broadcast_playback_state(PlaybackState(
            status=PlaybackStatus.Ended, current_time=self.end_ns, playback_speed=self._speed,
            did_seek=False, request_id=None))

    def close(self) -> None:
        """Stop playing and serving."""
        with self._cond:
            self._stop = True
            self._cond.notify_all()
        self._thread.join(5.0)
        self.server.stop()


def serve_bag(path: str | Path, host: str, port: int, backlog: int = BACKLOG,
              say: Callable[[str], None] | None = None,
              stop: threading.Event | None = None) -> int:
    """Serve a bag until SIGINT/SIGTERM (or `stop`); the exit status (1: not a bag, no port)."""
    import sys

    from rw_ros.files.bags import BagError
    from rw_ros.nodes import stopping

    say = say if say is not None else (lambda text: print(text, file=sys.stderr, flush=True))
    stop = stop if stop is not None else threading.Event()
    try:
        player = BagPlayer(path, host, port, say, backlog)
    except BagError as exc:
        say(f'rw-ros view: error: {exc}')
        return 1
    except RuntimeError as exc:
        say(f'rw-ros view: error: cannot serve on {host}:{port}: {exc}')
        return 1
    try:
        say(f'rw-ros view: serving ws://{host}:{player.port}: the bag {path} '
            f'({len(player.events)} messages, {(player.end_ns - player.start_ns) * 1e-9:.3f} s; '
            'paused at its start)')
        while not stop.is_set() and not stopping.requested():
            time.sleep(0.1)
        say(f'rw-ros view: stopped; {player.sent} messages sent')
        return 0
    finally:
        player.close()
