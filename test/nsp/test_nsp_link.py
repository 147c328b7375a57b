"""The NSP line: a raw pty linked at a path, read on its own thread, replies paced to the wire;
a driver (pyserial, as PROTOCOL.md §12 suggests) that closes and reopens the port."""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from nsp_helpers import Port, frame, unframe

from rw_ros.nsp.client import Client, NspError
from rw_ros.nsp.device import Device
from rw_ros.nsp.link import LinkThread, open_line, wire_time_s

BAUD = 460800


def exchange(port: serial.Serial, raw: bytes, timeout: float = 5.0) -> bytes:
    """Send raw bytes and read until a whole reply frame (two FENDs) has come."""
    port.write(raw)
    got = b''
    deadline = time.monotonic() + timeout
    while got.count(b'\xc0') < 2 and time.monotonic() < deadline:
        got += port.read(max(1, port.in_waiting))
    return got


@pytest.fixture
def line(tmp_path: Path) -> Iterator[tuple[Path, Device, LinkThread, list[tuple[str, bytes]]]]:
    path = tmp_path / 'rw1'
    device = Device(1, Port())
    frames: list[tuple[str, bytes]] = []
    link = LinkThread(open_line(str(path), BAUD), device, BAUD, 0.0,
                      record=lambda d, b: frames.append((d, b)))
    link.start()
    try:
        yield path, device, link, frames
    finally:
        link.stop()


def test_the_path_links_to_a_raw_pty_and_is_removed_at_close(tmp_path: Path) -> None:
    path = tmp_path / 'wheel'
    line = open_line(str(path), BAUD)
    assert path.is_symlink() and os.readlink(path).startswith('/dev/pts/')
    line.close()
    assert not path.exists() and not path.is_symlink()


def test_a_dangling_link_is_taken_over(tmp_path: Path) -> None:
    path = tmp_path / 'wheel'
    path.symlink_to(tmp_path / 'gone')
    line = open_line(str(path), BAUD)
    assert os.readlink(path).startswith('/dev/pts/')
    line.close()


def test_a_second_wheel_on_the_same_path_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'wheel'
    first = open_line(str(path), BAUD)
    try:
        with pytest.raises(OSError, match='another process holds'):
            open_line(str(path), BAUD)
        assert path.is_symlink()  # the first wheel's link is left alone
    finally:
        first.close()


def test_a_path_that_is_a_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / 'file'
    path.write_text('x')
    with pytest.raises(OSError, match='not a serial device'):
        open_line(str(path), BAUD)


def test_bytes_pass_raw(line: tuple) -> None:
    """LF, CR and 0x03 in a frame arrive as sent (a cooked pty would mangle them)."""
    path, device, _, _ = line
    with serial.Serial(str(path), BAUD, timeout=0.05) as port:
        data = b'\x0a\x0d\x03'  # POKE of an unmapped word: a NACK, but whole
        reply = exchange(port, frame(0x01, 0x03, b'\x0a' + data + b'\x11'))
    assert unframe(reply) == [bytes((0x11, 0x01, 0x83))]
    assert device.counters.frames_discarded == 0


def test_the_driver_closes_and_reopens_the_port(line: tuple) -> None:
    path, device, _, frames = line
    for _ in range(3):
        with serial.Serial(str(path), BAUD, timeout=0.05) as port:
            assert unframe(exchange(port, frame(0x01, 0x00)))[0][2] == 0xA0
    assert device.counters.frames_received == 3
    # the link records a reply once its last byte is written, so the driver may read the third
    # reply before the thread has recorded it: wait for the record, never for a time
    deadline = time.monotonic() + 5.0
    while [d for d, _ in frames].count('tx') < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [d for d, _ in frames].count('tx') == 3
    assert b''.join(b for d, b in frames if d == 'rx') == frame(0x01, 0x00) * 3


def test_replies_are_paced_to_the_wire_time(tmp_path: Path) -> None:
    """A slow baud makes the wire time long enough to measure without timing luck: a reply
    never comes before request and reply would have crossed the wire."""
    path = tmp_path / 'slow'
    baud = 2400  # a STANDARD request (8 B) and reply (32 B): 0.17 s
    link = LinkThread(open_line(str(path), baud), Device(1, Port()), baud, 0.05)
    link.start()
    try:
        with serial.Serial(str(path), BAUD, timeout=0.05) as port:
            request = frame(0x01, 0x07, b'\x00')
            t0 = time.monotonic()
            reply = exchange(port, request)
            elapsed = time.monotonic() - t0
    finally:
        link.stop()
    assert elapsed >= wire_time_s(len(request) + len(reply), baud) + 0.05 - 1e-3


def test_the_client_reads_replies_and_raises_on_a_nack(line: tuple) -> None:
    path, _, _, _ = line
    with Client(str(path), 1, timeout_s=5.0) as client:
        assert client.exchange(0x00).data[1] == 1
        with pytest.raises(NspError, match='NACK'):
            client.exchange(0x02, b'\x40')
    with Client(str(path), 2, timeout_s=0.2) as other, pytest.raises(NspError, match='no reply'):
        other.exchange(0x00)  # not this wheel's address: no reply at all
