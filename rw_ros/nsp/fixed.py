"""NSP's fixed-point formats (PROTOCOL.md §10): AMD Qm.n, m counting the sign bit, little-endian.

Encoding rounds to the nearest step and saturates at the range, never wraps (rw_ros's reading);
a NaN encodes as 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Fixed:
    """One fixed-point format: `m` integer bits (sign included when signed), `n` fraction bits."""

    m: int
    n: int
    signed: bool = True

    @property
    def size(self) -> int:
        """Bytes of the word."""
        return (self.m + self.n) // 8

    @property
    def raw_range(self) -> tuple[int, int]:
        """(lowest, highest) raw integer of the word."""
        bits = self.m + self.n
        return (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if self.signed else (0, (1 << bits) - 1)

    def raw(self, value: float) -> int:
        """The raw integer of a value: rounded to the nearest step, saturated at the range."""
        low, high = self.raw_range
        if math.isnan(value):
            return 0
        scaled = value * (1 << self.n)
        if scaled >= high:
            return high
        if scaled <= low:
            return low
        return int(round(scaled))

    def pack(self, value: float) -> bytes:
        """The little-endian word of a value."""
        return self.raw(value).to_bytes(self.size, 'little', signed=self.signed)

    def unpack(self, data: bytes) -> float:
        """The value of a little-endian word (data exactly `size` bytes)."""
        return int.from_bytes(data, 'little', signed=self.signed) / (1 << self.n)

    @property
    def name(self) -> str:
        """The format's name as the ICD writes it, e.g. Q14.18 or UQ16.16."""
        return f'{"" if self.signed else "U"}Q{self.m}.{self.n}'


Q14_18 = Fixed(14, 18)
Q10_22 = Fixed(10, 22)
Q24_8 = Fixed(24, 8)
Q20_12 = Fixed(20, 12)
Q14_2 = Fixed(14, 2)
Q16_16 = Fixed(16, 16)
Q26_6 = Fixed(26, 6)
UQ16_16 = Fixed(16, 16, signed=False)
UQ30_2 = Fixed(30, 2, signed=False)
UQ24_8 = Fixed(24, 8, signed=False)
UQ14_18 = Fixed(14, 18, signed=False)
UQ18_14 = Fixed(18, 14, signed=False)
U32 = Fixed(32, 0, signed=False)
S32 = Fixed(32, 0)
