"""A small NSP client (the on-board computer's side), for `rw-ros nsp` and scripts.

`Client(path)` opens the line with pyserial (a pty's link or a serial device) and sends one
request at a time: `exchange` frames it, waits for the reply addressed back to it and returns
the decoded message, or raises `NspError` on a NACK or when none comes in time.
"""

from __future__ import annotations

import time

from rw_ros.nsp.message import OBC_ADDRESS, Message, parse, request
from rw_ros.nsp.slip import Decoder, Discard, encode


class NspError(RuntimeError):
    """A request that got a NACK or no reply."""


class Client:
    """One NSP line to one wheel address, from the on-board computer's address."""

    def __init__(self, path: str, address: int = 1, baud: int = 460800,
                 timeout_s: float = 1.0, src: int = OBC_ADDRESS) -> None:
        import serial  # pyserial

        self._port = serial.Serial(path, baud, timeout=0.01)
        self.address = address
        self.src = src
        self.timeout_s = timeout_s
        self._decoder = Decoder()

    def close(self) -> None:
        """Close the port."""
        self._port.close()

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send(self, code: int, data: bytes = b'', poll: bool = True) -> None:
        """Send one request without waiting."""
        self.write(encode(request(self.address, self.src, code, data, poll).to_bytes()))

    def write(self, raw: bytes) -> None:
        """Put raw bytes on the line (malformed frames, for tests)."""
        self._port.write(raw)
        self._port.flush()

    def reply(self, timeout_s: float | None = None) -> Message | None:
        """The next valid message addressed to this client, or None within the timeout."""
        deadline = time.monotonic() + (self.timeout_s if timeout_s is None else timeout_s)
        while time.monotonic() < deadline:
            for frame in self._decoder.feed(self._port.read(max(1, self._port.in_waiting))):
                if isinstance(frame, Discard):
                    continue
                msg = parse(frame, (self.src,))
                if isinstance(msg, Message):
                    return msg
        return None

    def exchange(self, code: int, data: bytes = b'') -> Message:
        """Send a polled request and return its ACK; NspError on a NACK or no reply."""
        self.send(code, data)
        msg = self.reply()
        if msg is None:
            raise NspError(f'no reply from 0x{self.address:02X} within {self.timeout_s:g} s')
        if msg.code != code:
            raise NspError(f'reply of command 0x{msg.code:02X} to request 0x{code:02X}')
        if not msg.ack:
            raise NspError(f'NACK from 0x{self.address:02X} to command 0x{code:02X}')
        return msg
