"""`rw-ros nsp`: a small NSP client for people and scripts, against a device path (a wheel_node's
nsp.device link, or a serial port to a wheel), printing decoded fields with their units."""

from __future__ import annotations

import argparse
import struct
from typing import Any

from rw_ros.cli.common import error

ACTIONS = ('ping', 'telemetry', 'command', 'peek', 'poke', 'clear-fault')
MODE_NAMES = ('idle', 'current', 'speed', 'torque', 'pwm')


def _int(text: str) -> int:
    """An integer in decimal or with a 0x/0b prefix."""
    return int(text, 0)


def add_parser(commands: Any) -> None:
    """Add `nsp` to the subparsers `commands`."""
    nsp = commands.add_parser(
        'nsp', help='talk NSP (the NRWA-T6 wheel protocol) to a wheel_node or a wheel',
        description='Send one NSP request to the wheel at --device (a wheel_node\'s nsp.device '
        'path, or a serial port) and print the decoded reply with units. Exit status 1 on a '
        'NACK or no reply.')
    nsp.add_argument('--device', required=True, metavar='PATH', help='the line: a pty link or '
                     'a serial device')
    nsp.add_argument('--address', type=_int, default=1, metavar='N',
                     help='the wheel\'s address, 1-7 (+0x80: the redundant port; default 1)')
    nsp.add_argument('--baud', type=int, default=460800, help='baud rate (default 460800)')
    nsp.add_argument('--timeout', type=float, default=1.0, metavar='S',
                     help='how long to wait for the reply (default 1 s)')
    actions = nsp.add_subparsers(dest='action', metavar='ACTION', required=True)
    actions.add_parser('ping', help='device type, serial number and firmware version')
    tel = actions.add_parser('telemetry', help='one APPLICATION-TELEMETRY block')
    tel.add_argument('block', type=_int, metavar='BLOCK', help='block id 0-7 (0: STANDARD)')
    cmd = actions.add_parser('command', help='APPLICATION-COMMAND: select a mode')
    cmd.add_argument('mode', choices=MODE_NAMES, metavar='MODE', help=', '.join(MODE_NAMES))
    cmd.add_argument('value', type=float, metavar='VALUE',
                     help='setpoint: mA (current), rpm (speed), mN·m (torque), duty (pwm)')
    peek = actions.add_parser('peek', help='read one word of the memory map')
    peek.add_argument('address_', type=_int, metavar='ADDR', help='word address, e.g. 0x07')
    poke = actions.add_parser('poke', help='write one word of the memory map')
    poke.add_argument('address_', type=_int, metavar='ADDR', help='word address, e.g. 0x07')
    poke.add_argument('value', type=float, metavar='VALUE', help='in the word\'s unit '
                      '(peek shows it), e.g. rpm for 0x07')
    clear = actions.add_parser('clear-fault', help='clear latched fault bits')
    clear.add_argument('mask', type=_int, metavar='MASK', help='bits to clear, e.g. 0x20')
    nsp.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    """`rw-ros nsp` with parsed arguments; the exit status (1: NACK or no reply)."""
    from rw_ros.nsp.client import Client, NspError

    try:
        request = _request(args)
    except ValueError as exc:
        return error('nsp', exc)
    try:
        client = Client(args.device, args.address, args.baud, args.timeout)
    except (OSError, ValueError) as exc:  # pyserial's SerialException is an OSError
        return error('nsp', f'cannot open {args.device!r}: {exc}')
    try:
        reply = client.exchange(*request)
    except NspError as exc:
        print(f'rw-ros nsp: {exc}')
        return 1
    finally:
        client.close()
    for line in _describe(args, reply.data):
        print(line)
    return 0


def _request(args: argparse.Namespace) -> tuple[int, bytes]:
    """(command code, data) of the action."""
    from rw_ros.nsp import message
    from rw_ros.nsp.fixed import Q10_22, Q14_18
    from rw_ros.nsp.memory import memory_map
    from rw_ros.nsp.registers import MODE_CODES

    if args.action == 'ping':
        return message.PING, b''
    if args.action == 'telemetry':
        return message.APP_TELEMETRY, bytes((_byte(args.block, 'BLOCK'),))
    if args.action == 'command':
        if args.mode == 'pwm':
            raw = max(-511, min(511, round(args.value)))
            value = struct.pack('<i', raw)
        else:
            value = (Q10_22 if args.mode == 'torque' else Q14_18).pack(args.value)
        return message.APP_COMMAND, bytes((MODE_CODES[args.mode],)) + value
    if args.action == 'peek':
        return message.PEEK, bytes((_byte(args.address_, 'ADDR'),))
    if args.action == 'poke':
        word = memory_map(0).get(args.address_)
        if word is None:
            raise ValueError(f'ADDR 0x{args.address_:02X}: not a mapped word')
        return message.POKE, bytes((args.address_,)) + word.fmt.pack(args.value)
    return message.CLEAR_FAULT, struct.pack('<I', args.mask & 0xFFFFFFFF)


def _byte(value: int, what: str) -> int:
    if not 0 <= value <= 0xFF:
        raise ValueError(f'{what} {value}: expected 0-255')
    return value


def _describe(args: argparse.Namespace, data: bytes) -> list[str]:
    """The reply's fields, one `name = value unit` line each."""
    from rw_ros.nsp.blocks import BLOCKS, NTC_CONSTANTS, STANDARD, TEMPERATURES
    from rw_ros.nsp.memory import memory_map
    from rw_ros.nsp.registers import mode_of

    if args.action == 'ping':
        kind, serial, major, minor, patch = data
        return [f'device_type = {kind}', f'serial_number = {serial}',
                f'firmware = {major}.{minor}.{patch}']
    if args.action == 'telemetry':
        block = BLOCKS[args.block]
        values = block.unpack(data)
        lines = [f'block = 0x{block.id:02X} {block.name}']
        for f in block.fields:
            lines.append(_field_line(f.name, values[f.name], f.unit))
            if block.id == TEMPERATURES:
                lines[-1] += f' ({NTC_CONSTANTS.temperature_c(values[f.name]):.2f} °C)'
        if block.id == STANDARD:
            mode = mode_of(int(values['mode']))
            frac, unit = {'torque': (22, 'mN·m'), 'current': (18, 'mA'),
                          'speed': (18, 'rpm')}.get(mode, (18, ''))
            lines.append(f'mode_name = {mode}')
            value = values['setpoint'] / (1 << frac)
            lines.append(f'setpoint_value = {value:.6g} {unit}'.rstrip())
        return lines
    if args.action == 'command':
        return [f'mode_register = 0x{data[0]:02X} ({mode_of(data[0])})']
    if args.action == 'peek':
        word = memory_map(0).get(args.address_)
        raw = int.from_bytes(data, 'little')
        line = f'word 0x{args.address_:02X} = 0x{raw:08X}'
        if word is not None:
            line += f' ({word.name}: {word.fmt.unpack(data):.6g} {word.unit})'.replace(' )', ')')
        return [line]
    return ['ACK']


def _field_line(name: str, value: float, unit: str) -> str:
    if name in ('status', 'fault'):
        return f'{name} = 0x{int(value):08X}'
    text = f'{int(value)}' if float(value).is_integer() else f'{value:.6g}'
    return f'{name} = {text} {unit}'.rstrip()
