"""The status and fault registers (PROTOCOL.md §8) and the APP-COMMAND modes (§5)."""

from __future__ import annotations

import math

# Status (live)
ST_BOOT_DONE = 1 << 0
ST_OVERSPEED_LIMITED = 1 << 4
ST_OVERPOWER_LIMITED = 1 << 5
ST_CURRENT_LIMITED = 1 << 6
ST_PWM_LIMITED = 1 << 7
ST_DIRECTION_CW = 1 << 8
ST_COMMUTATING = 1 << 9
ST_PROTECTION_SHIFT = 17
ST_POWER_GOOD = 0x7F << 22  # 1V5, 3V3, 5VA, 3V3M, 5VD, 3V3I, 12V all good

# Fault (latched until CLEAR-FAULT)
FT_OVERSPEED_FAULT = 1 << 5
FT_OVERSPEED_LIMITED = 1 << 6
FT_OVERPOWER_LIMITED = 1 << 7
FT_CURRENT_LIMITED = 1 << 8
FT_PORT_A_UART = 1 << 10
FT_PORT_A_SLIP = 1 << 11
FT_PORT_A_CRC = 1 << 12
FT_PORT_B_SHIFT = 3  # port B's UART, SLIP, CRC bits are port A's shifted by three

PROTECTION_MASK = 0x1F
"""CONFIGURE-PROTECTION's five flags: overspeed fault, overspeed limit, overcurrent limit, EDAC
scrub, braking load."""

MODE_BITS = 0x0F
DEBUG = 0x80
MODES = {0b0000: 'idle', 0b0001: 'current', 0b0010: 'speed', 0b0100: 'torque', 0b1000: 'pwm'}
"""APP-COMMAND's mode patterns (bits3..0); any other pattern means IDLE."""
MODE_CODES = {name: code for code, name in MODES.items()}

RPM = 2.0 * math.pi / 60.0
"""One rpm in rad/s."""


def mode_of(register: int) -> str:
    """The mode a mode register selects ('idle' for a pattern that is none of the five)."""
    return MODES.get(register & MODE_BITS, 'idle')


def setpoint_to_si(mode: str, value: float) -> float:
    """A setpoint in the mode's ICD unit (mA, rpm, mN·m) in the model's (A, rad/s, N·m)."""
    return {'current': 1e-3, 'speed': RPM, 'torque': 1e-3}.get(mode, 0.0) * value


def setpoint_from_si(mode: str, value: float) -> float:
    """A command in the model's unit (A, rad/s, N·m) in the mode's ICD unit (mA, rpm, mN·m)."""
    return {'current': 1e3, 'speed': 1.0 / RPM, 'torque': 1e3}.get(mode, 0.0) * value
