"""The wheel's side of NSP: frames in, the ICD's replies out, over a `WheelPort` to the model.

`Device.receive(bytes)` runs the framing, the checks and the commands of PROTOCOL.md and returns
the replies to send (SLIP-encoded), each with the request's length for pacing. Everything it
does to the wheel goes through a `WheelPort`: a command (the same path as the topics'), a
parameter set (the same validation), clearing the latched faults. `observe(Snapshot)` gives it
the wheel's state after each cycle, from which the telemetry blocks and the live status bits
come. Thread-safe: the link's thread calls `receive`, the physics thread `observe`; a POKE's
parameter set runs outside the device's lock, so `observe` never waits on one.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Protocol

from rw_ros.nsp import blocks, registers
from rw_ros.nsp.blocks import BLOCKS, NTC_CONSTANTS
from rw_ros.nsp.fixed import Q10_22, Q14_18
from rw_ros.nsp.memory import DEVICE_TYPE, FIRMWARE, memory_map
from rw_ros.nsp.message import (
    APP_COMMAND,
    APP_TELEMETRY,
    CLEAR_FAULT,
    CONFIGURE_PROTECTION,
    CRC,
    PEEK,
    PING,
    POKE,
    REDUNDANT,
    TRIP_LCL,
    Message,
    parse,
    reply_to,
)
from rw_ros.nsp.registers import (
    MODE_CODES,
    mode_of,
    pwm_counts,
    setpoint_from_si,
    setpoint_to_si,
)
from rw_ros.nsp.slip import Decoder, Discard, encode

NOMINAL_RAILS_V = {'v1v5': 1.5, 'v3v3': 3.3, 'v5_analog': 5.0, 'v12': 12.0,
                   'v2v5_reference': 2.5}
"""The secondary rails: not modelled, reported at their nominal voltage."""


@dataclass(frozen=True)
class Snapshot:
    """The wheel after a cycle, as NSP reports it (SI; `seq` counts the cycles observed)."""

    time_s: float = 0.0
    speed_rad_s: float = 0.0  # measured (the tachometer's reading)
    current_a: float = 0.0
    mode: str = 'idle'
    command: float = 0.0  # in the mode's SI unit
    limits: tuple[str, ...] = ()
    latched: bool = False  # the overspeed latch
    temperature_c: float = 20.0  # bearing (motor)
    ambient_c: float = 20.0
    bus_voltage_v: float = 28.0
    bus_power_w: float = 0.0
    revolutions: int = 0
    seq: int = 0


class WheelPort(Protocol):
    """What the device may do to the wheel."""

    def command(self, mode: str, value: float) -> None:
        """Select a mode with its command (A, rad/s, N·m; 0 for idle), as a topic command does."""

    def set_parameter(self, name: str, value: float) -> str | None:
        """Set one wheel parameter through its validation; None if accepted, else why not."""

    def parameter(self, name: str) -> float:
        """The running value of a wheel parameter."""

    def has_motor(self) -> bool:
        """Whether the model takes current and speed commands."""

    def clear_faults(self) -> None:
        """Clear the wheel's latched faults (the overspeed latch)."""


@dataclass
class PortCounters:
    """Block 0x06's counters of one port, and the discards by reason."""

    bytes_received: int = 0
    bytes_sent: int = 0
    frames_received: int = 0
    frames_discarded: int = 0
    nacks: int = 0
    discards: dict[str, int] = field(default_factory=dict)

    def discard(self, reason: str) -> None:
        """Count one dropped frame."""
        self.frames_discarded += 1
        self.discards[reason] = self.discards.get(reason, 0) + 1


@dataclass(frozen=True)
class Exchange:
    """One valid request and what goes back: the reply on the line (b'' for none)."""

    request: Message
    request_bytes: int
    reply: bytes


_LENGTHS = {PING: 0, PEEK: 1, POKE: 5, APP_TELEMETRY: 1, APP_COMMAND: 5, CLEAR_FAULT: 4,
            CONFIGURE_PROTECTION: 4, TRIP_LCL: 0}
"""The data length of each implemented request."""


class Device:
    """One NRWA-T6 as NSP sees it, at `address` (1–7; the redundant port's +0x80 too)."""

    def __init__(self, address: int, port: WheelPort, serial: int | None = None) -> None:
        self.address = address
        self.addresses = (address, address | REDUNDANT)
        self._port = port
        self._serial = address if serial is None else serial
        self._map = memory_map(self._serial)
        self._lock = threading.Lock()
        self._decoder = Decoder()
        self.counters = PortCounters()
        self._snapshot = Snapshot()
        self._faults = 0  # latched bits the device holds (limits seen, port errors)
        self._cleared_seq = -1  # the overspeed bit is hidden until a cycle after CLEAR-FAULT
        self._protection = 0
        self.dark = False
        self.commands = 0  # APP-COMMANDs accepted

    # ------------------------------------------------------------------ the wheel's side
    def observe(self, snap: Snapshot) -> None:
        """Take the wheel's state after a cycle; latch the limit faults it shows."""
        bits = 0
        if 'speed' in snap.limits:
            bits |= registers.FT_OVERSPEED_LIMITED
        if 'current' in snap.limits or 'torque' in snap.limits:
            bits |= registers.FT_CURRENT_LIMITED
        with self._lock:
            self._snapshot = snap
            self._faults |= bits

    def reset(self) -> None:
        """The wheel's reset (RESET_n): lit again after TRIP-LCL, counters and faults cleared."""
        with self._lock:
            self.dark = False
            self.counters = PortCounters()
            self._decoder = Decoder()
            self._faults = 0
            self._protection = 0

    # ------------------------------------------------------------------ the line's side
    def receive(self, data: bytes) -> list[Exchange]:
        """Take bytes from the line; return the exchanges of the valid requests they complete."""
        with self._lock:
            if self.dark:
                return []
            self.counters.bytes_received += len(data)
            out = []
            for item in self._decoder.feed(data):
                self.counters.frames_received += 1
                if isinstance(item, Discard):
                    self._drop(item.reason, item.raw)
                    continue
                msg = parse(item, self.addresses)
                if isinstance(msg, str):
                    self._drop(msg, item)
                    continue
                reply = self._execute(msg)
                wire = encode(reply.to_bytes()) if reply is not None and msg.poll else b''
                self.counters.bytes_sent += len(wire)
                out.append(Exchange(msg, len(encode(item)), wire))
                if self.dark:  # TRIP-LCL: the frames after it in the same read reach no one
                    break
            return out

    def _drop(self, reason: str, raw: bytes) -> None:
        self.counters.discard(reason)
        if reason == CRC:
            self._faults |= registers.FT_PORT_A_CRC
        elif reason in ('escape', 'overlong'):
            self._faults |= registers.FT_PORT_A_SLIP

    def _execute(self, msg: Message) -> Message | None:
        """Run a valid request; its reply (None: none is ever sent, TRIP-LCL's success)."""
        code, data = msg.code, msg.data
        if code not in _LENGTHS or len(data) != _LENGTHS[code]:
            return self._nack(msg)
        if code == PING:
            return reply_to(msg, True, bytes((DEVICE_TYPE, self._serial & 0xFF, *FIRMWARE)))
        if code == PEEK:
            word = self._peek(data[0])
            return reply_to(msg, True, word) if word is not None else self._nack(msg)
        if code == POKE:
            ok = self._poke(data[0], data[1:5])
            return reply_to(msg, True) if ok else self._nack(msg)
        if code == APP_TELEMETRY:
            block = self._block(data[0])
            return reply_to(msg, True, block) if block is not None else self._nack(msg)
        if code == APP_COMMAND:
            register = self._command(data[0], int.from_bytes(data[1:5], 'little', signed=True))
            return reply_to(msg, True, bytes((register,))) if register is not None \
                else self._nack(msg)
        if code == CLEAR_FAULT:
            self._clear(int.from_bytes(data, 'little'))
            return reply_to(msg, True)
        if code == CONFIGURE_PROTECTION:
            self._protection = int.from_bytes(data, 'little') & registers.PROTECTION_MASK
            return reply_to(msg, True)
        # TRIP_LCL: rails off, the drive freewheels, dark until reset; no reply
        self._port.command('idle', 0.0)
        self.dark = True
        return None

    def _nack(self, msg: Message) -> Message:
        self.counters.nacks += 1
        return reply_to(msg, False)

    # ------------------------------------------------------------------ commands
    def _peek(self, address: int) -> bytes | None:
        word = self._map.get(address)
        if word is None:
            return None
        value = word.from_si(self._port.parameter(word.parameter)) if word.writable \
            else word.constant
        return word.fmt.pack(value)

    def _poke(self, address: int, data: bytes) -> bool:
        word = self._map.get(address)
        if word is None or not word.writable:
            return False
        value = word.to_si(word.fmt.unpack(data))
        if not math.isfinite(value):
            return False
        # The parameter set runs the node's validation and callbacks: not under the lock, so
        # that the physics thread's observe() never waits on it. Only the link's thread runs
        # receive(), and the set touches nothing of the device's state.
        self._lock.release()
        try:
            refused = self._port.set_parameter(word.parameter, value)
        finally:
            self._lock.acquire()
        return refused is None

    def _command(self, register: int, raw: int) -> int | None:
        """Select a mode; the mode register after it, or None if the model cannot take it."""
        mode = mode_of(register)
        if mode in ('current', 'speed', 'pwm') and not self._port.has_motor():
            return None
        if mode == 'pwm':  # a duty of d: d·V_bus on the winding (the model's PWM mode)
            value = setpoint_to_si(mode, pwm_counts(raw))
        else:
            fmt = Q10_22 if mode == 'torque' else Q14_18
            value = setpoint_to_si(mode, raw / (1 << fmt.n))
        self._port.command(mode, value)
        self.commands += 1
        return (register & registers.DEBUG) | MODE_CODES[mode]

    def _clear(self, mask: int) -> None:
        self._faults &= ~mask
        if mask & registers.FT_OVERSPEED_FAULT and self._snapshot.latched:
            self._port.clear_faults()
            self._cleared_seq = self._snapshot.seq

    # ------------------------------------------------------------------ telemetry
    def fault_register(self) -> int:
        """The fault register now (latched bits)."""
        snap = self._snapshot
        latched = snap.latched and snap.seq > self._cleared_seq
        return self._faults | (registers.FT_OVERSPEED_FAULT if latched else 0)

    def status_register(self) -> int:
        """The status register now (live bits)."""
        snap = self._snapshot
        bits = registers.ST_BOOT_DONE | registers.ST_POWER_GOOD
        bits |= self._protection << registers.ST_PROTECTION_SHIFT
        if 'speed' in snap.limits:
            bits |= registers.ST_OVERSPEED_LIMITED
        if 'current' in snap.limits or 'torque' in snap.limits:
            bits |= registers.ST_CURRENT_LIMITED
        if 'emf' in snap.limits:
            bits |= registers.ST_PWM_LIMITED
        if snap.speed_rad_s < 0.0:
            bits |= registers.ST_DIRECTION_CW
        if snap.mode != 'idle' and not snap.latched:
            bits |= registers.ST_COMMUTATING
        return bits

    def _block(self, block_id: int) -> bytes | None:
        block = BLOCKS.get(block_id)
        if block is None:
            return None
        return block.pack(self._values(block_id))

    def _values(self, block_id: int) -> dict[str, float]:
        snap = self._snapshot
        if block_id == blocks.STANDARD:
            if snap.mode == 'pwm':  # the setpoint is the duty itself, in counts
                duty = setpoint = round(setpoint_from_si('pwm', snap.command))
            else:
                fmt = Q10_22 if snap.mode == 'torque' else Q14_18
                setpoint = fmt.raw(setpoint_from_si(snap.mode, snap.command))
                duty = 0  # the current and speed loops' duty is not modelled
            current_ma = snap.current_a * 1e3
            target_ma = snap.command * 1e3 if snap.mode == 'current' else current_ma
            return {'status': self.status_register(), 'fault': self.fault_register(),
                    'mode': MODE_CODES.get(snap.mode, 0), 'setpoint': setpoint, 'pwm_duty': duty,
                    'current_target_ma': target_ma, 'current_ma': current_ma,
                    'speed_rpm': snap.speed_rad_s / registers.RPM}
        if block_id == blocks.TEMPERATURES:
            ambient = NTC_CONSTANTS.counts(snap.ambient_c)
            return {'dcdc': ambient, 'enclosure': ambient, 'motor_driver': ambient,
                    'motor': NTC_CONSTANTS.counts(snap.temperature_c)}
        if block_id == blocks.VOLTAGES:
            return {**NOMINAL_RAILS_V, 'v30': snap.bus_voltage_v}
        if block_id == blocks.CURRENTS:
            bus = snap.bus_voltage_v
            return {'i30v': snap.bus_power_w / bus if bus > 0.0 else 0.0}
        if block_id == blocks.DIAG_GENERAL:
            return {'uptime_s': snap.time_s, 'revolutions': snap.revolutions}
        if block_id == blocks.DIAG_SCIA:
            c = self.counters
            return {'bytes_received': c.bytes_received, 'bytes_sent': c.bytes_sent,
                    'frames_received': c.frames_received, 'frames_discarded': c.frames_discarded}
        return {}  # EDAC (no SEUs are modelled) and port B (one line): zeros

