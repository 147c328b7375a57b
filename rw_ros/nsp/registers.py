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

PWM_FULL_SCALE = 511
"""A PWM setpoint's 9-bit magnitude: 511 counts are a duty of 1 (the full bus voltage)."""
PWM_MAX_COUNTS = 500
"""The ICD's hard duty limit, 97.85 % (= 500/511), which cannot be disabled."""


def pwm_counts(raw: int) -> int:
    """A PWM setpoint's duty in signed counts: the 9 low bits of the magnitude, the sign the
    direction, held to the hard limit (±500)."""
    counts = min(abs(raw) & 0x1FF, PWM_MAX_COUNTS)
    return -counts if raw < 0 else counts


def mode_of(register: int) -> str:
    """The mode a mode register selects ('idle' for a pattern that is none of the five)."""
    return MODES.get(register & MODE_BITS, 'idle')


def setpoint_to_si(mode: str, value: float) -> float:
    """A setpoint in the mode's ICD unit (mA, rpm, mN·m, duty counts) in the model's (A, rad/s,
    N·m, duty fraction)."""
    return {'current': 1e-3, 'speed': RPM, 'torque': 1e-3,
            'pwm': 1.0 / PWM_FULL_SCALE}.get(mode, 0.0) * value


def setpoint_from_si(mode: str, value: float) -> float:
    """A command in the model's unit (A, rad/s, N·m, duty fraction) in the mode's ICD unit (mA,
    rpm, mN·m, duty counts)."""
    return {'current': 1e3, 'speed': 1.0 / RPM, 'torque': 1e3,
            'pwm': float(PWM_FULL_SCALE)}.get(mode, 0.0) * value
