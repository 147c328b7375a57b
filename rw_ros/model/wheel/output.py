"""What the wheel reports: `Output`, and the momentum and wrench it reports, body frame, SI.

`interval_wrench` turns the interval's sums (∫ω² û dt in the radial plane, the speed at its
start and end) into the imbalance's instantaneous force and torque and the interval's average
wrench on the body (doc/model.md §5); `full_momentum` is the momentum with the imbalance's
off-axis part (imbalance.coupling full).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from rw_ros.model.wheel.drive import L_CURRENT, L_EMF, L_SPEED, L_TORQUE
from rw_ros.model.wheel.harmonics import HarmonicJitter
from rw_ros.model.wheel.imbalance import (
    V3,
    Vector,
    add_cross,
    add_plane_terms,
    imbalance_momentum,
    imbalance_wrench,
    plane_vector,
    rotate_plane,
)
from rw_ros.model.wheel.parameters import WheelConfig

LIMIT_NAMES = ('current', 'emf', 'torque', 'speed')
_LIMIT_BITS = (L_CURRENT, L_EMF, L_TORQUE, L_SPEED)
LIMIT_SETS = tuple(tuple(n for n, bit in zip(LIMIT_NAMES, _LIMIT_BITS, strict=True) if f & bit)
                   for f in range(16))
"""The names of the limits active, by their OR-ed bits."""

_TWO_PI = 2.0 * math.pi
Frame = tuple[V3, V3, V3, V3]
"""(e1, e2, axis, position): the wheel's radial basis, axis and position, body frame."""


def wrap_angle(angle_rad: float) -> float:
    """Wrap an angle to [−π, π), rad."""
    w = (angle_rad + math.pi) % _TWO_PI - math.pi
    return w - _TWO_PI if w >= math.pi else w


@dataclass(frozen=True)
class Output:
    """The wheel at the end of an interval (instantaneous) and over it (averages), SI, body frame.

    Vectors are numpy arrays of shape (3,) in the spacecraft body frame.
    """

    time_s: float
    speed_rad_s: float
    angle_rad: float  # wrapped to [−π, π)
    motor_torque_nm: float  # τ_m incl. ripple, cogging and noise
    friction_torque_nm: float
    current_a: float
    bus_voltage_v: float
    bus_power_w: float  # with motor.regenerative applied (≥ quiescent power when not)
    bus_power_regen_w: float  # electrical input power, negative when braking regenerates
    momentum_body: Vector  # I ω â, N·m·s
    reaction_torque_body: Vector  # −ΔH / interval, N·m (zero for the initial state)
    imbalance_force_body: Vector  # instantaneous, N
    imbalance_torque_body: Vector  # instantaneous, dynamic imbalance plus r × F, N·m
    wrench_force_body: Vector  # impulse / interval of every force on the body, N
    wrench_torque_body: Vector  # impulse / interval of every torque on the body, N·m
    mode: str
    command: float  # the command value applied (after clipping), its mode's unit
    command_clipped: bool
    limits: tuple[str, ...]  # limits active during the interval
    faults: tuple[str, ...]
    rejected_commands: int
    clipped_commands: int
    motor_work_j: float  # ∫ τ_m ω dt since start or reset
    friction_work_j: float  # ∫ τ_f ω dt since start or reset
    kinetic_energy_j: float  # ½ I ω²
    measured_speed_rad_s: float = 0.0  # the tachometer's reading (= speed with the sensor off)
    measured_angle_rad: float = 0.0  # the tachometer's angle, wrapped (= angle with it off)
    temperature_c: float = 20.0  # bearing temperature, °C (thermal.*; off: the reference one)


_OUTPUT_FIELDS = tuple(f.name for f in fields(Output))
_new = object.__new__


def make_output(*values: object) -> Output:
    """An `Output` from all its field values in declaration order: the same object as
    `Output(*values)`, without the frozen dataclass's `object.__setattr__` per field (its
    constructor was a third of the wheel's cost per telemetry cycle, `rw-ros loop`)."""
    out = _new(Output)
    out.__dict__.update(zip(_OUTPUT_FIELDS, values, strict=True))
    return out


def full_momentum(config: WheelConfig, frame: Frame, jitter: HarmonicJitter | None, w: float,
                  th: float) -> V3:
    """I ω â plus the imbalance's off-axis momentum (and the harmonics' with `jitter`), N·m·s."""
    im = config.imbalance
    e1, e2, ax, pos = frame
    hw = config.wheel.inertia * w
    if not im.enable:
        return (hw * ax[0], hw * ax[1], hw * ax[2])
    h = imbalance_momentum(w, th, im.static, im.dynamic, im.static_phase, im.dynamic_phase,
                           e1, e2, pos)
    if jitter is not None:
        h = add_plane_terms((0.0, 0.0, 0.0), h, jitter.momentum(w, th), 1.0, e1, e2, pos)[1]
    return (hw * ax[0] + h[0], hw * ax[1] + h[1], hw * ax[2] + h[2])


def interval_wrench(config: WheelConfig, frame: Frame, jitter: HarmonicJitter | None,
                    w: float, th: float, w_start: float, length_s: float, jf_c: float,
                    jf_s: float, last_momentum: V3) -> tuple[V3, V3, V3, V3, V3, V3]:
    """(imbalance force N and torque N·m now, momentum N·m·s, reaction torque N·m, wrench force N
    and torque N·m averaged over `length_s` s) from speed w (rad/s) and angle th (rad) now, the
    speed at the start, ∫ω² û dt in (e1, e2) and, for coupling full, the momentum at the start.
    """
    im = config.imbalance
    inertia = config.wheel.inertia
    active = im.enable  # in every model: the imbalance is the flywheel's, not the motor's
    us = im.static if active else 0.0
    ud = im.dynamic if active else 0.0
    e1, e2, ax, pos = frame
    force, torque = imbalance_wrench(w, th, us, ud, im.static_phase, im.dynamic_phase,
                                     e1, e2, pos)
    if jitter is not None:
        force, torque = add_plane_terms(force, torque, jitter.now(w, th), 1.0, e1, e2, pos)
    hw = inertia * w
    momentum = (hw * ax[0], hw * ax[1], hw * ax[2])
    if length_s > 0.0:
        r = -inertia * (w - w_start) / length_s
        reaction = (r * ax[0], r * ax[1], r * ax[2])
        fc, fs = rotate_plane(jf_c, jf_s, im.static_phase)
        tc, ts = rotate_plane(jf_c, jf_s, im.dynamic_phase)
        wrench_force = plane_vector(us / length_s, fc, fs, e1, e2)
        t_avg = plane_vector(ud / length_s, tc, ts, e1, e2)
        wrench_torque = add_cross((reaction[0] + t_avg[0], reaction[1] + t_avg[1],
                                   reaction[2] + t_avg[2]), pos, wrench_force)
        if jitter is not None:
            wrench_force, wrench_torque = add_plane_terms(
                wrench_force, wrench_torque, jitter.take_impulse(), 1.0 / length_s,
                e1, e2, pos)
    else:
        reaction = wrench_force = wrench_torque = (0.0, 0.0, 0.0)
    if im.coupling == 'full':  # the imbalance exchanges momentum with the body (§5)
        momentum = full_momentum(config, frame, jitter, w, th)
        if length_s > 0.0:
            last = last_momentum
            reaction = wrench_torque = ((last[0] - momentum[0]) / length_s,
                                        (last[1] - momentum[1]) / length_s,
                                        (last[2] - momentum[2]) / length_s)
    return force, torque, momentum, reaction, wrench_force, wrench_torque
