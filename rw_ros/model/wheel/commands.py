"""The wheel's commands: the modes, what a command is refused for, its clipping and the current.

`CommandState` holds what the commands have set (mode, the value applied and the one the drive
takes, the speed loop's integral, the counters, the overspeed latch); `accept` decides on a
command, `command_current` turns the state into the step's command current (doc/model.md §4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rw_ros.model.wheel.drive import L_TORQUE, quantised_command, speed_loop_current
from rw_ros.model.wheel.parameters import WheelConfig

MODES = ('idle', 'torque', 'current', 'speed', 'pwm')
INJECTED_FAULTS = ('bearing_degradation', 'seized', 'motor_derating', 'bus_undervoltage',
                   'command_loss', 'overspeed_latch', 'tachometer_frozen', 'tachometer_bias',
                   'tachometer_noise')
"""Names of the injected faults (parameters `fault.*`) in `Output.faults`, while active."""

# Commands (N·m, A, rad/s) and bus voltages beyond this magnitude are refused as corrupt: no wheel
# comes near them, and with a limit disabled they would overflow the state to inf.
IMPLAUSIBLE = 1e9


@dataclass(frozen=True)
class CommandResult:
    """What became of a command: accepted or not, the value applied and whether it was clipped."""

    accepted: bool
    applied: float
    clipped: bool
    reason: str = ''
    lost: bool = False  # dropped by fault.command_loss, as if never sent


class CommandState:
    """What the commands have set: mode, command (its mode's unit), counters, the latch."""

    __slots__ = ('clipped', 'cmd', 'cmd_clipped', 'cmd_drive', 'integ', 'last_cmd_time',
                 'latched', 'mode', 'rejected', 'timed_out')

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """Idle, no command, counters at zero, the latch cleared."""
        self.mode = 'idle'
        self.cmd = self.cmd_drive = 0.0
        self.cmd_clipped = False
        self.last_cmd_time = 0.0
        self.timed_out = False
        self.integ = 0.0  # the speed loop's integral, rad
        self.rejected = 0
        self.clipped = 0
        self.latched = False

    def go_idle(self) -> None:
        """Drop the command: idle, zero (a command timeout, the overspeed latch)."""
        self.mode = 'idle'
        self.cmd = self.cmd_drive = 0.0
        self.cmd_clipped = False

    def accept(self, config: WheelConfig, mode: str, value: float, time_s: float) -> CommandResult:
        """Decide on a command (N·m, A or rad/s) at model time `time_s`, s; apply it if valid."""
        refused = self._refusal(config, mode, value)
        if refused is not None:
            if not refused.lost:
                self.rejected += 1
            return refused
        limit = {'torque': config.wheel.max_torque,
                 'current': config.motor.max_current,
                 'speed': config.wheel.max_speed,
                 'pwm': 1.0}.get(mode, 0.0)
        applied = 0.0 if mode == 'idle' else float(value)
        clipped = limit > 0.0 and abs(applied) > limit
        if clipped:
            applied = math.copysign(limit, applied)
            self.clipped += 1
        # motor.command_resolution is an LSB in A, N·m or rad/s: a duty is not rounded by it
        resolution = 0.0 if mode == 'pwm' else config.motor.command_resolution
        applied = quantised_command(applied, resolution, limit)
        if mode == 'speed' and self.mode != 'speed':
            self.integ = 0.0
        self.mode = mode
        self.cmd = applied
        # A current command is reported clipped to motor.max_current (the current never exceeds
        # it), but the drive takes it as commanded: the overspeed limiter reduces the command
        # and the current limit clamps after it (doc/model.md §4, steps 2 and 4).
        self.cmd_drive = (quantised_command(float(value), resolution) if mode == 'current'
                          else applied)
        self.cmd_clipped = clipped
        self.last_cmd_time = time_s
        self.timed_out = False
        return CommandResult(True, applied, clipped)

    def _refusal(self, config: WheelConfig, mode: str, value: float) -> CommandResult | None:
        """Why a command is not applied (lost, latched, invalid), or None."""
        if config.fault.command_loss:
            return CommandResult(False, 0.0, False, 'lost: fault.command_loss is set', lost=True)
        if self.latched:
            return CommandResult(False, 0.0, False, f'{mode} command {value!r}: the overspeed '
                                 'latch has tripped; call ~/clear_faults')
        if mode not in MODES:
            return CommandResult(False, 0.0, False, f'unknown mode {mode!r}')
        if mode != 'idle' and not math.isfinite(value):
            return CommandResult(False, 0.0, False, f'non-finite {mode} command {value!r}')
        if mode != 'idle' and abs(value) > IMPLAUSIBLE:
            return CommandResult(False, 0.0, False, f'{mode} command {value!r}: beyond '
                                 f'{IMPLAUSIBLE:g} in magnitude, refused as corrupt')
        if mode in ('current', 'speed', 'pwm') and config.model != 'proposed':
            return CommandResult(False, 0.0, False, f'{mode} commands need the motor of the '
                                 f'proposed model (model is {config.model!r})')
        return None

    def command_current(self, config: WheelConfig, w: float, ke: float, bus_voltage_v: float,
                        dt: float) -> tuple[float, int]:
        """The step's command current (torque limit, speed loop, PWM), A, and limit bits, at
        speed w (rad/s), back-EMF constant ke (V·s/rad), bus voltage (V), physics step dt (s).

        PWM (a duty d in [−1, 1]): the bridge puts d·V_bus on the winding, whose current is
        (d·V_bus − K_e ω)/R at the step's start speed, held over the step as the speed loop's
        is (doc/model.md §4); the overspeed limiter, the current and back-EMF limits follow.
        """
        mode = self.mode
        if mode == 'idle':
            return 0.0, 0
        m = config.motor
        kt = m.torque_constant
        i_torque_max = config.wheel.max_torque / kt if config.wheel.max_torque > 0.0 else math.inf
        if mode == 'torque':
            i_c = self.cmd / kt
        elif mode == 'current':
            i_c = self.cmd_drive  # not clipped to motor.max_current: the limits clamp it
        elif mode == 'pwm':
            i_c = (self.cmd * bus_voltage_v - ke * w) / m.resistance
        else:
            err = self.cmd - w
            limit = i_torque_max
            if m.max_current > 0.0:
                limit = min(limit, m.max_current)
            # What the bridge can drive against the back-EMF in the direction the loop asks.
            if ke > 0.0 and err * w > 0.0:
                limit = min(limit, max(0.0, (bus_voltage_v - ke * abs(w)) / m.resistance))
            i_c, self.integ = speed_loop_current(err, self.integ, dt, config.speed_control.kp,
                                                 config.speed_control.ki, limit)
        if abs(i_c) > i_torque_max:
            return math.copysign(i_torque_max, i_c), L_TORQUE
        return i_c, 0


def active_faults(config: WheelConfig, timed_out: bool, latched: bool) -> tuple[str, ...]:
    """Names of the faults active now: injected (`fault.*`), latched, command timeout."""
    f = config.fault
    names = []
    if timed_out:
        names.append('command_timeout')
    for name, active in zip(INJECTED_FAULTS[:6], (
            f.friction_factor != 1.0, f.seized, f.torque_constant_factor != 1.0,
            f.bus_voltage >= 0.0, f.command_loss, latched), strict=True):
        if active:
            names.append(name)
    if f.tachometer != 'none':
        names.append(f'tachometer_{f.tachometer}')
    return tuple(names)
