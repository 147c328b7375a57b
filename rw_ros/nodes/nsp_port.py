"""wheel_node's NSP link (issue 21): the NRWA-T6 protocol on a pty or a serial port, beside the
topics. A collaborator of the node, so that the node itself only hands it what it has.

`NspPort.open(node, config, command, put)` opens `nsp.device` (rw_ros.nsp.link) and serves a
`rw_ros.nsp.device.Device` on it from the link's own thread. What the device does to the wheel
goes the ways a topic or a parameter set goes: a command through the node's command path
(`command`, which also records that NSP commanded last), a POKE through `node.set_parameters`
(the node's one validation of a parameter set), CLEAR-FAULT as the `~/clear_faults` service's
input. The physics thread gives it each cycle's output (`observe`); its counters go into the
node's diagnostics (`status_items`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import MultiArrayDimension, UInt8MultiArray

from rw_ros.interface.names import NSP_FRAMES_TOPIC
from rw_ros.model.wheel import Output, Wheel
from rw_ros.model.wheel.inputs import ClearFaultsInput, Input
from rw_ros.model.wheel.parameters import WheelConfig
from rw_ros.nodes.conversions import NSP_STATUS_KEYS
from rw_ros.nsp.device import Device, Snapshot
from rw_ros.nsp.link import LinkThread, open_line

_TWO_PI = 2.0 * math.pi


class NspPort:
    """The NSP line of one wheel_node, and the Device it serves (see the module docstring)."""

    def __init__(self, node: Node, config: WheelConfig, command: Callable[[str, float], None],
                 put: Callable[[Input], None]) -> None:
        n = config.nsp
        self._node = node
        self._command = command
        self._put = put
        self._has_motor = config.has_motor
        self._ambient_c = config.thermal.ambient_temperature_c
        self._seq = 0
        self._status_key: tuple = ()
        self._status_pairs: tuple[tuple[str, str], ...] = ()
        self.device = Device(n.address, self)
        self._frames = (node.create_publisher(UInt8MultiArray, NSP_FRAMES_TOPIC, 100)
                        if n.frames else None)
        self.line = open_line(n.device, n.baud)
        self._link = LinkThread(self.line, self.device, n.baud, n.turnaround,
                                record=self._record if self._frames is not None else None)

    @classmethod
    def open(cls, node: Node, config: WheelConfig, command: Callable[[str, float], None],
             put: Callable[[Input], None]) -> NspPort | None:
        """The running link, or None when nsp.device is '' (off); OSError if it cannot open."""
        if not config.nsp.device:
            return None
        port = cls(node, config, command, put)
        port._link.start()
        return port

    def describe(self) -> str:
        """The line in words, for the node's start line."""
        n = self.device
        return (f'NSP at address 0x{n.address:02X} (and 0x{n.address | 0x80:02X}) on '
                f'{self.line.path} ({self.line.kind} {self.line.device_name})')

    def close(self) -> None:
        """Stop the link's thread and close the line (removing a pty's link)."""
        self._link.stop()

    # ------------------------------------------------------------------ the node's side
    def observe(self, out: Output, wheel: Wheel) -> None:
        """Hand the device a cycle's output (physics thread)."""
        self._seq += 1
        self.device.observe(Snapshot(
            time_s=out.time_s, speed_rad_s=out.measured_speed_rad_s, current_a=out.current_a,
            mode=out.mode, command=out.command, limits=out.limits, latched=wheel.latched,
            temperature_c=out.temperature_c, ambient_c=self._ambient_c,
            bus_voltage_v=out.bus_voltage_v, bus_power_w=out.bus_power_w,
            revolutions=int(abs(wheel.angle_unwrapped_rad) // _TWO_PI), seq=self._seq))

    def reset(self) -> None:
        """The wheel was reset: the device lights again after a TRIP-LCL, its counters zero."""
        self.device.reset()

    def status_pairs(self, command_link: str) -> tuple[tuple[str, str], ...]:
        """The per-cycle status's NSP pairs (NSP_STATUS_KEYS): which link commanded last and
        the line's counters; the same tuple until one of them changes (no text per cycle)."""
        c = self.device.counters
        key = (command_link, c.bytes_received, c.frames_received, c.frames_discarded)
        if key != self._status_key:
            self._status_key = key
            self._status_pairs = tuple(zip(NSP_STATUS_KEYS, (command_link, *map(str, key[1:])),
                                           strict=True))
        return self._status_pairs

    def status_items(self) -> list[tuple[str, str]]:
        """The NSP counters as diagnostics key/value pairs."""
        c = self.device.counters
        discards = ' '.join(f'{k}={v}' for k, v in sorted(c.discards.items())) or 'none'
        received, frames, discarded = NSP_STATUS_KEYS[1:]
        return [('nsp_device', self.line.path), (received, str(c.bytes_received)),
                ('nsp_bytes_sent', str(c.bytes_sent)),
                (frames, str(c.frames_received)),
                (discarded, str(c.frames_discarded)),
                ('nsp_discards', discards), ('nsp_nacks', str(c.nacks)),
                ('nsp_commands', str(self.device.commands)),
                ('nsp_dark', 'true' if self.device.dark else 'false')]

    def _record(self, direction: str, data: bytes) -> None:
        msg = UInt8MultiArray(data=list(data))
        msg.layout.dim = [MultiArrayDimension(label=direction, size=len(data), stride=len(data))]
        self._frames.publish(msg)  # type: ignore[union-attr]

    # ------------------------------------------------------------------ WheelPort (link thread)
    def command(self, mode: str, value: float) -> None:
        """A command from NSP, down the node's command path."""
        self._command(mode, value)

    def set_parameter(self, name: str, value: float) -> str | None:
        """A POKE: set the parameter as a parameter set does; None if accepted, else why not."""
        (result,) = self._node.set_parameters([Parameter(name, Parameter.Type.DOUBLE, value)])
        return None if result.successful else (result.reason or 'refused')

    def parameter(self, name: str) -> Any:
        """The running value of a parameter."""
        return self._node.get_parameter(name).value

    def has_motor(self) -> bool:
        """Whether the model takes current and speed commands."""
        return self._has_motor

    def clear_faults(self) -> None:
        """CLEAR-FAULT of the overspeed bit: the `~/clear_faults` service's input."""
        self._put(ClearFaultsInput())
