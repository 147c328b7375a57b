"""SLIP framing as NSP uses it (RFC 1055, PROTOCOL.md §1 and §11): FEND starts and ends a frame.

`encode` escapes a message (its CRC included) between two FENDs. `Decoder` takes the bytes of
a line as they come, in any pieces, and returns what each FEND closed: a frame's unescaped
bytes, or a `Discard` saying why it was dropped (a bad escape, or over-long). Two FENDs in a
row enclose an empty frame: ignored, not counted. Past MAX_FRAME unescaped bytes it stops
buffering and discards up to the next FEND.
"""

from __future__ import annotations

from dataclasses import dataclass

FEND = 0xC0
FESC = 0xDB
TFEND = 0xDC
TFESC = 0xDD

MAX_DATA = 260
"""The longest data field of a message, bytes."""
MAX_FRAME = 3 + MAX_DATA + 2
"""The longest unescaped message: dest, src, ctrl, data, two CRC bytes."""

ESCAPE = 'escape'
OVERLONG = 'overlong'


def encode(message: bytes) -> bytes:
    """The message (CRC included) escaped and enclosed in FENDs, as it goes on the line."""
    body = message.replace(b'\xdb', b'\xdb\xdd').replace(b'\xc0', b'\xdb\xdc')
    return b'\xc0' + body + b'\xc0'


@dataclass(frozen=True)
class Discard:
    """A frame dropped by the framing: why (ESCAPE or OVERLONG) and its bytes as received."""

    reason: str
    raw: bytes


class Decoder:
    """A streaming SLIP decoder: `feed` bytes, get back the frames and discards closed by FENDs."""

    def __init__(self, max_frame: int = MAX_FRAME) -> None:
        self._max = max_frame
        self._buf = bytearray()
        self._raw = bytearray()
        self._escaped = False
        self._error: str | None = None

    def feed(self, data: bytes) -> list[bytes | Discard]:
        """The frames (unescaped bytes) and discards that the FENDs in data close, in order."""
        out: list[bytes | Discard] = []
        for byte in data:
            if byte == FEND:
                closed = self._close()
                if closed is not None:
                    out.append(closed)
                continue
            self._raw.append(byte)
            if self._error is not None:
                continue  # resynchronise on the next FEND
            if self._escaped:
                self._escaped = False
                if byte not in (TFEND, TFESC):
                    self._error = ESCAPE
                    continue
                byte = FEND if byte == TFEND else FESC
            elif byte == FESC:
                self._escaped = True
                continue
            if len(self._buf) >= self._max:
                self._error = OVERLONG
                self._buf.clear()
                continue
            self._buf.append(byte)
        return out

    def _close(self) -> bytes | Discard | None:
        """What a FEND closes: None for an empty frame, else the frame or its discard."""
        raw, error = bytes(self._raw), self._error
        frame = bytes(self._buf)
        if self._escaped and error is None:
            error = ESCAPE  # FESC right before the FEND
        self._buf.clear()
        self._raw.clear()
        self._escaped = False
        self._error = None
        if not raw:
            return None
        return Discard(error, raw) if error is not None else frame

    @property
    def pending(self) -> int:
        """Bytes received since the last FEND (a frame not yet closed)."""
        return len(self._raw)
