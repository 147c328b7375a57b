"""wheel_node over NSP (issue 21): a client written from PROTOCOL.md (test/nsp_helpers.py)
drives a real wheel_node through the pty it links at nsp.device, on a /clock the test holds.

While the clock stands still the wheel's state stands still, so a telemetry block and the topics
are compared at the same instant: the test waits until the probe has heard the status of the
held time, then asks for the block.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import serial
from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import (
    WAIT_S,
    HeldClock,
    Probe,
    WheelProcess,
    status_values,
    wait_for,
    write_params,
)
from nsp_helpers import crc, escape, frame, q, setpoint, standard, unframe
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import UInt8MultiArray

from rw_ros.interface.telemetry import stamp_ns

NS = '/t_nsp'
FQN = f'{NS}/wheel_node'
RPM = 2 * math.pi / 60
AMBIENT_C = 25.0  # thermal on, the bearing starting warmer: the motor's thermistor stands out


class Driver:
    """The flight driver's side of the line: one request, its reply (bodies without CRC)."""

    def __init__(self, path: Path) -> None:
        self.port = serial.Serial(str(path), 460800, timeout=0.05)
        self.sent = 0

    def close(self) -> None:
        self.port.close()

    def write(self, raw: bytes) -> None:
        self.port.write(raw)

    def ask(self, code: int, data: bytes = b'', timeout: float = WAIT_S) -> tuple[int, bytes]:
        """(ctrl, data) of the reply to one polled request to address 1."""
        self.port.write(frame(0x01, code, data))
        self.sent += 1
        got = b''
        deadline = time.monotonic() + timeout
        while got.count(b'\xc0') < 2 and time.monotonic() < deadline:
            got += self.port.read(max(1, self.port.in_waiting))
        assert got.count(b'\xc0') == 2, f'no reply to 0x{code:02X}: {got.hex(" ")}'
        (body,) = unframe(got)
        assert body[:2] == bytes((0x11, 0x01)), body.hex(' ')
        return body[2], body[3:]

    def standard(self) -> dict[str, float]:
        ctrl, data = self.ask(0x07, b'\x00')
        assert ctrl == 0xA7
        return standard(data)

    def counters(self) -> tuple[int, ...]:
        ctrl, data = self.ask(0x07, b'\x06')
        assert ctrl == 0xA7
        return struct.unpack('<4I', data)


@pytest.fixture(scope='module')
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict]:
    tmp = tmp_path_factory.mktemp('nsp')
    path = tmp / 'rw1'
    params = write_params(tmp, 'wheel.yaml', {
        'nsp.device': str(path), 'nsp.frames': True, 'nsp.turnaround': 0.0,
        'thermal.enable': True, 'thermal.ambient_temperature_c': AMBIENT_C,
        'thermal.initial_temperature_c': 60.0, 'thermal.heat_capacity': 1e4})
    probe = Probe('test_wheel_node_nsp_probe')
    topics = {'status': probe.collect(f'{NS}/status', DiagnosticArray),
              'joint': probe.collect(f'{NS}/joint_states', JointState),
              'temperature': probe.collect(f'{NS}/temperature', Temperature),
              'diag': probe.collect('/diagnostics', DiagnosticArray),
              'frames': probe.collect(f'{NS}/nsp/frames', UInt8MultiArray)}
    clock = HeldClock(probe)
    proc = WheelProcess(['--params-file', str(params), '-r', f'__ns:={NS}',
                         '-p', 'use_sim_time:=true'], tmp / 'node.log')
    driver = None
    try:
        assert wait_for(lambda: clock.subscribers() >= 1 and all(
            t.matched() for t in topics.values()) and path.is_symlink()), proc.output()
        probe.known_to(FQN)
        assert clock.hold(topics['status'].snapshot), proc.output()
        driver = Driver(path)
        yield {'probe': probe, 'proc': proc, 'clock': clock, 'topics': topics,
               'driver': driver, 'path': path}
    finally:
        if driver is not None:
            driver.close()
        clock.stop()
        assert proc.stop() == 0, proc.output()
        probe.close()
    assert not path.is_symlink(), 'the link outlived the node'


def settle(w: dict, seconds: float) -> dict[str, str]:
    """Advance the held clock, then hold it until the status of that instant has been heard;
    the status's values (and `stamp_ns`)."""
    clock, status = w['clock'], w['topics']['status']
    if seconds:
        clock.advance(seconds, pace=100.0)

    def heard() -> dict[str, str] | None:
        last = status.last()
        if last is not None and stamp_ns(last) == clock.now_ns:
            return status_values(last)
        return None
    deadline = time.monotonic() + WAIT_S
    polls = 0
    while (values := heard()) is None and time.monotonic() < deadline:
        if polls % 10 == 0:
            clock.publish()  # the held time again: a best-effort tick may be lost
        polls += 1
        time.sleep(0.005)
    assert values, w['proc'].output()
    return values


def diagnostics(w: dict) -> dict[str, str]:
    """The wheel's last /diagnostics report (once a model second)."""
    ours = [m.status[0] for m in w['topics']['diag'].snapshot()
            if m.status and m.status[0].name == f'{FQN}: wheel']
    assert ours, 'no /diagnostics report yet'
    return {kv.key: kv.value for kv in ours[-1].values}


def test_ping_and_the_start_line(wheel: dict) -> None:
    ctrl, data = wheel['driver'].ask(0x00)
    assert ctrl == 0xA0 and len(data) == 5 and data[1] == 1
    assert 'NSP at address 0x01 (and 0x81)' in wheel['proc'].output()


def test_speed_command_and_telemetry_against_the_topics(wheel: dict) -> None:
    d = wheel['driver']
    ctrl, data = d.ask(0x08, b'\x02' + setpoint(600.0, 18))  # SPEED 600 rpm
    assert (ctrl, data) == (0xA8, b'\x02')
    status = settle(wheel, 1.0)
    s = d.standard()
    joint = wheel['topics']['joint'].last()
    assert stamp_ns(joint) == wheel['clock'].now_ns
    assert status['mode'] == 'speed' and s['mode'] == 2
    assert s['setpoint_raw'] == 600 * 2**18
    assert s['speed_rpm'] == pytest.approx(joint.velocity[0] / RPM, abs=1 / 256)
    assert s['speed_rpm'] > 100.0  # it moved towards 600 rpm
    assert s['current_ma'] == pytest.approx(float(status['current_a']) * 1e3, abs=1 / 4096)
    assert d.ask(0x07, b'\x04')[1][:4] == struct.pack('<I', round(
        (wheel['clock'].now_ns - 1_000 * 10**9) * 1e-9 * 4))  # uptime, quarter seconds
    volts = d.ask(0x07, b'\x02')[1]
    assert q(volts[16:20], 16, False) == pytest.approx(float(status['bus_voltage_v']),
                                                        abs=2**-16)
    temps = d.ask(0x07, b'\x01')[1]
    assert len(temps) == 8 and all(0 < c < 4096 for c in struct.unpack('<4H', temps))
    assert diagnostics(wheel)['command_link'] == 'nsp'


def test_a_topic_command_then_selects_the_mode(wheel: dict) -> None:
    probe, d = wheel['probe'], wheel['driver']
    pub = probe.publisher(f'{NS}/cmd/torque')
    probe.handshake(pub)
    before = len(wheel['topics']['status'].snapshot())

    def torque_mode() -> bool:
        probe.send(f'{NS}/cmd/torque', 0.0)
        wheel['clock'].advance(0.01, pace=20.0)
        return any(status_values(m)['mode'] == 'torque'
                   for m in wheel['topics']['status'].snapshot()[before:])
    assert wait_for(torque_mode), wheel['proc'].output()
    settle(wheel, 1.0)
    assert d.standard()['mode'] == 4
    assert diagnostics(wheel)['command_link'] == 'topics'
    assert d.ask(0x08, b'\x00' + bytes(4)) == (0xA8, b'\x00')  # IDLE from NSP
    settle(wheel, 1.0)
    assert d.standard()['mode'] == 0 and diagnostics(wheel)['command_link'] == 'nsp'


def test_peek_and_poke_are_parameters(wheel: dict) -> None:
    d, probe = wheel['driver'], wheel['probe']
    assert d.ask(0x03, b'\x07' + struct.pack('<I', 4000 << 18)) == (0xA3, b'')
    (value,) = probe.get_parameters(FQN, ['motor.speed_limit'])
    assert value.double_value == pytest.approx(4000 * RPM)
    assert q(d.ask(0x02, b'\x07')[1], 18, False) == pytest.approx(4000, abs=1e-4)
    # 2000 N·m of Coulomb friction: beyond friction.coulomb's range; refused, unchanged
    assert d.ask(0x03, b'\x1d' + struct.pack('<i', 2_000_000 * 64)) == (0x83, b'')
    (coulomb,) = probe.get_parameters(FQN, ['friction.coulomb'])
    assert coulomb.double_value == 0.0
    assert d.ask(0x03, b'\x00' + bytes(4)) == (0x83, b'')  # the serial number: read-only


def test_overspeed_latch_and_clear(wheel: dict) -> None:
    d = wheel['driver']
    d.ask(0x08, b'\x02' + setpoint(600.0, 18))
    settle(wheel, 2.0)
    assert d.ask(0x03, b'\x06' + struct.pack('<I', 100 << 8))[0] == 0xA3  # trip at 100 rpm
    status = settle(wheel, 0.5)
    assert 'overspeed_latch' in status['faults'] and status['mode'] == 'idle', status
    s = d.standard()
    assert int(s['fault']) & (1 << 5) and not int(s['status']) & (1 << 9)  # not commutating
    assert d.ask(0x03, b'\x06' + bytes(4))[0] == 0xA3  # the threshold off again
    assert d.ask(0x09, struct.pack('<I', 1 << 5)) == (0xA9, b'')
    assert not int(d.standard()['fault']) & (1 << 5)
    status = settle(wheel, 0.1)
    assert 'overspeed_latch' not in status['faults'], status
    assert not int(d.standard()['fault']) & (1 << 5)


def test_every_other_command(wheel: dict) -> None:
    d = wheel['driver']
    for code in (0x01, 0x04, 0x05, 0x06, 0x0C, 0x1F):
        assert d.ask(code) == (0x80 | code, b'')
    assert d.ask(0x07, b'\x09') == (0x87, b'')  # no block 9
    assert d.ask(0x08, b'\x08' + bytes(4)) == (0xA8, b'\x08')  # PWM, duty 0
    assert d.ask(0x08, b'\x00' + bytes(4)) == (0xA8, b'\x00')  # IDLE again
    assert d.ask(0x0A, struct.pack('<I', 0b00011)) == (0xAA, b'')
    assert (int(d.standard()['status']) >> 17) & 0x1F == 0b00011
    assert d.ask(0x0A, bytes(4)) == (0xAA, b'')


def ntc_counts(temperature_c: float) -> float:
    """The 12-bit count of rw_ros's thermistor (README: 10 kΩ NTC, β 3950 K, Rs 10 kΩ in
    series, Rp 1 MΩ in parallel), unrounded: R(T) = R25 e^(β(1/T − 1/T25)), R ∥ Rp over Rs."""
    r = 10e3 * math.exp(3950.0 * (1.0 / (temperature_c + 273.15) - 1.0 / 298.15))
    r_par = r * 1e6 / (r + 1e6)
    return 4096.0 * r_par / (10e3 + r_par)


def test_temperatures_block_against_the_temperature_topic(wheel: dict) -> None:
    """Block 0x01 at a held instant: the motor's count is the bearing temperature the
    `temperature` topic carries (rounded to a count), the other three the ambient's."""
    d = wheel['driver']
    settle(wheel, 0.1)
    temperature = wheel['topics']['temperature'].last()
    assert stamp_ns(temperature) == wheel['clock'].now_ns
    ctrl, data = d.ask(0x07, b'\x01')
    assert ctrl == 0xA7 and len(data) == 8
    dcdc, enclosure, driver, motor = struct.unpack('<4H', data)
    assert abs(motor - ntc_counts(temperature.temperature)) <= 0.5
    assert temperature.temperature > AMBIENT_C + 10.0  # the bearing is warmer: distinct counts
    assert dcdc == enclosure == driver and abs(dcdc - ntc_counts(AMBIENT_C)) <= 0.5
    assert motor < dcdc  # an NTC: warmer reads fewer counts


def test_currents_block_against_the_bus(wheel: dict) -> None:
    """Block 0x03: the 30 V rail's current (Q16.16 A) is the bus power over the bus voltage
    that `status` shows at the same instant; the other rails (not modelled) read 0 mA."""
    d = wheel['driver']
    assert d.ask(0x08, b'\x01' + setpoint(300.0, 18))[0] == 0xA8  # some power to see
    status = settle(wheel, 0.2)
    ctrl, data = d.ask(0x07, b'\x03')
    assert ctrl == 0xA7 and len(data) == 24
    assert data[:20] == bytes(20)
    i30 = q(data[20:24], 16)
    bus_a = float(status['bus_power_w']) / float(status['bus_voltage_v'])
    assert bus_a > 0.0 and i30 == pytest.approx(bus_a, abs=2**-16)
    assert d.ask(0x08, b'\x00' + bytes(4))[0] == 0xA8


def test_edac_and_port_b_blocks_are_zeros(wheel: dict) -> None:
    """Blocks 0x05 (DIAG-EDAC: no SEUs are modelled) and 0x07 (DIAG-SCIB: one line, frames at
    address + 0x80 count on port A) read zeros, as the README says, while port A's block
    0x06 has counted this module's traffic."""
    d = wheel['driver']
    assert d.ask(0x07, b'\x05') == (0xA7, bytes(20))
    assert d.ask(0x07, b'\x07') == (0xA7, bytes(16))
    assert all(d.counters()[:3])  # bytes in and out, frames (none discarded yet)


def test_current_command_against_the_status(wheel: dict) -> None:
    """CURRENT 250 mA (Q14.18) through the pty: the wheel's status shows mode current, the
    command and the current (the driver settles at once, no limit binds); STANDARD has the
    same in its fixed-point formats."""
    d = wheel['driver']
    assert d.ask(0x08, b'\x01' + setpoint(250.0, 18)) == (0xA8, b'\x01')
    status = settle(wheel, 0.5)
    assert status['mode'] == 'current' and status['command_link'] == 'nsp'
    assert float(status['command']) == 0.25 and float(status['current_a']) == 0.25
    s = d.standard()
    assert s['mode'] == 1 and s['setpoint_raw'] == 250 * 2**18
    assert s['current_target_ma'] == 250.0
    assert s['current_ma'] == pytest.approx(float(status['current_a']) * 1e3, abs=2**-12)
    assert d.ask(0x08, b'\x00' + bytes(4))[0] == 0xA8


def test_pwm_command_drives_the_winding(wheel: dict) -> None:
    """PWM 40 counts (of 511) through the pty: mode pwm, the duty as the command, the current
    (d V_bus − K_e ω)/R (the defaults K_e = 0.029 V·s/rad, R = 1 Ω; ω of the step's start:
    within a step's speed change, well under a mA here), STANDARD's mode PWM and its duty."""
    d = wheel['driver']
    assert d.ask(0x08, b'\x08' + struct.pack('<i', 40)) == (0xA8, b'\x08')
    status = settle(wheel, 0.5)
    duty = 40 / 511
    assert status['mode'] == 'pwm'
    assert float(status['command']) == pytest.approx(duty, rel=1e-15)
    volts, w = float(status['bus_voltage_v']), float(status['speed_rad_s'])
    assert w > 0.5  # it spun up
    assert float(status['current_a']) == pytest.approx((duty * volts - 0.029 * w) / 1.0,
                                                       abs=1e-4)
    s = d.standard()
    assert s['mode'] == 8 and s['pwm'] == 40 and s['setpoint_raw'] == 40
    assert d.ask(0x08, b'\x00' + bytes(4))[0] == 0xA8


def test_status_shows_the_link_and_the_nsp_counters(wheel: dict) -> None:
    """The per-cycle `status` ends with command_link and the counters block 0x06 has: at a
    held instant, the block then adds only its own request (its bytes, one frame)."""
    d = wheel['driver']
    assert d.ask(0x08, b'\x00' + bytes(4))[0] == 0xA8
    status = settle(wheel, 0.01)
    assert status['command_link'] == 'nsp'
    rx, _, frames, dropped = d.counters()
    assert rx == int(status['nsp_bytes_received']) + len(frame(0x01, 0x07, b'\x06'))
    assert frames == int(status['nsp_frames_received']) + 1
    assert dropped == int(status['nsp_frames_discarded'])
    keys = [kv.key for kv in wheel['topics']['status'].last().status[0].values]
    assert keys[-4:] == ['command_link', 'nsp_bytes_received', 'nsp_frames_received',
                         'nsp_frames_discarded']


def test_malformed_frames_are_dropped_and_counted(wheel: dict) -> None:
    d = wheel['driver']
    rx0, _, frames0, dropped0 = d.counters()
    good = frame(0x01, 0x00)
    body = bytes((0x01, 0x11, 0x80))
    bad = (good[:-2] + bytes((good[-2] ^ 0x40,)) + b'\xc0'  # bad CRC
           + b'\xc0' + body + b'\xdb\x01' + escape(struct.pack('<H', crc(body))) + b'\xc0'
           + frame(0x03, 0x00)  # another wheel's address
           + frame(0x01, 0x07, bytes(300))  # over-long
           + good[:4] + b'\xc0'  # truncated
           + b'\x55\xaa line noise')  # garbage up to the next FEND
    d.write(bad)
    ctrl, _ = d.ask(0x00)  # the first reply on the line is the PING's: none to the bad ones
    assert ctrl == 0xA0
    rx, _, frames, dropped = d.counters()
    assert dropped - dropped0 == 6 and frames - frames0 == 6 + 2  # the PING and this request
    assert rx - rx0 == len(bad) + len(good) + len(frame(0x01, 0x07, b'\x06'))
    fault = int(d.standard()['fault'])
    assert fault & (1 << 11) and fault & (1 << 12)  # SLIP and CRC errors, port A
    assert d.ask(0x09, struct.pack('<I', 0b111 << 10))[0] == 0xA9
    assert not int(d.standard()['fault']) & (0b111 << 10)
    settle(wheel, 1.0)
    diag = diagnostics(wheel)
    assert int(diag['nsp_frames_discarded']) >= 6
    assert 'crc=' in diag['nsp_discards'] and 'escape=1' in diag['nsp_discards']


def test_frames_are_published_with_their_direction(wheel: dict) -> None:
    frames = wheel['topics']['frames']
    before = len(frames.snapshot())
    wheel['driver'].ask(0x00)

    def both() -> list | None:
        got = frames.snapshot()[before:]
        return got if {m.layout.dim[0].label for m in got} >= {'rx', 'tx'} else None
    got = wait_for(both)
    assert got, 'no rx and tx on nsp/frames'
    rx = b''.join(bytes(m.data) for m in got if m.layout.dim[0].label == 'rx')
    tx = [bytes(m.data) for m in got if m.layout.dim[0].label == 'tx']
    assert rx == frame(0x01, 0x00) and unframe(tx[0])[0][2] == 0xA0


def test_the_driver_closes_and_reopens_the_port(wheel: dict) -> None:
    wheel['driver'].close()
    for _ in range(3):
        again = Driver(wheel['path'])
        try:
            assert again.ask(0x00)[0] == 0xA0
        finally:
            again.close()
    wheel['driver'] = Driver(wheel['path'])


def test_a_flight_driver_loop_at_10_hz_closes_a_speed_loop(wheel: dict) -> None:
    """Every 0.1 s of model time: a TORQUE command from the driver's own PI on the last
    STANDARD speed, then STANDARD; 60 s of model time, no frame lost."""
    d = wheel['driver']
    d.ask(0x08, b'\x00' + bytes(4))
    _, _, frames0, dropped0 = d.counters()
    target_rpm, integral, kp, ki = 200.0, 0.0, 0.02, 0.005  # N·m per rad/s, per rad
    speed = d.standard()['speed_rpm']
    for _ in range(600):
        error = (target_rpm - speed) * RPM
        torque_nm = kp * error + ki * integral
        if abs(torque_nm) < 0.05:  # anti-windup: integrate only while not saturated
            integral += error * 0.1
        torque_mnm = max(-50.0, min(50.0, 1e3 * torque_nm))
        assert d.ask(0x08, b'\x04' + setpoint(torque_mnm, 22))[0] == 0xA8
        settle(wheel, 0.1)
        speed = d.standard()['speed_rpm']
    assert speed == pytest.approx(target_rpm, abs=2.0)
    _, _, frames, dropped = d.counters()
    assert frames - frames0 == 2 * 600 + 2 and dropped == dropped0


def test_trip_lcl_goes_dark_until_reset(wheel: dict) -> None:
    d, probe = wheel['driver'], wheel['probe']
    d.write(frame(0x01, 0x0B))
    # handshake: the TRIP-LCL's idle reaches the wheel once the link's thread has read it
    assert wait_for(lambda: settle(wheel, 0.01)['mode'] == 'idle'), wheel['proc'].output()
    with pytest.raises(AssertionError, match='no reply'):
        d.ask(0x00, timeout=0.5)  # dark: nothing comes back
    assert probe.reset(FQN).success
    assert d.ask(0x00)[0] == 0xA0


def test_a_device_path_that_is_not_a_tty_refuses_to_start(tmp_path: Path) -> None:
    (tmp_path / 'plain').write_text('')
    params = write_params(tmp_path, 'w.yaml', {'nsp.device': str(tmp_path / 'plain')})
    proc = WheelProcess(['--params-file', str(params), '-r', '__ns:=/t_nsp_bad'],
                        tmp_path / 'bad.log')
    assert proc.wait() == 1
    assert 'nsp.device' in proc.output() and 'not a serial device' in proc.output()
