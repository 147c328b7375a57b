"""The attitude controller of doc/model.md §10, no ROS: MRP feedback, allocation, slew guidance.

`ControllerConfig` and its table `CONTROLLER` are attitude_controller_node's parameters
(doc/interface.md); `AttitudeController.tick(...)` turns one imu sample (and the wheels'
momentum and speeds) into one command per wheel. Attitude algebra goes through scipy's
`Rotation` (MRPs, quaternions): at the control rate its cost does not matter.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from rw_ros.model.bounds import (
    IDENTITY_XYZW,
    MAX_INERTIA_KG_M2,
    MAX_QUATERNION_COMPONENT,
    MAX_RATE_HZ,
    MAX_WHEEL_TORQUE_NM,
    MIN_RATE_HZ,
    check_inertia,
    check_quaternion,
    check_wheel_names,
    unit_axes,
    unit_quaternion,
)
from rw_ros.model.wheel.imbalance import cross
from rw_ros.params.errors import ParameterError
from rw_ros.params.specs import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    STRING,
    STRING_ARRAY,
    ParamTable,
    param,
)

Vector = NDArray[np.float64]

COMMAND_MODES = ('torque', 'current')
ANTI_WINDUP = ('conditional', 'none')
_SPAN_TOLERANCE = 1e-6  # smallest singular value of the unit axes below this: no 3-D span


@dataclass(frozen=True)
class GainParams:
    """Gains of the MRP feedback law (Schaub & Junkins, Example 8.14)."""

    k: float = param(0.4, DOUBLE, 'N·m', 'attitude gain K', low=0.0, low_open=True,
                     runtime=True)
    p: float = param(2.0, DOUBLE, 'N·m·s', 'rate gain P', low=0.0, low_open=True, runtime=True)
    ki: float = param(0.0, DOUBLE, '1/s', 'integral gain K_I; 0.0 disables the integral',
                      low=0.0, runtime=True)
    integral_limit: float = param(0.0, DOUBLE, 's', 'bound on each component of the integral '
                                  'of sigma; 0.0: none', low=0.0, runtime=True)
    anti_windup: str = param('conditional', STRING, '-', 'conditional: a component of the '
                             'integral does not grow while that deepens a saturation (torque '
                             'scaled, a wheel at wheel_max_speed); none: the clamp only',
                             choices=ANTI_WINDUP, runtime=True)
    integral_band: float = param(0.0, DOUBLE, 'rad', 'the integral grows only while the error '
                                 'angle to the reference is below this (integral separation); '
                                 '0.0: at any error', low=0.0, high=math.pi, runtime=True)


@dataclass(frozen=True)
class NullSpaceParams:
    """Wheel-speed management in the null space of the axes (four wheels or more)."""

    speed: float = param(0.0, DOUBLE, 'rad/s', 'speed the wheels are driven towards, away from '
                         'zero; 0.0: off', low=0.0, runtime=True)
    gain: float = param(0.0, DOUBLE, '1/s', 'gain k_n of the null-space term', low=0.0,
                        runtime=True)


@dataclass(frozen=True)
class ControllerConfig:
    """Every parameter of attitude_controller_node, validated; see doc/interface.md."""

    wheels: tuple[str, ...] = param(
        (), STRING_ARRAY, '-', 'wheel namespaces, in the order of wheel_axes', required=True)
    wheel_axes: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, '-', 'three doubles per wheel: spin axes in the body frame '
        '(normalised; together they span 3-D)', required=True)
    wheel_max_torque: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'N·m', "one per wheel: no command exceeds it (the attitude's "
        'torque scaled as a whole, the null-space term to the margin left)', low=0.0,
        low_open=True, high=MAX_WHEEL_TORQUE_NM, required=True)
    inertia: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'kg·m²', "the controller's estimate of the spacecraft inertia, nine "
        'doubles row-major', length=9, required=True, low=-MAX_INERTIA_KG_M2,
        high=MAX_INERTIA_KG_M2)
    gains: GainParams = field(default_factory=GainParams)
    control_rate: float = param(10.0, DOUBLE, 'Hz', 'control ticks on the node clock',
                                low=MIN_RATE_HZ, high=MAX_RATE_HZ)
    target_attitude: tuple[float, ...] = param(
        IDENTITY_XYZW, DOUBLE_ARRAY, '-', 'target attitude of body in inertial, x y z w',
        length=4, runtime=True, low=-MAX_QUATERNION_COMPONENT, high=MAX_QUATERNION_COMPONENT)
    max_slew_rate: float = param(0.0, DOUBLE, 'rad/s', 'the reference turns towards the target '
                                 'at most this fast (eigenaxis); 0.0: step', low=0.0,
                                 runtime=True)
    max_slew_accel: float = param(0.0, DOUBLE, 'rad/s²', 'with max_slew_rate: the reference '
                                  'speeds up and slows down at most this fast (a trapezoidal '
                                  'profile); 0.0: the rate steps', low=0.0, runtime=True)
    command_mode: str = param('torque', STRING, '-', 'command topic: torque (N·m) or current '
                              '(A, needs wheel_torque_constants)', choices=COMMAND_MODES)
    null_space: NullSpaceParams = field(default_factory=NullSpaceParams)
    wheel_inertias: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'kg·m²', 'one per wheel; needed by the null-space term', low=0.0,
        low_open=True)
    wheel_torque_constants: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'N·m/A', 'one per wheel; needed by command_mode current', low=0.0,
        low_open=True)
    wheel_max_speed: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'rad/s', "one per wheel, its wheel.max_speed: at it a wheel takes no "
        "more momentum outward, which the anti-windup counts as saturated; [] = not known",
        low=0.0, low_open=True)
    coupled_wheels: bool = param(
        False, BOOL, '-', "the wheels follow the body's angular acceleration (wheel_node "
        'body_accel_topic): the body answers a motor torque with J − Σ I_i â_i â_iᵀ, which the '
        'law then uses for it; needs wheel_inertias')

    @property
    def axes_matrix(self) -> NDArray[np.float64]:
        """G = [â_1 … â_N], unit axes as columns, shape (3, N), body frame."""
        return unit_axes(self.wheel_axes).T

    @property
    def inertia_matrix(self) -> NDArray[np.float64]:
        """Inertia estimate J, kg·m², shape (3, 3), body frame."""
        return np.array(self.inertia, dtype=np.float64).reshape(3, 3)

    @property
    def response_inertia(self) -> NDArray[np.float64]:
        """Inertia with which the body answers a motor torque, kg·m², (3, 3), body frame.

        J on a fixed base (the wheels integrate their speed alone, doc/model.md §9); with
        coupled wheels J − Σ I_i â_i â_iᵀ, Schaub & Junkins' [I_RW]: a wheel's rotor follows
        the body about its own axis only through the motor.
        """
        j = self.inertia_matrix
        if not self.coupled_wheels:
            return j
        g = self.axes_matrix
        return j - (g * np.array(self.wheel_inertias)) @ g.T

    @property
    def null_space_on(self) -> bool:
        """Whether the null-space speed term acts (speed and gain set)."""
        return self.null_space.speed > 0.0 and self.null_space.gain > 0.0


def _check_lengths(c: ControllerConfig, source: str) -> None:
    """Every per-wheel list agrees with `wheels`."""
    n = len(c.wheels)
    if len(c.wheel_axes) != 3 * n:
        raise ParameterError('wheel_axes', list(c.wheel_axes), f'three doubles per wheel: '
                             f'{3 * n} for the {n} wheels of wheels', source)
    if len(c.wheel_max_torque) != n:
        raise ParameterError('wheel_max_torque', list(c.wheel_max_torque),
                             f'one per wheel: {n} values for the {n} wheels of wheels', source)
    for name in ('wheel_inertias', 'wheel_torque_constants', 'wheel_max_speed'):
        values = getattr(c, name)
        if values and len(values) != n:
            raise ParameterError(name, list(values), f'one per wheel: {n} values for the {n} '
                                 'wheels of wheels, or [] when not needed', source)


def _check_relations(c: ControllerConfig, source: str) -> None:
    """Checks that involve more than one element or parameter."""
    check_inertia('inertia', c.inertia, source)
    check_wheel_names('wheels', c.wheels, source)
    check_quaternion('target_attitude', c.target_attitude, source)
    _check_lengths(c, source)
    axes = unit_axes(c.wheel_axes)
    norms = np.linalg.norm(axes, axis=1)
    if np.any(norms < 0.5):
        raise ParameterError('wheel_axes', list(c.wheel_axes), 'non-zero axes (wheel '
                             f'{c.wheels[int(np.argmin(norms))]} has a zero axis)', source)
    singular = np.linalg.svd(axes, compute_uv=False)
    if len(singular) < 3 or singular[-1] < _SPAN_TOLERANCE:
        raise ParameterError('wheel_axes', list(c.wheel_axes), 'axes that span three '
                             'dimensions (at least three wheels, not all in one plane)', source)
    if c.command_mode == 'current' and not c.wheel_torque_constants:
        raise ParameterError('wheel_torque_constants', [], 'one torque constant per wheel '
                             '(N·m/A) with command_mode current', source)
    if c.coupled_wheels and not c.wheel_inertias:
        raise ParameterError('wheel_inertias', [], 'one inertia per wheel (kg·m²) with '
                             'coupled_wheels true', source)
    if c.coupled_wheels and np.any(np.linalg.eigvalsh(c.response_inertia) <= 0.0):
        raise ParameterError('wheel_inertias', list(c.wheel_inertias), 'rotor inertias small '
                             'against inertia: J − Σ I_i â_i â_iᵀ must stay positive definite '
                             'with coupled_wheels true', source)
    if c.null_space_on and not c.wheel_inertias:
        raise ParameterError('wheel_inertias', [], 'one inertia per wheel (kg·m²) with the '
                             'null-space term on (null_space.speed and null_space.gain > 0)',
                             source)


CONTROLLER: ParamTable[ControllerConfig] = ParamTable(ControllerConfig, _check_relations)
"""attitude_controller_node's parameter table."""


def mrp_shadow(sigma: Vector) -> Vector:
    """The MRP set of norm ≤ 1 (the shadow set −σ/|σ|² when |σ| > 1), shape (3,)."""
    s2 = float(sigma @ sigma)
    return -sigma / s2 if s2 > 1.0 else sigma


def mrp_angle_deg(sigma: Vector) -> float:
    """Principal rotation angle Φ = 4 atan |σ| of an MRP, degrees."""
    return math.degrees(4.0 * math.atan(math.sqrt(float(sigma @ sigma))))


@dataclass(frozen=True)
class ControlOutput:
    """One control tick: commands, the torque requested, the error; SI, body frame."""

    time_s: float  # the imu time the tick answers
    commands: Vector  # (N,) per wheel, N·m (command_mode torque) or A (current)
    motor_torque_nm: Vector  # (N,) motor torques u after scaling
    control_torque_body: Vector  # (3,) body torque requested after scaling, N·m
    sigma_br: Vector  # (3,) MRP of body relative to the reference, |σ| ≤ 1
    error_deg: float  # principal angle between body and target, deg
    reference_xyzw: Vector  # (4,) reference attitude in inertial
    reference_rate_body_rad_s: Vector  # (3,) ω_R in body components
    saturated: bool  # u was scaled down to respect wheel_max_torque
    integral_clamped: bool  # a component of ∫σ dt was held at gains.integral_limit
    lyapunov: float  # V = ½ δωᵀJδω + 2K ln(1 + σᵀσ) + ½ K_I zᵀz, J (for analysis)


@dataclass
class _Slew:
    """An eigenaxis slew of the reference from `start` (at `t0_s`) towards the target."""

    start: Rotation
    t0_s: float
    axis: Vector  # unit, reference frame (and inertial: the reference turns about it)
    angle_rad: float


def slew_profile(angle_rad: float, max_rate: float, max_accel: float,
                 elapsed_s: float) -> tuple[float, float, float]:
    """Angle turned (rad), rate (rad/s) and acceleration (rad/s²) of an eigenaxis slew.

    Constant `max_rate` (rad/s) with instant start and stop when `max_accel` is 0.0, else a
    trapezoidal (or, for short slews, triangular) profile; it ends at rest on `angle_rad`.
    """
    tau = max(0.0, elapsed_s)
    if max_accel <= 0.0:
        turned = max_rate * tau
        return (turned, max_rate, 0.0) if turned < angle_rad else (angle_rad, 0.0, 0.0)
    peak = min(max_rate, math.sqrt(angle_rad * max_accel))
    t_acc = peak / max_accel
    t_coast = (angle_rad - peak * t_acc) / peak if peak > 0.0 else 0.0
    if tau < t_acc:
        return 0.5 * max_accel * tau * tau, max_accel * tau, max_accel
    if tau < t_acc + t_coast:
        return 0.5 * peak * t_acc + peak * (tau - t_acc), peak, 0.0
    left = 2.0 * t_acc + t_coast - tau
    if left > 0.0:
        return angle_rad - 0.5 * max_accel * left * left, max_accel * left, -max_accel
    return angle_rad, 0.0, 0.0


class AttitudeController:
    """MRP feedback with integral and gyroscopic terms (doc/model.md §10), allocated to wheels."""

    def __init__(self, config: ControllerConfig) -> None:
        self._inverted: list[tuple[Rotation, Rotation] | None] = [None, None]
        self._apply_config(config)
        self._target = Rotation.from_quat(unit_quaternion(config.target_attitude))
        self.reset()

    @property
    def config(self) -> ControllerConfig:
        """The validated configuration in force."""
        return self._config

    def _apply_config(self, c: ControllerConfig) -> None:
        self._config = c
        self._g = c.axes_matrix
        self._g_pinv = np.linalg.pinv(self._g)  # Moore–Penrose: the minimum-norm u
        null = scipy.linalg.null_space(self._g)  # orthonormal basis, shape (N, N − 3)
        self._null_projector = null @ null.T
        self._j = c.inertia_matrix
        self._j_response = c.response_inertia
        self._max_torque = np.array(c.wheel_max_torque)
        self._wheel_inertia = np.array(c.wheel_inertias) if c.wheel_inertias else None
        self._max_speed = np.array(c.wheel_max_speed) if c.wheel_max_speed else None

    def update_config(self, config: ControllerConfig) -> None:
        """Take run-time changes (gains, target, slew rate, null space); others are refused."""
        old = self._config
        for name in ('wheels', 'wheel_axes', 'wheel_max_torque', 'inertia', 'control_rate',
                     'command_mode', 'wheel_inertias', 'wheel_torque_constants',
                     'coupled_wheels', 'wheel_max_speed'):
            if getattr(config, name) != getattr(old, name):
                raise ParameterError(name, getattr(config, name), 'read-only while running')
        self._apply_config(config)
        if config.target_attitude != old.target_attitude:  # else a target_attitude message
            self._target = Rotation.from_quat(unit_quaternion(config.target_attitude))
        if (config.target_attitude != old.target_attitude
                or config.max_slew_rate != old.max_slew_rate
                or config.max_slew_accel != old.max_slew_accel):
            self._slew = None
        if config.gains.ki == 0.0:
            self._integral = np.zeros(3)

    def reset(self) -> None:
        """Forget the integral, the slew and the last tick's time."""
        self._integral = np.zeros(3)  # ∫σ dt, s
        self._last_time_s: float | None = None
        self._slew: _Slew | None = None
        self._reference: Rotation | None = None

    def set_target(self, target_xyzw: Sequence[float]) -> bool:
        """Replace the target attitude (x y z w, body in inertial); False if it is not a quaternion
        `unit_quaternion` normalises (zero, not finite, a component beyond its bound)."""
        q = unit_quaternion(target_xyzw)
        if q is None:
            return False
        self._target = Rotation.from_quat(q)
        self._slew = None
        return True

    @property
    def target(self) -> Rotation:
        """The target attitude (body in inertial)."""
        return self._target

    # ----------------------------------------------------------------- one tick
    def tick(self, time_s: float, attitude_xyzw: Sequence[float],
             rate_body_rad_s: Sequence[float], wheel_momentum_body: Sequence[float],
             wheel_speeds_rad_s: Sequence[float]) -> ControlOutput:
        """Answer one imu sample: attitude (x y z w), body rates (rad/s, body frame), the
        wheels' total momentum h (N·m·s, body frame) and their speeds (rad/s, wheel order).

        Inputs must be finite, the quaternion non-zero (the node drops other samples).
        """
        c = self._config
        body = Rotation.from_quat(attitude_xyzw)
        rate = np.asarray(rate_body_rad_s, dtype=np.float64)
        h = np.asarray(wheel_momentum_body, dtype=np.float64)
        speeds = np.asarray(wheel_speeds_rad_s, dtype=np.float64)
        reference, rate_ref_r, accel_ref_r = self._reference_at(time_s, body)
        body_rel_ref = self._inverse(reference, 1) * body  # maps body components to reference ones
        sigma = mrp_shadow(np.asarray(body_rel_ref.as_mrp(), dtype=np.float64))
        ref_to_body = body_rel_ref.inv()
        rate_ref, accel_ref = ref_to_body.apply(rate_ref_r), ref_to_body.apply(accel_ref_r)
        dt = 0.0 if self._last_time_s is None else max(0.0, time_s - self._last_time_s)
        self._last_time_s = time_s
        held = self._integral
        clamped = self._integrate(sigma, dt)

        # ω̇_R: the reference turns about an axis fixed in it and in inertial space, so its
        # inertial derivative is the profile's angular acceleration about that axis.
        def law(integral: Vector) -> Vector:
            return feedback_torque(c.gains, self._j, sigma, rate, rate_ref, accel_ref, h,
                                   integral, self._j_response)

        torque = law(self._integral)
        u, scale = self.allocate(torque, speeds)
        if c.gains.anti_windup == 'conditional' and c.gains.ki > 0.0:
            keep = self._deepening(law, held, u / scale, speeds)
            if np.any(keep):
                self._integral = np.where(keep, held, self._integral)
                torque = law(self._integral)
                u, scale = self.allocate(torque, speeds)
        commands = u / np.array(c.wheel_torque_constants) if c.command_mode == 'current' else u
        return ControlOutput(
            time_s, commands, u, torque * scale, sigma,
            math.degrees((self._inverse(self._target, 0) * body).magnitude()),
            np.asarray(reference.as_quat(), dtype=np.float64), rate_ref, scale < 1.0, clamped,
            lyapunov(c.gains, self._j_response, sigma, rate - rate_ref, self._integral))

    def _inverse(self, rotation: Rotation, slot: int) -> Rotation:
        """`rotation.inv()`, kept in its slot (0: the target, 1: the reference) while the same
        object comes again: an inversion costs 14 µs, and both stay for long stretches."""
        kept = self._inverted[slot]
        if kept is None or kept[0] is not rotation:
            kept = self._inverted[slot] = (rotation, rotation.inv())
        return kept[1]

    def _integrate(self, sigma: Vector, dt: float) -> bool:
        """Add σ dt (s) to the integral (only with K_I > 0, and with gains.integral_band only while
        the error angle is inside it) and clamp it; True if clamped."""
        gains = self._config.gains
        if gains.ki == 0.0:
            return False
        if gains.integral_band > 0.0 and 4.0 * math.atan(math.sqrt(float(sigma @ sigma))) \
                >= gains.integral_band:
            return False  # outside the band the integral is held (§10)
        integral = self._integral + sigma * dt
        limit = gains.integral_limit
        clamped = bool(limit > 0.0 and np.any(np.abs(integral) > limit))
        if clamped:
            integral = np.clip(integral, -limit, limit)
        self._integral = integral
        return clamped

    def _deepening(self, law: Callable[[Vector], Vector], held: Vector, u_raw: Vector,
                   speeds: Vector) -> NDArray[np.bool_]:
        """Which components of this tick's integral step deepen a saturation (§10).

        Conditional integration (Åström & Hägglund, Advanced PID Control, 2006, ch. 3): a wheel
        is saturated outward along d_i when its unscaled torque exceeds wheel_max_torque
        (d_i = sgn u_i) or it is at wheel_max_speed with u_i pushing it on (d_i = sgn Ω_i); a
        component j is held if its step alone moves a saturated u_i further along d_i. The
        law is affine in the integral, so the step's effect is law(held + δ_j) − law(held).
        """
        direction = np.where(np.abs(u_raw) > self._max_torque, np.sign(u_raw), 0.0)
        if self._max_speed is not None:
            at_limit = (np.abs(speeds) >= self._max_speed) & (u_raw * speeds > 0.0)
            direction = np.where(at_limit, np.sign(speeds), direction)
        keep = np.zeros(3, dtype=bool)
        if not np.any(direction):
            return keep
        base = law(held)
        for j in range(3):
            step = self._integral[j] - held[j]
            if step == 0.0:
                continue
            trial = held.copy()
            trial[j] += step
            du = -self._g_pinv @ (law(trial) - base)  # the null-space term does not change
            keep[j] = bool(np.any(direction * du > 0.0))
        return keep

    def _reference_at(self, time_s: float, body: Rotation) -> tuple[Rotation, Vector, Vector]:
        """Reference attitude, rate ω_R (rad/s) and ω̇_R (rad/s²), reference frame, at time_s."""
        c = self._config
        if c.max_slew_rate <= 0.0:
            self._reference = self._target
            return self._target, np.zeros(3), np.zeros(3)
        if self._slew is None:
            start = self._reference if self._reference is not None else body
            rotvec = np.asarray((start.inv() * self._target).as_rotvec(), dtype=np.float64)
            angle = float(np.linalg.norm(rotvec))  # ≤ π: the short way
            axis = rotvec / angle if angle > 0.0 else np.zeros(3)
            self._slew = _Slew(start, time_s, axis, angle)
        s = self._slew
        turned, rate, accel = slew_profile(s.angle_rad, c.max_slew_rate, c.max_slew_accel,
                                           time_s - s.t0_s)
        if turned >= s.angle_rad:
            self._reference = self._target
        else:
            self._reference = s.start * Rotation.from_rotvec(s.axis * turned)
        return self._reference, s.axis * rate, s.axis * accel

    def allocate(self, torque_body: Sequence[float],
                 wheel_speeds_rad_s: Sequence[float]) -> tuple[Vector, float]:
        """Motor torques u (N·m, shape (N,)) exerting `torque_body` on the body, and the scale
        of the body torque (1: exerted whole).

        `G u = −L_r` by the pseudo-inverse, scaled by one factor ≤ 1 if any |u_i| exceeds its
        limit (keeping the body torque's direction); the null-space speed term (no body torque)
        takes only the margin the attitude leaves, scaled down as far as it must (§10).
        """
        c = self._config
        u = -self._g_pinv @ np.asarray(torque_body, dtype=np.float64)
        ratio = float(np.max(np.abs(u) / self._max_torque))
        if ratio > 1.0:  # the attitude alone saturates: no margin for the null-space term
            return u / ratio, 1.0 / ratio
        if c.null_space_on and self._wheel_inertia is not None:
            speeds = np.asarray(wheel_speeds_rad_s, dtype=np.float64)
            bias = c.null_space.speed * np.sign(speeds)
            n = -c.null_space.gain * (self._null_projector
                                      @ (self._wheel_inertia * (speeds - bias)))
            u = u + null_margin(u, n, self._max_torque) * n
        return u, 1.0


def null_margin(u: Vector, n: Vector, limit: Vector) -> float:
    """The largest α in [0, 1] with |u_i + α n_i| ≤ limit_i for every wheel (|u_i| ≤ limit_i)."""
    room = np.where(n > 0.0, limit - u, np.where(n < 0.0, -limit - u, np.inf))
    with np.errstate(divide='ignore', invalid='ignore'):
        bounds = np.where(n != 0.0, room / n, np.inf)
    return float(min(1.0, max(0.0, float(np.min(bounds)))))


def feedback_torque(gains: GainParams, inertia: NDArray[np.float64], sigma: Vector,
                    rate_body: Vector, rate_ref_body: Vector, accel_ref_body: Vector,
                    wheel_momentum_body: Vector, integral: Vector,
                    response_inertia: NDArray[np.float64] | None = None) -> Vector:
    """L_r of doc/model.md §10, N·m, body frame (all inputs body frame, SI; integral ∫σ dt, s).

    `inertia` is J, in H_B = J ω + h; `response_inertia` (default J) the inertia with which the
    body answers the wheels' torque, [I_RW] with coupled wheels: it takes J's place in z, in the
    feed-forward and in V, and the Lyapunov rate stays −P |δω + K_I z|².
    """
    j_r = inertia if response_inertia is None else response_inertia
    delta = rate_body - rate_ref_body
    z = gains.k * integral + j_r @ delta
    # α = ω_R − K_I z, with the MINUS sign: the Lyapunov rate V̇ = (δω + K_I z)ᵀ(J δω̇ + K σ)
    # loses the gyroscopic term only then (it becomes sᵀ(s × H) = 0 with s = δω + K_I z).
    # Basilisk's mrpFeedback adds +K_I z here; with large wheel momentum that slows or stalls
    # convergence.
    alpha = rate_ref_body - gains.ki * z
    return (-gains.k * sigma - gains.p * delta - gains.p * gains.ki * z
            + j_r @ (accel_ref_body - cross(rate_body, rate_ref_body))
            + cross(alpha, inertia @ rate_body + wheel_momentum_body))


def lyapunov(gains: GainParams, inertia: NDArray[np.float64], sigma: Vector, delta_rate: Vector,
             integral: Vector) -> float:
    """V = ½ δωᵀJδω + 2K ln(1 + σᵀσ) + ½ K_I zᵀz (Schaub & Junkins, Example 8.14), J."""
    z = gains.k * integral + inertia @ delta_rate
    return float(0.5 * delta_rate @ inertia @ delta_rate
                 + 2.0 * gains.k * math.log1p(float(sigma @ sigma)) + 0.5 * gains.ki * z @ z)
