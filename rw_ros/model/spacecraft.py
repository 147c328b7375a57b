"""The spacecraft rigid body under its wheels' wrench and momentum (MODEL.md §9), no ROS.

`SpacecraftConfig` and its table `SPACECRAFT` are spacecraft_node's parameters (INTERFACE.md);
`Spacecraft` integrates the attitude from every wheel's `wrench` and `momentum` messages. The
checks shared with the controller (inertia matrix, quaternion, wheel namespaces) live here.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rw_ros.model.errors import ParameterError
from rw_ros.model.specs import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    STRING_ARRAY,
    ParamTable,
    param,
)

Vector = NDArray[np.float64]

IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
_NAMESPACE = re.compile(r'(/[A-Za-z_][A-Za-z0-9_]*)+\Z')


@dataclass(frozen=True)
class ClockParams:
    """Whether and how fast the spacecraft paces `/clock`."""

    publish: bool = param(False, BOOL, '-', 'publish /clock (all nodes then use sim time)')
    speed: float = param(1.0, DOUBLE, '-', 'simulated seconds per wall second when publishing '
                         '/clock; 0.0: as fast as the wheels keep up', low=0.0, runtime=True)


@dataclass(frozen=True)
class SpacecraftConfig:
    """Every parameter of spacecraft_node, validated; see INTERFACE.md for the contract."""

    inertia: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'kg·m²', 'inertia about the centre of mass, wheels included, nine '
        'doubles row-major (symmetric, positive definite)', length=9, required=True)
    wheels: tuple[str, ...] = param(
        (), STRING_ARRAY, '-', "wheel namespaces, e.g. ['/rw1', '/rw2', '/rw3']", required=True)
    initial_attitude: tuple[float, ...] = param(
        IDENTITY_XYZW, DOUBLE_ARRAY, '-', 'attitude of body in inertial at start, x y z w '
        '(normalised on start; not zero)', length=4)
    initial_rate: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), DOUBLE_ARRAY, 'rad/s', 'body rates at start, body frame', length=3)
    publish_rate: float = param(100.0, DOUBLE, 'Hz', 'imu and angular_momentum rate',
                                low=0.0, low_open=True)
    wheel_timeout: float = param(0.5, DOUBLE, 's', 'a wheel silent this long exerts nothing '
                                 'until heard again', low=0.0, low_open=True, runtime=True)
    clock: ClockParams = field(default_factory=ClockParams)

    @property
    def inertia_matrix(self) -> NDArray[np.float64]:
        """Inertia J, kg·m², shape (3, 3), body frame."""
        return np.array(self.inertia, dtype=np.float64).reshape(3, 3)


# ------------------------------------------------ checks shared with the controller
def check_inertia(name: str, values: Sequence[float], source: str) -> None:
    """Refuse an inertia (nine doubles, row-major) that is not symmetric positive definite."""
    j = np.array(values, dtype=np.float64).reshape(3, 3)
    scale = float(np.max(np.abs(j)))
    if scale == 0.0 or float(np.max(np.abs(j - j.T))) > 1e-9 * scale:
        raise ParameterError(name, list(values), 'a symmetric matrix (row-major, J[i][j] = '
                             'J[j][i]), kg·m²', source)
    eig = np.linalg.eigvalsh(j)
    if eig[0] <= 1e-12 * scale:
        raise ParameterError(name, list(values), 'positive definite (eigenvalues '
                             f'{", ".join(f"{e:.6g}" for e in eig)} must all be > 0), kg·m²',
                             source)


def check_quaternion(name: str, values: Sequence[float], source: str) -> None:
    """Refuse a quaternion (x y z w) that cannot be normalised."""
    if math.sqrt(math.fsum(v * v for v in values)) < 1e-9:
        raise ParameterError(name, list(values), 'a non-zero quaternion x, y, z, w '
                             '(normalised on start)', source)


def check_wheel_names(name: str, wheels: Sequence[str], source: str) -> None:
    """Refuse an empty wheel list, duplicates, or names that are not ROS namespaces."""
    if not wheels:
        raise ParameterError(name, list(wheels), "at least one wheel namespace, e.g. ['/rw1']",
                             source)
    for ns in wheels:
        if not _NAMESPACE.match(ns):
            raise ParameterError(name, list(wheels), f'namespaces like /rw1 ({ns!r} is not '
                                 'one)', source)
    if len(set(wheels)) != len(wheels):
        raise ParameterError(name, list(wheels), 'each wheel namespace once', source)


def _check_relations(c: SpacecraftConfig, source: str) -> None:
    """Checks that involve more than one element or parameter."""
    check_inertia('inertia', c.inertia, source)
    check_wheel_names('wheels', c.wheels, source)
    check_quaternion('initial_attitude', c.initial_attitude, source)


SPACECRAFT: ParamTable[SpacecraftConfig] = ParamTable(SpacecraftConfig, _check_relations)
"""spacecraft_node's parameter table."""


# ----------------------------------------------------------------- quaternion algebra (hot loop)
# scipy's Rotation is used where an attitude is built or compared (start, error, output); inside
# the integrator's stages it costs about 20 µs a call (object construction and checks), which at
# four stages per step would dominate `rw-ros loop`. These few lines of numpy on 4-vectors are
# the same algebra (x y z w, v_inertial = R(q) v_body, as scipy and ROS).
def quat_matrix(q: Vector) -> NDArray[np.float64]:
    """Rotation matrix R(q) of a unit quaternion x y z w (body to inertial), shape (3, 3)."""
    x, y, z, w = q
    return np.array([
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
        [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
        [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)]])


def quat_rate(q: Vector, rate_body: Vector) -> Vector:
    """dq/dt = ½ q ⊗ (ω, 0) for body rates ω (rad/s, body frame), x y z w."""
    x, y, z, w = q
    a, b, c = rate_body
    return 0.5 * np.array([w * a + y * c - z * b,
                           w * b + z * a - x * c,
                           w * c + x * b - y * a,
                           -x * a - y * b - z * c])


@dataclass(frozen=True)
class BodyState:
    """The spacecraft at `time_s` (SI; vectors shape (3,), quaternion x y z w)."""

    time_s: float
    attitude_xyzw: Vector  # body in inertial, unit
    rate_body_rad_s: Vector  # ω, body frame
    accel_body_rad_s2: Vector  # mean ω̇ over the step that ended at time_s, body frame
    momentum_inertial: Vector  # total H = R(q) (J ω + h), N·m·s, inertial frame
    wheel_momentum_body: Vector  # h = Σ h_i, N·m·s, body frame
    wheels_heard: tuple[str, ...]  # wheels whose messages covered the whole step
    wheels_timed_out: tuple[str, ...]  # silent longer than wheel_timeout: exert nothing
    rejected_messages: int  # non-finite, unknown wheel, or older than what was applied


@dataclass
class _Segment:
    """One wheel's contribution over (start, end]: h linear from h0 to h1, wrench torque held.

    `wrench` is None for a fresh start (a wheel heard for the first time, or again after a
    gap): its momentum enters the total without any torque on the body.
    """

    start: float
    end: float
    h0: Vector
    h1: Vector
    wrench: Vector | None

    def h_at(self, t: float) -> Vector:
        """Wheel momentum at t within the segment, N·m·s, body frame."""
        if self.end <= self.start:
            return self.h1
        f = (t - self.start) / (self.end - self.start)
        return self.h0 + (self.h1 - self.h0) * min(max(f, 0.0), 1.0)


class _Track:
    """The messages of one wheel: pairs wrench and momentum by stamp into segments."""

    def __init__(self) -> None:
        self.segments: list[_Segment] = []
        self.pending: dict[int, list[Vector | None]] = {}  # stamp ns -> [wrench, momentum]
        self.last_stamp_s = -math.inf  # stamp of the last segment formed
        self.h_now = np.zeros(3)  # momentum at the integrator's time
        self.heard = False

    def h_at(self, t: float) -> Vector:
        """Wheel momentum at t (≥ the integrator's time), held beyond the last segment."""
        h = self.h_now
        for seg in self.segments:
            if t <= seg.start:
                return h
            if t <= seg.end:
                return seg.h_at(t)
            h = seg.h1
        return h

    def impulse(self, t0: float, t1: float) -> Vector:
        """∫ wrench torque dt over [t0, t1], N·m·s, body frame (fresh starts exert nothing)."""
        total = np.zeros(3)
        for seg in self.segments:
            if seg.wrench is None or seg.end <= seg.start:
                continue
            overlap = min(seg.end, t1) - max(seg.start, t0)
            if overlap > 0.0:
                total += seg.wrench * overlap
        return total

    def covered_until(self) -> float:
        """Time up to which this wheel's messages are complete, s."""
        return self.segments[-1].end if self.segments else self.last_stamp_s


_EPS_S = 1e-9  # stamps come in whole nanoseconds: closer than this is the same instant


class Spacecraft:
    """The rigid body of MODEL.md §9 with N wheels, stepped at the wheels' period.

    State: attitude q (body in inertial) and the total angular momentum H of body and wheels.
    It is kept in inertial components, `H_N = R(q) H_B`, which the equations conserve exactly
    without external torque or imbalance: `dH_N/dt = R(q) τ_B`, and the integrator keeps it to
    rounding, whatever the attitude error. Body rates follow as `ω = J⁻¹ (R(q)ᵀ H_N − h)`.

    Each wheel reports its `wrench` (torque averaged over the period ending at its stamp, which
    contains the reaction torque −ḣ) and its `momentum` h at that stamp. A pair with the same
    stamp forms a segment over (previous stamp, stamp]: h linear across it, the wrench held.
    Over a step the body torque on H is `Σ (wrench_i + ḣ_i) + τ_ext` (the reaction part
    cancels; the imbalance part remains). A wheel heard for the first time, or again after a
    gap longer than `wheel_timeout`, starts fresh: its momentum joins H without a torque on the
    body (the body rate does not jump). A silent wheel exerts nothing and holds its h.
    """

    def __init__(self, config: SpacecraftConfig) -> None:
        self._config = config
        self._j = config.inertia_matrix
        self._j_inv = np.linalg.inv(self._j)
        self._index = {ns: i for i, ns in enumerate(config.wheels)}
        self.reset()

    @property
    def config(self) -> SpacecraftConfig:
        """The validated configuration in force."""
        return self._config

    def update_config(self, config: SpacecraftConfig) -> None:
        """Take run-time changes (wheel_timeout, clock.speed); structural ones are refused."""
        for name in ('inertia', 'wheels', 'initial_attitude', 'initial_rate'):
            if getattr(config, name) != getattr(self._config, name):
                raise ParameterError(name, getattr(config, name), 'read-only while running')
        self._config = config

    def reset(self) -> None:
        """Back to the initial attitude and rate, every wheel unheard (h = 0), no torque."""
        from scipy.spatial.transform import Rotation

        c = self._config
        self._q = np.asarray(Rotation.from_quat(c.initial_attitude).as_quat(), dtype=np.float64)
        self._t = 0.0
        self._tracks = [_Track() for _ in c.wheels]
        rate = np.array(c.initial_rate, dtype=np.float64)
        self._h_inertial = quat_matrix(self._q) @ (self._j @ rate)
        self._accel = np.zeros(3)
        self._ext = np.zeros(3)
        self._rejected = 0
        self._heard: tuple[str, ...] = ()
        self._timed_out: tuple[str, ...] = ()

    @property
    def time_s(self) -> float:
        """Model time the body has been integrated to, s."""
        return self._t

    @property
    def wheels(self) -> tuple[str, ...]:
        """Wheel namespaces, in the order of the config."""
        return self._config.wheels

    # ----------------------------------------------------------------- inputs
    def wheel_wrench(self, wheel: str, stamp_s: float, torque_body: Sequence[float]) -> bool:
        """Take a wheel's `wrench` torque (N·m, body frame, mean over the period ending at stamp).

        False (and counted) for an unknown wheel, a non-finite value or a stale stamp.
        """
        return self._receive(wheel, stamp_s, torque_body, 0)

    def wheel_momentum(self, wheel: str, stamp_s: float, momentum_body: Sequence[float]) -> bool:
        """Take a wheel's `momentum` h at its stamp (N·m·s, body frame); False if refused."""
        return self._receive(wheel, stamp_s, momentum_body, 1)

    def set_external_torque(self, torque_body: Sequence[float]) -> bool:
        """Hold an external torque (N·m, body frame) from now on; False if non-finite."""
        v = _vector3(torque_body)
        if v is None:
            self._rejected += 1
            return False
        self._ext = v
        return True

    def _receive(self, wheel: str, stamp_s: float, values: Sequence[float], slot: int) -> bool:
        index = self._index.get(wheel)
        v = _vector3(values)
        track = self._tracks[index] if index is not None else None
        if (track is None or v is None or not math.isfinite(stamp_s)
                or stamp_s <= track.last_stamp_s + _EPS_S / 2):
            self._rejected += 1
            return False
        entry = track.pending.setdefault(round(stamp_s * 1e9), [None, None])
        if entry[slot] is not None:
            self._rejected += 1
            return False
        entry[slot] = v
        if entry[0] is not None and entry[1] is not None:
            track.pending = {k: e for k, e in track.pending.items() if k > stamp_s * 1e9 + 0.5}
            self._add_segment(track, stamp_s, entry[0], entry[1])
        return True

    def _add_segment(self, track: _Track, stamp_s: float, wrench: Vector, h: Vector) -> None:
        """Append a wheel's message pair as a segment, or start it fresh."""
        last = track.covered_until()
        fresh = (not track.heard or last < self._t - _EPS_S
                 or stamp_s - last > self._config.wheel_timeout)
        track.heard = True
        track.last_stamp_s = stamp_s
        if not fresh:
            track.segments.append(_Segment(last, stamp_s, track.h_at(last), h, wrench))
        elif stamp_s <= self._t + _EPS_S:  # at or before the integrator's time: join H now
            self._h_inertial = self._h_inertial + quat_matrix(self._q) @ (h - track.h_now)
            track.h_now = h
            track.segments.clear()
        else:
            start = max(self._t, last)
            track.segments.append(_Segment(start, stamp_s, track.h_at(start), h, None))

    # ----------------------------------------------------------------- integration
    def ready_time_s(self, now_s: float | None = None) -> float:
        """Latest time every wheel has been heard up to, s (for the node's pacing).

        With `now_s` (the node's clock), wheels silent for longer than `wheel_timeout` before
        it do not hold the body back; if all are silent, `now_s`.
        """
        timeout = self._config.wheel_timeout
        times = [tr.covered_until() for tr in self._tracks
                 if now_s is None or now_s - tr.covered_until() <= timeout]
        if not times:
            return self._t if now_s is None else now_s
        return min(times)

    def _wheel_h(self, t: float) -> Vector:
        total = np.zeros(3)
        for tr in self._tracks:
            total += tr.h_at(t)
        return total

    def _rate_from(self, q: Vector, h_inertial: Vector, h: Vector) -> Vector:
        return self._j_inv @ (quat_matrix(q).T @ h_inertial - h)

    def advance(self, t_end_s: float) -> BodyState:
        """Integrate from `time_s` to `t_end_s` in one RK4 step with what has been received.

        Call it at the wheels' period (every stamp), or a divisor of it.
        """
        t0 = self._t
        dt = t_end_s - t0
        if dt <= 0.0:
            return self.state()
        h0, h_mid, h1 = self._wheel_h(t0), self._wheel_h(t0 + 0.5 * dt), self._wheel_h(t_end_s)
        torque = self._ext + (h1 - h0) / dt
        for tr in self._tracks:
            torque = torque + tr.impulse(t0, t_end_s) / dt
        q, big_h = self._q, self._h_inertial
        rate0 = self._rate_from(q, big_h, h0)
        q, big_h = _rk4(self._rate_from, q, big_h, torque, (h0, h_mid, h1), dt)
        self._q = q / math.sqrt(float(q @ q))
        self._h_inertial = big_h
        self._t = t_end_s
        self._consume(t_end_s)
        self._accel = (self._rate_from(self._q, big_h, h1) - rate0) / dt
        return self.state()

    def _consume(self, t: float) -> None:
        """Drop what the step used; flag wheels heard over it and wheels timed out."""
        heard, timed_out = [], []
        timeout = self._config.wheel_timeout
        for ns, tr in zip(self._config.wheels, self._tracks, strict=True):
            tr.h_now = tr.h_at(t)
            tr.segments = [s for s in tr.segments if s.end > t + _EPS_S]
            covered = tr.covered_until()
            if covered >= t - _EPS_S:
                heard.append(ns)
            elif t - covered > timeout:
                timed_out.append(ns)
        self._heard, self._timed_out = tuple(heard), tuple(timed_out)

    def state(self) -> BodyState:
        """The body now: attitude, rates, acceleration of the last step, momenta, wheel flags."""
        h = sum((tr.h_now for tr in self._tracks), np.zeros(3))
        return BodyState(self._t, self._q.copy(), self._rate_from(self._q, self._h_inertial, h),
                         self._accel.copy(), self._h_inertial.copy(), h, self._heard,
                         self._timed_out, self._rejected)


def _rk4(rate_of, q: Vector, big_h: Vector, torque_body: Vector,
         hs: tuple[Vector, Vector, Vector], dt: float) -> tuple[Vector, Vector]:
    """One classical RK4 step of dq/dt = ½ q ⊗ ω, dH_N/dt = R(q) τ_B; h at t0, mid, end."""
    def f(qs: Vector, hn: Vector, h: Vector) -> tuple[Vector, Vector]:
        return quat_rate(qs, rate_of(qs, hn, h)), quat_matrix(qs) @ torque_body

    k1q, k1h = f(q, big_h, hs[0])
    k2q, k2h = f(q + 0.5 * dt * k1q, big_h + 0.5 * dt * k1h, hs[1])
    k3q, k3h = f(q + 0.5 * dt * k2q, big_h + 0.5 * dt * k2h, hs[1])
    k4q, k4h = f(q + dt * k3q, big_h + dt * k3h, hs[2])
    return (q + dt / 6.0 * (k1q + 2.0 * k2q + 2.0 * k3q + k4q),
            big_h + dt / 6.0 * (k1h + 2.0 * k2h + 2.0 * k3h + k4h))


def _vector3(values: Sequence[float]) -> Vector | None:
    """A finite 3-vector as a float array, or None."""
    try:
        v = np.array(values, dtype=np.float64)
    except (TypeError, ValueError):
        return None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        return None
    return v
