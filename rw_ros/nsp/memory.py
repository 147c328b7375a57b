"""The memory map PEEK and POKE reach (PROTOCOL.md §9): word addresses, formats and the wheel
parameters behind them.

A mapped word is a wheel parameter seen in the ICD's unit and format: PEEK reads the running
value; POKE converts the word to SI and sets the parameter, so it is checked by the wheel's one
parameter table (`rw_ros.model.wheel.parameters.WHEEL`) exactly as a parameter set is. The
identity and fixed-limit words are read-only constants. Other addresses are unmapped (NACK),
among them the PI gains of 0x10–0x1A, whose single words Table 12-7 (not public) would place.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rw_ros import __version__
from rw_ros.nsp.fixed import Q24_8, Q26_6, U32, UQ14_18, UQ16_16, UQ18_14, UQ24_8, Fixed
from rw_ros.nsp.registers import RPM

DEVICE_TYPE = 0x06
"""rw_ros's device type (the ICD's value for an NRWA-T6 is not public)."""
FIRMWARE = tuple(int(part) for part in __version__.split('.')[:3])
"""rw_ros's firmware version: its own package version."""


@dataclass(frozen=True)
class Word:
    """One word of the map: what it is, its format and unit, and either a wheel parameter with
    the conversions to and from the word's unit, or a constant (read-only)."""

    name: str
    fmt: Fixed
    unit: str
    parameter: str = ''
    from_si: Callable[[float], float] = float
    to_si: Callable[[float], float] = float
    constant: float = 0.0

    @property
    def writable(self) -> bool:
        """Whether a POKE may change it (a parameter behind it)."""
        return bool(self.parameter)


def _inverse(x: float) -> float:
    """1/x, inf for 0 (a word of 0 for K_t is refused by the parameter's range)."""
    return 1.0 / x if x else float('inf')


def memory_map(serial: int) -> dict[int, Word]:
    """The map of a wheel with this serial number (word address -> word)."""
    return {
        0x00: Word('serial number', U32, '', constant=serial),
        0x01: Word('device type', U32, '', constant=DEVICE_TYPE),
        0x02: Word('firmware major', U32, '', constant=FIRMWARE[0]),
        0x03: Word('firmware minor', U32, '', constant=FIRMWARE[1]),
        0x04: Word('firmware patch', U32, '', constant=FIRMWARE[2]),
        0x05: Word('overvoltage limit', UQ16_16, 'V', constant=36.0),
        0x06: Word('overspeed-fault threshold', UQ24_8, 'rpm', 'fault.overspeed_latch_speed',
                   lambda w: w / RPM, lambda x: x * RPM),
        0x07: Word('active speed limit', UQ14_18, 'rpm', 'motor.speed_limit',
                   lambda w: w / RPM, lambda x: x * RPM),
        0x08: Word('motor overpower limit', UQ18_14, 'mW', constant=100e3),
        0x09: Word('soft overcurrent limit', UQ18_14, 'mA', 'motor.max_current',
                   lambda a: a * 1e3, lambda ma: ma * 1e-3),
        0x1C: Word('K_t (as 1/K_t)', Q24_8, 'mA/(mN·m)', 'motor.torque_constant',
                   _inverse, _inverse),
        0x1D: Word('Coulomb friction', Q26_6, 'mN·m', 'friction.coulomb',
                   lambda nm: nm * 1e3, lambda mnm: mnm * 1e-3),
    }
