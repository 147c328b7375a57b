"""A Foxglove WebSocket client for the tests of `rw-ros view` (the `websockets` package), the view
as a process, and the decoding of what it sends: ros2msg schemas and CDR with rosbags, the
transform tree's protobuf by hand (see `frame_transforms`).
"""

from __future__ import annotations

import contextlib
import json
import re
import socket
import struct
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
from node_helpers import WAIT_S, WheelProcess, wait_for
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from websockets.sync.client import connect

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01  # the protocol's binary opcode of a message


def start_view(tmp_path: Path, *args: str, name: str = 'view') -> tuple[WheelProcess, int]:
    """`rw-ros view --port 0 ARGS` as a process; (the process, the port it serves on)."""
    view = WheelProcess([], tmp_path / f'{name}.log', ros=False, command=[
        sys.executable, '-m', 'rw_ros.cli', 'view', '--port', '0', *args])
    found = wait_for(lambda: re.search(r'serving ws://127\.0\.0\.1:(\d+)', view.output()),
                     WAIT_S)
    assert found, view.output()
    return view, int(found.group(1))


class FoxgloveClient:
    """One client of the server: the channels it was advertised, the messages it received (a
    thread reads them as they come), and subscriptions by topic.

    `slow`: the socket's receive buffer is small and nothing is read after the advertisements
    (`read_now` reads what is there), so the server's sends to it block and its backlog fills.
    """

    def __init__(self, port: int, slow: bool = False) -> None:
        self._stack = contextlib.ExitStack()
        sock = None
        if slow:
            sock = socket.socket()
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
            sock.connect(('127.0.0.1', port))
        self.ws = self._stack.enter_context(connect(
            f'ws://127.0.0.1:{port}', sock=sock, subprotocols=[SUBPROTOCOL],
            ping_interval=None, max_queue=1 if slow else 100000, max_size=None))
        assert self.ws.subprotocol == SUBPROTOCOL
        self.server_info: dict[str, Any] = {}
        self.binary_opcodes: list[int] = []  # of every binary frame, in order
        self.channels: dict[int, dict[str, Any]] = {}
        self.messages: dict[int, list[bytes]] = {}  # subscription id -> payloads, in order
        self._subscribed: dict[int, int] = {}  # subscription id -> channel id
        self._lock = threading.Lock()
        self.closed = threading.Event()
        self._thread: threading.Thread | None = None
        if not slow:
            self._thread = threading.Thread(target=self._read, daemon=True)
            self._thread.start()

    def _read(self) -> None:
        try:
            for frame in self.ws:
                self._take(frame)
        except Exception:  # noqa: BLE001 - the connection's end, whatever ends it
            pass
        self.closed.set()

    def _take(self, frame: str | bytes) -> None:
        with self._lock:
            if isinstance(frame, bytes):
                self.binary_opcodes.append(frame[0])
                if frame[0] == MESSAGE_DATA:
                    (sub,) = struct.unpack_from('<I', frame, 1)  # then the log time, u64
                    self.messages.setdefault(sub, []).append(frame[13:])
                return
            msg = json.loads(frame)
            if msg['op'] == 'serverInfo':
                self.server_info = msg
            elif msg['op'] == 'advertise':
                self.channels.update({c['id']: c for c in msg['channels']})
            elif msg['op'] == 'unadvertise':
                for cid in msg['channelIds']:
                    self.channels.pop(cid, None)

    def read_now(self, quiet_s: float = 2.0) -> None:
        """(A slow client) read what arrives until nothing has for `quiet_s`."""
        while True:
            try:
                self._take(self.ws.recv(timeout=quiet_s))
            except TimeoutError:
                return

    def topics(self) -> dict[str, dict[str, Any]]:
        """Topic -> its advertised channel."""
        with self._lock:
            return {c['topic']: c for c in self.channels.values()}

    def subscribe(self, topics: list[str]) -> None:
        """Subscribe to these advertised topics."""
        by_topic = self.topics()
        subs = []
        for topic in topics:
            sid = len(self._subscribed) + 1
            self._subscribed[sid] = by_topic[topic]['id']
            subs.append({'id': sid, 'channelId': by_topic[topic]['id']})
        self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': subs}))

    def received(self, topic: str) -> list[bytes]:
        """The payloads received on `topic`, in order."""
        channel = self.topics()[topic]['id']
        with self._lock:
            return [p for sid, payloads in self.messages.items()
                    if self._subscribed.get(sid) == channel for p in payloads]

    def close(self) -> None:
        """Close the connection."""
        self._stack.close()
        if self._thread is not None:
            self._thread.join(10.0)


def store_of(channels: dict[str, dict[str, Any]]) -> Any:
    """A rosbags type store of every ros2msg schema advertised (each parsed from its text: a
    schema the parser refuses raises)."""
    store = get_typestore(Stores.EMPTY)
    for channel in channels.values():
        if channel['schemaEncoding'] == 'ros2msg':
            store.register(get_types_from_msg(channel['schema'], channel['schemaName']))
    return store


def plain(value: Any) -> Any:
    """A rosbags message as nested tuples (arrays as lists), for ==."""
    if hasattr(value, '__dataclass_fields__'):
        return tuple((k, plain(getattr(value, k))) for k in value.__dataclass_fields__
                     if k != '__msgtype__')
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def _fields(data: bytes) -> list[tuple[int, Any]]:
    """The (field number, value) pairs of one protobuf message: varints, 64-bit and
    length-delimited fields (the three kinds foxglove.FrameTransforms uses)."""
    out, i = [], 0
    while i < len(data):
        key, i = _varint(data, i)
        number, kind = key >> 3, key & 7
        if kind == 0:
            value, i = _varint(data, i)
        elif kind == 1:
            value, i = struct.unpack_from('<d', data, i)[0], i + 8
        elif kind == 2:
            n, i = _varint(data, i)
            value, i = data[i:i + n], i + n
        else:
            raise ValueError(f'wire type {kind}')
        out.append((number, value))
    return out


def _varint(data: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = data[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def frame_transforms(payload: bytes) -> list[dict[str, Any]]:
    """A foxglove.FrameTransforms (protobuf) as dicts: stamp_ns, parent, child, translation,
    rotation (x y z w). Decoded by hand: the protobuf package is no dependency of rw_ros, and
    the schema's five fields are all these tests read (numbers from foxglove's .proto)."""
    out = []
    for number, raw in _fields(payload):
        assert number == 1  # repeated FrameTransform transforms = 1
        f = dict(_fields(raw))
        stamp = dict(_fields(f.get(1, b'')))
        vec = {0: 0.0, **dict(_fields(f.get(4, b'')))}
        rot = dict(_fields(f.get(5, b'')))
        out.append({'stamp_ns': stamp.get(1, 0) * 1_000_000_000 + stamp.get(2, 0),
                    'parent': f.get(2, b'').decode(), 'child': f.get(3, b'').decode(),
                    'translation': tuple(vec.get(k, 0.0) for k in (1, 2, 3)),
                    'rotation': tuple(rot.get(k, 0.0) for k in (1, 2, 3, 4))})
    return out


PLAY, PAUSE = 0, 1  # the protocol's playback commands
PLAYBACK_STATE = 0x05  # the server's binary opcode of a Playback State


def playback_request(command: int, speed: float, seek_ns: int | None, request_id: str) -> bytes:
    """A client's Playback Control Request (binary opcode 3): command, speed, seek (if any)."""
    rid = request_id.encode()
    return (struct.pack('<BBfBQI', 3, command, speed, seek_ns is not None, seek_ns or 0,
                        len(rid)) + rid)
