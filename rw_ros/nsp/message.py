"""NSP messages (PROTOCOL.md §2–§4): layout, control byte, command codes, checks and replies.

Un-escaped, a message is `dest | src | ctrl | data | crc_lo | crc_hi`, no length byte. `parse`
checks a frame the way the wheel does and says why it drops one (too short, bad CRC, not this
wheel's address); `reply_to` builds the answer to a request (dest and src swapped, bit7 set, B
copied, A = ACK, the same code).
"""

from __future__ import annotations

from dataclasses import dataclass

from rw_ros.nsp.crc import nsp_crc, with_crc

PING = 0x00
INIT = 0x01
PEEK = 0x02
POKE = 0x03
APP_TELEMETRY = 0x07
APP_COMMAND = 0x08
CLEAR_FAULT = 0x09
CONFIGURE_PROTECTION = 0x0A
TRIP_LCL = 0x0B

COMMAND_NAMES = {PING: 'PING', INIT: 'INIT', PEEK: 'PEEK', POKE: 'POKE',
                 APP_TELEMETRY: 'APPLICATION-TELEMETRY', APP_COMMAND: 'APPLICATION-COMMAND',
                 CLEAR_FAULT: 'CLEAR-FAULT', CONFIGURE_PROTECTION: 'CONFIGURE-PROTECTION',
                 TRIP_LCL: 'TRIP-LCL'}
"""The commands of Table 11-4 that have a name (the others are reserved)."""

POLL = 0x80
B_BIT = 0x40
ACK = 0x20
CODE = 0x1F

REDUNDANT = 0x80
"""Added to the address by the redundant port."""
OBC_ADDRESS = 0x11
"""The on-board computer's address by convention."""

SHORT = 'short'
CRC = 'crc'
ADDRESS = 'address'
MIN_FRAME = 5


@dataclass(frozen=True)
class Message:
    """One NSP message: addresses, control byte and data (the CRC is made when it is sent)."""

    dest: int
    src: int
    ctrl: int
    data: bytes = b''

    @property
    def code(self) -> int:
        """The command code, bits 4..0 of ctrl."""
        return self.ctrl & CODE

    @property
    def poll(self) -> bool:
        """Whether a request asks for a reply (bit7), or a reply carries bit7."""
        return bool(self.ctrl & POLL)

    @property
    def ack(self) -> bool:
        """Whether a reply is an ACK (bit5)."""
        return bool(self.ctrl & ACK)

    def to_bytes(self) -> bytes:
        """The un-escaped message with its CRC, low byte first."""
        return with_crc(bytes((self.dest, self.src, self.ctrl)) + self.data)


def request(dest: int, src: int, code: int, data: bytes = b'', poll: bool = True) -> Message:
    """A request from src to dest (Poll set unless poll is false, B clear)."""
    return Message(dest, src, (POLL if poll else 0) | (code & CODE), bytes(data))


def parse(frame: bytes, addresses: tuple[int, ...] | None = None) -> Message | str:
    """The message of an un-escaped frame, or why it is dropped: SHORT, CRC or ADDRESS (dest
    not among `addresses`; None: any)."""
    if len(frame) < MIN_FRAME:
        return SHORT
    if nsp_crc(frame) != 0:  # over a message and its own CRC, the CRC is zero
        return CRC
    if addresses is not None and frame[0] not in addresses:
        return ADDRESS
    return Message(frame[0], frame[1], frame[2], bytes(frame[3:-2]))


def reply_to(req: Message, ack: bool, data: bytes = b'') -> Message:
    """The reply to a request: addresses swapped, bit7 set, B copied, A = ack, the same code;
    a NACK carries no data (rw_ros)."""
    ctrl = POLL | (req.ctrl & B_BIT) | (ACK if ack else 0) | req.code
    return Message(req.src, req.dest, ctrl, bytes(data) if ack else b'')
