"""The wheel's NSP side (rw_ros.nsp.device) over a stand-in port that keeps a WheelConfig and
validates with the wheel's one parameter table, driven by the tests' client (nsp_helpers)."""

from __future__ import annotations

import math
import struct
import threading

import pytest
from nsp_helpers import Port, crc, escape, frame, q, setpoint, standard, unframe

from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.nsp.blocks import NTC_CONSTANTS
from rw_ros.nsp.device import Device, Snapshot

RPM = 2 * math.pi / 60


def ask(dev: Device, raw: bytes) -> list[bytes]:
    """Bodies (without CRC) of the replies to raw bytes."""
    return [b for ex in dev.receive(raw) for b in unframe(ex.reply)]


def one(dev: Device, code: int, data: bytes = b'', dest: int = 0x01) -> tuple[int, bytes]:
    """(ctrl, data) of the one reply to a request."""
    (reply,) = ask(dev, frame(dest, code, data))
    assert reply[:2] == bytes((0x11, dest))
    return reply[2], reply[3:]


@pytest.fixture
def wheel() -> tuple[Device, Port]:
    port = Port()
    return Device(1, port), port


def test_ping(wheel: tuple[Device, Port]) -> None:
    dev, _ = wheel
    ctrl, data = one(dev, 0x00)
    assert ctrl == 0xA0 and len(data) == 5 and data[1] == 1  # serial number: the address
    ctrl, _ = one(dev, 0x00, dest=0x81)  # the redundant port's address
    assert ctrl == 0xA0


def test_a_request_without_poll_is_executed_unanswered(wheel: tuple[Device, Port]) -> None:
    dev, port = wheel
    assert ask(dev, frame(0x01, 0x08, b'\x02' + setpoint(100.0, 18), poll=False)) == []
    assert port.commands == [('speed', pytest.approx(100.0 * RPM))]


@pytest.mark.parametrize(('register', 'value', 'frac', 'mode', 'si'), [
    (0x01, 1000.0, 18, 'current', 1.0),
    (0x02, -1500.0, 18, 'speed', -1500.0 * RPM),
    (0x04, 12.5, 22, 'torque', 0.0125),
    (0x00, 0.0, 18, 'idle', 0.0),
    (0x03, 5.0, 18, 'idle', 0.0),  # any other pattern means IDLE
    (0x81, 1000.0, 18, 'current', 1.0),  # Table 12-26's example
])
def test_app_command_modes(wheel: tuple[Device, Port], register: int, value: float,
                           frac: int, mode: str, si: float) -> None:
    dev, port = wheel
    ctrl, data = one(dev, 0x08, bytes((register,)) + setpoint(value, frac))
    expected = (register & 0x80) | {'idle': 0, 'current': 1, 'speed': 2, 'torque': 4}[mode]
    assert ctrl == 0xA8 and data == bytes((expected,))
    assert port.commands == [(mode, pytest.approx(si))]


@pytest.mark.parametrize(('raw', 'duty'), [
    (255, 255 / 511), (-100, -100 / 511), (0, 0.0),
    (511, 500 / 511), (-600, -(600 & 0x1FF) / 511),  # the hard limit 97.85 %; 9 low bits
    (0x200 | 7, 7 / 511),
])
def test_pwm_is_a_duty_fraction(wheel: tuple[Device, Port], raw: int, duty: float) -> None:
    """PROTOCOL.md §5: the 9 low bits of the magnitude are the duty (511 = the full bus
    voltage), the sign the direction; no more than the ICD's hard limit of 97.85 % (500)."""
    dev, port = wheel
    assert one(dev, 0x08, b'\x08' + struct.pack('<i', raw)) == (0xA8, b'\x08')
    assert port.commands == [('pwm', pytest.approx(duty, abs=1e-15))]


def test_standard_reports_the_pwm_duty(wheel: tuple[Device, Port]) -> None:
    """In PWM mode STANDARD's mode register is PWM and the duty (counts) is the setpoint."""
    dev, _ = wheel
    dev.observe(Snapshot(mode='pwm', command=-300 / 511, current_a=0.25))
    s = standard(one(dev, 0x07, b'\x00')[1])
    assert s['mode'] == 0x08 and s['pwm'] == -300 and s['setpoint_raw'] == -300
    assert s['current_ma'] == pytest.approx(250.0, abs=2**-12)
    dev.observe(Snapshot(mode='current', command=0.25, current_a=0.25))
    assert standard(one(dev, 0x07, b'\x00')[1])['pwm'] == 0


def test_motorless_modes_are_nacked() -> None:
    dev = Device(1, Port(config=WHEEL.from_flat({'model': 'near_ideal'})))
    assert one(dev, 0x08, b'\x02' + setpoint(100, 18)) == (0x88, b'')
    assert one(dev, 0x08, b'\x08' + setpoint(100, 0)) == (0x88, b'')
    assert one(dev, 0x08, b'\x04' + setpoint(1, 22))[0] == 0xA8


@pytest.mark.parametrize(('code', 'data'), [
    (0x01, b''), (0x04, b''), (0x05, b''), (0x06, b''), (0x0C, b''), (0x1F, b''),  # reserved
    (0x00, b'\x00'), (0x02, b''), (0x03, b'\x06\x00'), (0x07, b''), (0x08, b'\x01'),
    (0x09, b'\x00'), (0x0A, b''),  # lengths that do not fit
    (0x07, b'\x08'),  # unknown block
    (0x02, b'\x10'), (0x02, b'\x31'), (0x02, b'\xa0'),  # unmapped words
])
def test_nack(wheel: tuple[Device, Port], code: int, data: bytes) -> None:
    dev, _ = wheel
    ctrl, reply = one(dev, code, data)
    assert ctrl == 0x80 | code and reply == b''
    assert dev.counters.frames_discarded == 0  # passed framing and CRC


def test_peek_reads_the_parameters_in_the_icd_formats(wheel: tuple[Device, Port]) -> None:
    dev, port = wheel
    port.config = WHEEL.from_flat({'fault.overspeed_latch_speed': 600 * RPM,
                                   'motor.speed_limit': 500 * RPM, 'motor.max_current': 2.5,
                                   'motor.torque_constant': 0.025, 'friction.coulomb': 0.002})
    peek = {a: one(dev, 0x02, bytes((a,)))[1] for a in (0x01, 0x05, 0x06, 0x07, 0x09, 0x1C,
                                                          0x1D)}
    assert q(peek[0x05], 16, False) == 36.0
    assert q(peek[0x06], 8, False) == pytest.approx(600, abs=1 / 256)
    assert q(peek[0x07], 18, False) == pytest.approx(500, abs=1e-5)
    assert q(peek[0x09], 14, False) == pytest.approx(2500, abs=1e-4)
    assert q(peek[0x1C], 8) == pytest.approx(40.0, abs=1 / 256)  # 1/K_t, mA/(mN·m)
    assert q(peek[0x1D], 6) == pytest.approx(2.0, abs=1 / 64)


def test_poke_goes_through_the_parameter_validation(wheel: tuple[Device, Port]) -> None:
    dev, port = wheel
    word = struct.pack('<I', round(3000 * 2**18))  # 3000 rpm, UQ14.18
    assert one(dev, 0x03, b'\x07' + word) == (0xA3, b'')
    assert port.config.motor.speed_limit == pytest.approx(3000 * RPM)
    assert one(dev, 0x03, b'\x09' + struct.pack('<I', 1500 << 14))[0] == 0xA3
    assert port.config.motor.max_current == pytest.approx(1.5)
    before = port.config
    # K_t of 1/0.001 mA/mN·m = 1000 N·m/A: beyond motor.torque_constant's range; 0: 1/0
    for address, raw in ((0x1C, struct.pack('<i', 256 // 1000 or 1)), (0x1C, bytes(4)),
                         (0x1D, struct.pack('<i', -64)),  # negative Coulomb friction
                         (0x00, bytes(4)), (0x05, bytes(4)), (0x40, bytes(4))):  # read-only
        assert one(dev, 0x03, bytes((address,)) + raw) == (0x83, b''), hex(address)
    assert port.config == before


def test_clear_fault_and_protection(wheel: tuple[Device, Port]) -> None:
    dev, port = wheel
    dev.observe(Snapshot(latched=True, limits=('speed',), seq=1))
    status = standard(one(dev, 0x07, b'\x00')[1])
    assert int(status['fault']) & (1 << 5) and int(status['fault']) & (1 << 6)
    assert int(status['status']) & (1 << 4)
    assert one(dev, 0x09, struct.pack('<I', 1 << 6)) == (0xA9, b'')
    fault = int(standard(one(dev, 0x07, b'\x00')[1])['fault'])
    assert fault & (1 << 5) and not fault & (1 << 6) and port.cleared == 0
    assert one(dev, 0x09, struct.pack('<I', 1 << 5))[0] == 0xA9
    assert port.cleared == 1 and not int(standard(one(dev, 0x07, b'\x00')[1])['fault']) & 32
    assert one(dev, 0x0A, struct.pack('<I', 0b10101)) == (0xAA, b'')
    assert (int(standard(one(dev, 0x07, b'\x00')[1])['status']) >> 17) & 0x1F == 0b10101


def test_standard_from_the_snapshot(wheel: tuple[Device, Port]) -> None:
    dev, _ = wheel
    dev.observe(Snapshot(speed_rad_s=-1000 * RPM, current_a=-0.75, mode='speed',
                         command=-1000 * RPM, seq=3))
    s = standard(one(dev, 0x07, b'\x00')[1])
    assert s['speed_rpm'] == pytest.approx(-1000, abs=1 / 256)
    assert s['current_ma'] == pytest.approx(-750, abs=1 / 4096)
    assert s['current_target_ma'] == -750 and s['mode'] == 2
    assert s['setpoint_raw'] == round(-1000 * 2**18)
    assert int(s['status']) & (1 << 8) and int(s['status']) & 1  # CW, boot done


def test_other_blocks(wheel: tuple[Device, Port]) -> None:
    dev, _ = wheel
    dev.observe(Snapshot(time_s=12.3, temperature_c=45.0, ambient_c=20.0, bus_voltage_v=28.0,
                         bus_power_w=14.0, revolutions=7, seq=1))
    temps = one(dev, 0x07, b'\x01')[1]
    motor = struct.unpack('<4H', temps)[3]
    assert NTC_CONSTANTS.temperature_c(motor) == pytest.approx(45.0, abs=0.2)
    volts = one(dev, 0x07, b'\x02')[1]
    assert len(volts) == 24 and q(volts[16:20], 16, False) == pytest.approx(28.0)
    amps = one(dev, 0x07, b'\x03')[1]
    assert q(amps[20:24], 16) == pytest.approx(0.5, abs=1e-4)  # 14 W / 28 V, in A
    general = one(dev, 0x07, b'\x04')[1]
    assert q(general[0:4], 2, False) == 12.25 and q(general[4:8], 0, False) == 7
    assert one(dev, 0x07, b'\x05')[1] == bytes(20) and one(dev, 0x07, b'\x07')[1] == bytes(16)


def test_malformed_frames_are_dropped_counted_and_unanswered(wheel: tuple[Device, Port]) -> None:
    dev, _ = wheel
    good = frame(0x01, 0x00)
    bad_crc = good[:-2] + bytes(((good[-2] ^ 1),)) + b'\xc0'
    body = bytes((0x01, 0x11, 0x80))
    bad_escape = b'\xc0' + body + b'\xdb\x00' + escape(struct.pack('<H', crc(body))) + b'\xc0'
    wrong_address = frame(0x02, 0x00)
    overlong = frame(0x01, 0x07, bytes(300))
    truncated = good[:4] + b'\xc0'
    garbage = b'\x55\xaa\x00 line noise'  # no FEND of its own: fails the CRC
    stream = bad_crc + bad_escape + wrong_address + overlong + truncated + garbage + good
    exchanges = dev.receive(stream)
    assert [unframe(ex.reply)[0][2] for ex in exchanges] == [0xA0]  # only the good PING
    c = dev.counters
    assert c.frames_discarded == 6 and c.bytes_received == len(stream)
    assert c.discards == {'crc': 2, 'escape': 1, 'address': 1, 'overlong': 1, 'short': 1}
    sci = one(dev, 0x07, b'\x06')[1]
    rx, tx, frames, dropped = struct.unpack('<4I', sci)
    assert (rx, frames, dropped) == (len(stream) + len(frame(0x01, 0x07, b'\x06')), 8, 6)
    assert tx == len(exchanges[0].reply)
    fault = int(standard(one(dev, 0x07, b'\x00')[1])['fault'])
    assert fault & (1 << 11) and fault & (1 << 12)  # SLIP and CRC errors on port A


def test_trip_lcl_goes_dark_until_reset(wheel: tuple[Device, Port]) -> None:
    dev, port = wheel
    assert ask(dev, frame(0x01, 0x0B)) == []
    assert port.commands == [('idle', 0.0)]
    assert ask(dev, frame(0x01, 0x00)) == []
    dev.reset()
    assert one(dev, 0x00)[0] == 0xA0


def test_observe_does_not_wait_on_a_poke() -> None:
    """A POKE's parameter set runs outside the device's lock: the physics thread's observe()
    completes while the set is in progress (it blocked until the set returned before)."""
    observed = threading.Event()

    class SlowPort(Port):
        def set_parameter(self, name: str, value: float) -> str | None:
            physics = threading.Thread(target=dev.observe, args=(Snapshot(seq=7),))
            physics.start()
            physics.join(timeout=10.0)  # a deadlock guard, not a timing: it returns at once
            if not physics.is_alive():
                observed.set()
            return super().set_parameter(name, value)

    dev = Device(1, SlowPort())
    word = struct.pack('<I', round(3000 * 2**18))
    assert one(dev, 0x03, b'\x07' + word) == (0xA3, b'')
    assert observed.is_set()


def test_nothing_after_trip_lcl_is_answered_in_the_same_read(wheel: tuple[Device, Port]) -> None:
    """TRIP-LCL then PING in one chunk of bytes: the wheel is dark from the TRIP on."""
    dev, port = wheel
    assert ask(dev, frame(0x01, 0x0B) + frame(0x01, 0x00)) == []
    assert dev.dark and port.commands == [('idle', 0.0)]
    dev.reset()
    assert one(dev, 0x00)[0] == 0xA0
