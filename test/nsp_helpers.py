"""An NSP client for the tests, written from PROTOCOL.md (not from rw_ros.nsp, nor an emulator).

It builds frames byte by byte as §1, §2 and §6 describe them and reads replies the same way, so
a test of the wheel's NSP side does not check rw_ros's encoder against itself. `Port` is the
wheel a Device drives in the tests without a node: a config validated by the wheel's table.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from rw_ros.model.wheel.parameters import WHEEL, WheelConfig
from rw_ros.params.errors import ParameterError

OBC = 0x11


def crc(data: bytes, value: int = 0xFFFF) -> int:
    """PROTOCOL.md §6, as printed."""
    for byte in data:
        value ^= byte
        for _ in range(8):
            value = (value >> 1) ^ 0x8408 if value & 1 else value >> 1
    return value


def escape(body: bytes) -> bytes:
    """§1: C0 as DB DC, DB as DB DD."""
    out = bytearray()
    for b in body:
        out += {0xC0: b'\xdb\xdc', 0xDB: b'\xdb\xdd'}.get(b, bytes((b,)))
    return bytes(out)


def frame(dest: int, code: int, data: bytes = b'', poll: bool = True, src: int = OBC) -> bytes:
    """A request as sent: FEND, escaped body and CRC (low byte first), FEND."""
    body = bytes((dest, src, (0x80 if poll else 0) | code)) + data
    return b'\xc0' + escape(body + struct.pack('<H', crc(body))) + b'\xc0'


def unframe(raw: bytes) -> list[bytes]:
    """The un-escaped bodies (CRC checked and removed) of the frames in raw bytes."""
    out = []
    for part in raw.split(b'\xc0'):
        if not part:
            continue
        body = part.replace(b'\xdb\xdc', b'\xc0').replace(b'\xdb\xdd', b'\xdb')
        assert crc(body) == 0, f'reply with a bad CRC: {raw.hex(" ")}'
        out.append(body[:-2])
    return out


def q(raw: bytes, frac: int, signed: bool = True) -> float:
    """A little-endian fixed-point word (§10) as a number."""
    return int.from_bytes(raw, 'little', signed=signed) / (1 << frac)


def standard(data: bytes) -> dict[str, float]:
    """Block 0x00 (§7) by its offsets."""
    assert len(data) == 25
    return {'status': q(data[0:4], 0, False), 'fault': q(data[4:8], 0, False),
            'mode': data[8], 'setpoint_raw': q(data[9:13], 0), 'pwm': q(data[13:15], 0),
            'current_target_ma': q(data[15:17], 2), 'current_ma': q(data[17:21], 12),
            'speed_rpm': q(data[21:25], 8)}


def setpoint(value: float, frac: int) -> bytes:
    """A setpoint as an s32 of the given fraction bits (Q14.18: 18, Q10.22: 22)."""
    return struct.pack('<i', round(value * (1 << frac)))


@dataclass
class Port:
    """A WheelPort over a config: what the device asked for, in order."""

    config: WheelConfig = field(default_factory=WheelConfig)
    commands: list[tuple[str, float]] = field(default_factory=list)
    cleared: int = 0

    def command(self, mode: str, value: float) -> None:
        self.commands.append((mode, value))

    def set_parameter(self, name: str, value: float) -> str | None:
        try:
            self.config = WHEEL.replace(self.config, {name: value}, 'NSP POKE')
        except ParameterError as err:
            return str(err)
        return None

    def parameter(self, name: str) -> float:
        return WHEEL.to_flat(self.config)[name]

    def has_motor(self) -> bool:
        return self.config.has_motor

    def clear_faults(self) -> None:
        self.cleared += 1
