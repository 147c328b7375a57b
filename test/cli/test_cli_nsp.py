"""`rw-ros nsp` against a Device on a pty (the stand-in wheel of nsp_helpers): every action,
its decoded output with units, and the exit status of a NACK and of no reply."""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

import pytest
from nsp_helpers import Port

from rw_ros.cli import main
from rw_ros.nsp.device import Device, Snapshot
from rw_ros.nsp.link import LinkThread, open_line

RPM = 2 * math.pi / 60


@pytest.fixture
def wheel(tmp_path: Path) -> Iterator[tuple[str, Device, Port]]:
    path = tmp_path / 'rw1'
    port = Port()
    device = Device(1, port)
    link = LinkThread(open_line(str(path), 460800), device, 460800, 0.0)
    link.start()
    try:
        yield str(path), device, port
    finally:
        link.stop()


def nsp(capsys: pytest.CaptureFixture, path: str, *argv: str) -> tuple[int, str]:
    status = main(['nsp', '--device', path, '--timeout', '5', *argv])
    return status, capsys.readouterr().out


def test_ping(wheel: tuple, capsys: pytest.CaptureFixture) -> None:
    status, out = nsp(capsys, wheel[0], 'ping')
    assert status == 0 and 'serial_number = 1' in out and 'firmware = 0.1.0' in out


def test_command_and_standard_telemetry(wheel: tuple, capsys: pytest.CaptureFixture) -> None:
    path, device, port = wheel
    status, out = nsp(capsys, path, 'command', 'speed', '1500')
    assert status == 0 and 'mode_register = 0x02 (speed)' in out
    assert port.commands == [('speed', pytest.approx(1500 * RPM))]
    device.observe(Snapshot(speed_rad_s=1200 * RPM, current_a=0.5, mode='speed',
                            command=1500 * RPM, seq=1))
    status, out = nsp(capsys, path, 'telemetry', '0')
    assert status == 0
    assert 'speed_rpm = 1200 rpm' in out and 'current_ma = 500 mA' in out
    assert 'mode_name = speed' in out and 'setpoint_value = 1500 rpm' in out


def test_temperatures_are_shown_in_celsius(wheel: tuple, capsys: pytest.CaptureFixture) -> None:
    path, device, _ = wheel
    device.observe(Snapshot(temperature_c=40.0, seq=1))
    status, out = nsp(capsys, path, 'telemetry', '1')
    assert status == 0
    motor = next(line for line in out.splitlines() if line.startswith('motor ='))
    assert 'counts (40.0' in motor or 'counts (39.9' in motor


def test_peek_poke_and_refusals(wheel: tuple, capsys: pytest.CaptureFixture) -> None:
    path, _, port = wheel
    assert nsp(capsys, path, 'poke', '0x07', '4000')[0] == 0
    assert port.config.motor.speed_limit == pytest.approx(4000 * RPM)
    status, out = nsp(capsys, path, 'peek', '0x07')
    assert status == 0 and '(active speed limit: 4000 rpm)' in out
    status, out = nsp(capsys, path, 'poke', '0x09', '-5')
    assert status == 0  # saturated at 0 (unsigned): a disabled current limit, accepted
    status, out = nsp(capsys, path, 'poke', '0x1D', '-5')
    assert status == 1 and 'NACK' in out  # negative friction: refused by the parameter's range
    status, out = nsp(capsys, path, 'peek', '0x40')
    assert status == 1 and 'NACK' in out


def test_clear_fault(wheel: tuple, capsys: pytest.CaptureFixture) -> None:
    path, device, port = wheel
    device.observe(Snapshot(latched=True, seq=1))
    assert nsp(capsys, path, 'clear-fault', '0x20') == (0, 'ACK\n')
    assert port.cleared == 1


def test_no_reply_and_usage_errors(wheel: tuple, tmp_path: Path,
                                   capsys: pytest.CaptureFixture) -> None:
    status = main(['nsp', '--device', wheel[0], '--address', '2', '--timeout', '0.2', 'ping'])
    assert status == 1 and 'no reply from 0x02' in capsys.readouterr().out
    assert main(['nsp', '--device', str(tmp_path / 'none'), 'ping']) == 2
    assert 'cannot open' in capsys.readouterr().err
    assert main(['nsp', '--device', wheel[0], 'poke', '0x40', '1']) == 2
    assert 'not a mapped word' in capsys.readouterr().err
