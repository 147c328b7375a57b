"""The APPLICATION-TELEMETRY blocks 0x00–0x07 (PROTOCOL.md §7): one table for both directions.

Each block is its fields in order (name, format, unit); `pack` lays a block's values out as the
wheel sends it and `unpack` reads one back (the `rw-ros nsp` client), so the layout is written
once. The thermistor conversion (eq. 1 and 2) is here too, with rw_ros's own constants: the
ICD's Table 12-16 is not public, so every sensor uses NTC_CONSTANTS.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from rw_ros.nsp.fixed import Q14_2, Q16_16, Q20_12, Q24_8, S32, U32, UQ16_16, UQ30_2, Fixed

U8 = Fixed(8, 0, signed=False)
U16 = Fixed(16, 0, signed=False)
S16 = Fixed(16, 0)


@dataclass(frozen=True)
class Field:
    """One field of a block: name, format and unit ('' for a raw integer or register)."""

    name: str
    fmt: Fixed
    unit: str = ''


@dataclass(frozen=True)
class Block:
    """A telemetry block: id, name and fields in order (offsets follow from the sizes)."""

    id: int
    name: str
    fields: tuple[Field, ...]

    @property
    def size(self) -> int:
        """Bytes of the block."""
        return sum(f.fmt.size for f in self.fields)

    def pack(self, values: Mapping[str, float]) -> bytes:
        """The block's bytes from its values (SI-free: in each field's unit; missing ones 0)."""
        return b''.join(f.fmt.pack(values.get(f.name, 0)) for f in self.fields)

    def unpack(self, data: bytes) -> dict[str, float]:
        """The values of a block's bytes, by field name (data exactly `size` bytes)."""
        if len(data) != self.size:
            raise ValueError(f'block {self.name} is {self.size} bytes, got {len(data)}')
        out, at = {}, 0
        for f in self.fields:
            out[f.name] = f.fmt.unpack(data[at:at + f.fmt.size])
            at += f.fmt.size
        return out


def _rails(fmt: Fixed, unit: str, names: tuple[str, ...]) -> tuple[Field, ...]:
    return tuple(Field(n, fmt, unit) for n in names)


STANDARD = 0x00
TEMPERATURES = 0x01
VOLTAGES = 0x02
CURRENTS = 0x03
DIAG_GENERAL = 0x04
DIAG_EDAC = 0x05
DIAG_SCIA = 0x06
DIAG_SCIB = 0x07
_SCI = (Field('bytes_received', U32), Field('bytes_sent', U32),
        Field('frames_received', U32), Field('frames_discarded', U32))
BLOCKS: dict[int, Block] = {b.id: b for b in (
    Block(STANDARD, 'STANDARD', (
        Field('status', U32), Field('fault', U32), Field('mode', U8), Field('setpoint', S32),
        Field('pwm_duty', S16), Field('current_target_ma', Q14_2, 'mA'),
        Field('current_ma', Q20_12, 'mA'), Field('speed_rpm', Q24_8, 'rpm'))),
    Block(TEMPERATURES, 'TEMPERATURES', _rails(U16, 'counts', (
        'dcdc', 'enclosure', 'motor_driver', 'motor'))),
    Block(VOLTAGES, 'VOLTAGES', _rails(UQ16_16, 'V', (
        'v1v5', 'v3v3', 'v5_analog', 'v12', 'v30', 'v2v5_reference'))),
    Block(CURRENTS, 'CURRENTS', (*_rails(UQ16_16, 'mA', ('i1v5', 'i3v3', 'i5va', 'i5vd',
                                                          'i12v')),
                                 Field('i30v', Q16_16, 'A'))),
    Block(DIAG_GENERAL, 'DIAG-GENERAL', (
        Field('uptime_s', UQ30_2, 's'), Field('revolutions', U32),
        Field('hall_bad_transitions', U32), Field('drive_faults', U32),
        Field('over_temperature_events', U32))),
    Block(DIAG_EDAC, 'DIAG-EDAC', (
        Field('seu_correctable', U32), Field('seu_uncorrectable', U32),
        Field('write_usage', U32), Field('read_usage', U32), Field('scrub_count', U32))),
    Block(DIAG_SCIA, 'DIAG-SCIA', _SCI),
    Block(DIAG_SCIB, 'DIAG-SCIB', _SCI),
)}
"""The blocks by id (Tables 12-11 to 12-22)."""


@dataclass(frozen=True)
class Thermistor:
    """An NTC thermistor with a series resistor Rs and a parallel Rp, read by a 12-bit ADC."""

    rs_ohm: float = 10e3
    rp_ohm: float = 1e6
    r25_ohm: float = 10e3
    beta_k: float = 3950.0

    def counts(self, temperature_c: float) -> int:
        """The ADC count of a temperature (eq. 2 backwards, then eq. 1 backwards), 0–4095."""
        t = min(max(temperature_c, -100.0), 300.0) + 273.15
        r = self.r25_ohm * math.exp(self.beta_k * (1.0 / t - 1.0 / 298.15))
        rs, rp = self.rs_ohm, self.rp_ohm
        x = 4096.0 * r * rp / (rp * rs + r * rp + r * rs)
        return min(4095, max(0, round(x)))

    def temperature_c(self, counts: float) -> float:
        """The temperature of an ADC count (eq. 1, then eq. 2), °C."""
        rs, rp = self.rs_ohm, self.rp_ohm
        r = counts * rp * rs / (4096.0 * rp - counts * rp - counts * rs)
        return 1.0 / (1.0 / 298.15 + math.log(r / self.r25_ohm) / self.beta_k) - 273.15


NTC_CONSTANTS = Thermistor()
"""rw_ros's thermistor (10 kΩ NTC, β 3950 K, Rs 10 kΩ, Rp 1 MΩ) for all four sensors."""
