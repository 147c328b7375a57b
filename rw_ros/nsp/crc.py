"""CRC-16/MCRF4XX, NSP's frame check (PROTOCOL.md §6).

Written here rather than taken from a CRC package: it is eight lines, the protocol fixes its
one variant, and a pinned dependency for it would weigh more than the code.
"""

from __future__ import annotations


def nsp_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX of data (reflected 0x1021 as 0x8408, init 0xFFFF, no final XOR)."""
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
    return crc


def with_crc(body: bytes) -> bytes:
    """The body followed by its CRC, low byte first, as NSP sends it (before escaping)."""
    return body + nsp_crc(body).to_bytes(2, 'little')
