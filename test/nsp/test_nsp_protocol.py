"""NSP's framing, CRC, fixed point and messages against PROTOCOL.md's vectors and rules."""

from __future__ import annotations

import pytest
from nsp_helpers import crc, frame

from rw_ros.nsp import slip
from rw_ros.nsp.crc import nsp_crc, with_crc
from rw_ros.nsp.fixed import Q10_22, Q14_2, Q14_18, Q20_12, Q24_8, UQ16_16, UQ30_2
from rw_ros.nsp.message import (
    ADDRESS,
    APP_COMMAND,
    APP_TELEMETRY,
    CRC,
    PING,
    SHORT,
    Message,
    parse,
    reply_to,
    request,
)


def test_crc_published_vectors() -> None:
    assert nsp_crc(b'123456789') == 0x6F91
    body = bytes.fromhex('01 11 80')
    assert nsp_crc(with_crc(body)) == 0x0000
    assert with_crc(bytes.fromhex('00 02 80'))[-2:] == bytes.fromhex('8B 8E')
    assert with_crc(bytes.fromhex('FF 02 80'))[-2:] == bytes.fromhex('78 48')
    assert with_crc(bytes.fromhex('56 02 80'))[-2:] == bytes.fromhex('B1 DB')
    assert crc(b'123456789') == nsp_crc(b'123456789')  # the tests' client agrees


@pytest.mark.parametrize(('msg', 'wire'), [
    (request(0x01, 0x11, PING), 'C0 01 11 80 AE 6B C0'),
    (request(0x01, 0x11, APP_TELEMETRY, b'\x00'), 'C0 01 11 87 00 17 01 C0'),
    (request(0x01, 0x11, APP_COMMAND, bytes.fromhex('02 00 00 A0 0F')),
     'C0 01 11 88 02 00 00 A0 0F 55 B2 C0'),
    (Message(0x56, 0x02, 0x80), 'C0 56 02 80 B1 DB DD C0'),  # the escaped CRC
])
def test_requests_go_out_as_the_published_bytes(msg: Message, wire: str) -> None:
    assert slip.encode(msg.to_bytes()) == bytes.fromhex(wire)


def test_worked_reply_of_an_app_command() -> None:
    """§3: `C0 11 01 A8 81 crc crc C0`, an APP-COMMAND ACK from 0x01 carrying mode 0x81."""
    req = request(0x01, 0x11, APP_COMMAND, bytes.fromhex('81 00 00 A0 0F'))
    wire = slip.encode(reply_to(req, True, b'\x81').to_bytes())
    assert wire[:5] == bytes.fromhex('C0 11 01 A8 81') and wire[-1] == 0xC0
    assert crc(wire[1:-1]) == 0
    assert reply_to(request(0x01, 0x11, PING), True).ctrl == 0xA0
    nack = reply_to(Message(0x01, 0x11, 0xC0 | PING), False, b'ignored')
    assert (nack.ctrl, nack.data) == (0xC0, b'')  # B copied, A clear, no data


def test_escapes_round_trip_and_empty_frames_are_ignored() -> None:
    body = with_crc(bytes((0x01, 0x11, 0x83, 0xC0, 0xDB, 0xDC, 0xDD)))
    wire = slip.encode(body)
    assert b'\xc0' not in wire[1:-1]
    dec = slip.Decoder()
    pieces = [dec.feed(wire[i:i + 1]) for i in range(len(wire))]  # one byte at a time
    assert [p for p in pieces if p] == [[body]]
    assert dec.feed(b'\xc0\xc0\xc0') == []


@pytest.mark.parametrize(('raw', 'reason'), [
    (b'\xc0\x01\x11\xdb\x41\x00\xc0', slip.ESCAPE),  # DB before another byte
    (b'\xc0\x01\x11\x80\xdb\xc0', slip.ESCAPE),  # DB right before the FEND
    (b'\xc0' + b'\x01' * 266 + b'\xc0', slip.OVERLONG),
])
def test_framing_errors_are_discards(raw: bytes, reason: str) -> None:
    (out,) = slip.Decoder().feed(raw)
    assert isinstance(out, slip.Discard) and out.reason == reason


def test_after_an_error_the_decoder_resynchronises_on_the_next_fend() -> None:
    dec = slip.Decoder()
    good = frame(0x01, PING)
    out = dec.feed(b'\xc0' + b'\x05' * 400 + good + b'garbage' + good)
    kinds = [o.reason if isinstance(o, slip.Discard) else parse(o) for o in out]
    assert kinds[0] == slip.OVERLONG
    assert kinds[1].code == PING and kinds[2] == CRC and kinds[3].code == PING


def test_the_longest_message_passes() -> None:
    body = with_crc(bytes((0x01, 0x11, 0x80)) + bytes(260))
    (out,) = slip.Decoder().feed(slip.encode(body))
    assert out == body and len(out) == slip.MAX_FRAME


@pytest.mark.parametrize(('raw', 'reason'), [
    (bytes.fromhex('01 11 80 AE'), SHORT),
    (bytes.fromhex('01 11 80 AE 6C'), CRC),
    (bytes.fromhex('02 11 80') + crc(bytes.fromhex('02 11 80')).to_bytes(2, 'little'), ADDRESS),
])
def test_parse_refuses(raw: bytes, reason: str) -> None:
    assert parse(raw, (0x01, 0x81)) == reason


def test_redundant_address_is_accepted() -> None:
    msg = parse(with_crc(bytes.fromhex('81 11 80')), (0x01, 0x81))
    assert isinstance(msg, Message) and reply_to(msg, True).src == 0x81


def test_fixed_point_round_and_saturate() -> None:
    assert Q14_18.pack(1000.0) == bytes.fromhex('00 00 A0 0F')  # Table 12-26's setpoint
    assert Q14_18.unpack(Q14_18.pack(-1234.5)) == -1234.5
    assert Q14_18.raw(1e9) == 2**31 - 1 and Q14_18.raw(-1e9) == -2**31  # never wraps
    assert Q10_22.raw(1.0) == 1 << 22 and Q10_22.raw(600.0) == 2**31 - 1
    assert Q14_2.size == 2 and Q14_2.raw(0.124) == 0 and Q14_2.raw(0.126) == 1
    assert Q20_12.unpack(Q20_12.pack(-3.5)) == -3.5
    assert Q24_8.raw(1.0 / 512 + 1e-9) == 1  # nearest step
    assert UQ16_16.raw(-5.0) == 0 and UQ30_2.raw(2.6) == 10
    assert Q14_18.raw(float('nan')) == 0
