"""The line a flight driver talks NSP over: a pseudo-terminal pair, or a real serial port.

`open_line(path, baud)` opens a serial device when `path` is one (pyserial); when nothing is
at `path` it opens a pseudo-terminal pair in raw mode, keeps its own slave open (so the driver
may close and reopen the port: without it, reading the master fails with EIO), and links the
slave to `path`, which `close` removes. `LinkThread` reads the line on its own thread (select
with a timeout: never the executor or the physics thread), hands the bytes to a `Device` and
writes each reply once the wire time of request and reply at `baud` plus the turnaround has
passed since the request came in (a pty moves bytes at once whatever its baud: PROTOCOL.md §12).
"""

from __future__ import annotations

import contextlib
import os
import select
import stat
import threading
import time
import tty
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rw_ros.nsp.device import Device

BITS_PER_BYTE = 10
"""8-N-1: a start bit, eight data bits, a stop bit."""
PTY_SLAVE_MAJORS = range(136, 144)
"""Linux's device numbers of Unix98 pty slaves (/dev/pts/*): a wheel never opens one as its
serial device, it would be another wheel's line (or a terminal)."""
POLL_S = 0.1
"""Longest wait of the reader for bytes: how soon it notices a stop."""


def wire_time_s(n_bytes: int, baud: float) -> float:
    """How long n_bytes take on the line at baud (8-N-1), s."""
    return n_bytes * BITS_PER_BYTE / baud


class Line:
    """An open line: a file descriptor to read and write, and what to undo at close."""

    def __init__(self, fd: int, kind: str, path: str, keep: Any = None,
                 link: Path | None = None) -> None:
        self.fd = fd
        self.kind = kind  # 'pty' or 'serial'
        self.path = path
        self._keep = keep  # the pty's slave fd, or the pyserial object
        self._link = link

    @property
    def device_name(self) -> str:
        """The pts device the path links to, or the serial device itself."""
        return os.ttyname(self._keep) if self.kind == 'pty' else self.path

    def close(self) -> None:
        """Close the line; remove the link to a pty's slave."""
        if self._link is not None:
            with contextlib.suppress(FileNotFoundError):
                self._link.unlink()
            self._link = None
        if self.kind == 'pty':
            for fd in (self.fd, self._keep):
                with contextlib.suppress(OSError):
                    os.close(fd)
        else:
            self._keep.close()


def open_line(path: str, baud: int) -> Line:
    """Open the serial device at path, or a raw pty pair whose slave path links to (see above)."""
    p = Path(path)
    if p.exists():
        st = p.stat()
        if not stat.S_ISCHR(st.st_mode):
            raise OSError(f'nsp.device {path!r} exists and is not a serial device')
        if os.major(st.st_rdev) in PTY_SLAVE_MAJORS:
            raise OSError(f'nsp.device {path!r} is a pseudo-terminal another process holds (a '
                          'second wheel on the same path?): give each wheel its own path')
        import serial  # pyserial: only for a real device

        port = serial.Serial(path, baud, timeout=0)
        return Line(port.fileno(), 'serial', path, keep=port)
    if p.is_symlink():  # a dangling link, left by a wheel that was killed: taken over
        p.unlink()
    master, slave = os.openpty()
    tty.setraw(slave)  # at once: a fresh pty echoes and turns LF into CR LF
    os.set_blocking(master, False)
    try:
        os.symlink(os.ttyname(slave), p)
    except OSError:
        os.close(master)
        os.close(slave)
        raise
    return Line(master, 'pty', path, keep=slave, link=p)


class LinkThread:
    """Reads a line on its own thread, feeds a Device, writes its replies paced to the wire."""

    def __init__(self, line: Line, device: Device, baud: float, turnaround_s: float,
                 record: Callable[[str, bytes], None] | None = None) -> None:
        self._line = line
        self._device = device
        self._baud = baud
        self._turnaround = turnaround_s
        self._record = record
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='nsp_link', daemon=True)
        self.errors = 0

    def start(self) -> None:
        """Start reading."""
        self._thread.start()

    def stop(self) -> None:
        """Stop reading, wait for the thread, close the line."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._line.close()

    def _run(self) -> None:
        fd = self._line.fd
        while not self._stop.is_set():
            ready, _, _ = select.select([fd], [], [], POLL_S)
            if not ready:
                continue
            arrived = time.monotonic()
            try:
                data = os.read(fd, 4096)
            except BlockingIOError:
                continue
            except OSError:  # a serial adapter unplugged: keep trying, slowly
                self.errors += 1
                self._stop.wait(POLL_S)
                continue
            if not data:
                self._stop.wait(POLL_S)
                continue
            if self._record is not None:
                self._record('rx', data)
            for ex in self._device.receive(data):
                if ex.reply:
                    self._send(ex.reply, arrived, ex.request_bytes)

    def _send(self, reply: bytes, arrived: float, request_bytes: int) -> None:
        """Write a reply when request and reply would have crossed the wire, plus turnaround."""
        due = arrived + wire_time_s(request_bytes + len(reply), self._baud) + self._turnaround
        delay = due - time.monotonic()
        if delay > 0.0:
            time.sleep(delay)
        view = memoryview(reply)
        while view and not self._stop.is_set():
            try:
                n = os.write(self._line.fd, view)
            except BlockingIOError:
                select.select([], [self._line.fd], [], POLL_S)
                continue
            except OSError:
                self.errors += 1
                return
            view = view[n:]
        if self._record is not None:
            self._record('tx', reply)
