"""The spacecraft rigid body under its wheels' wrench and momentum (doc/model.md §9), no ROS.

`SpacecraftConfig` and its table `SPACECRAFT` are spacecraft_node's parameters (doc/interface.md);
`Spacecraft` integrates the attitude from every wheel's `wrench` and `momentum` messages. The
bounds and the checks shared with the controller (inertia matrix, quaternion, wheel
namespaces) live in `rw_ros.model.bounds`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rw_ros.model.bounds import (  # noqa: F401 (re-exported: the nodes and tests take them here)
    IDENTITY_XYZW,
    MAX_BODY_RATE_RAD_S,
    MAX_EXTERNAL_TORQUE_NM,
    MAX_INERTIA_KG_M2,
    MAX_QUATERNION_COMPONENT,
    MAX_RATE_HZ,
    MAX_WHEEL_MOMENTUM_NMS,
    MAX_WHEEL_SPEED_RAD_S,
    MAX_WHEEL_TORQUE_NM,
    MAX_WHEELS,
    MIN_RATE_HZ,
    check_inertia,
    check_quaternion,
    check_wheel_names,
    unit_quaternion,
)
from rw_ros.model.floatvec import (
    M3,
    Q4,
    V3,
    ZERO,
    add,
    mat_t_vec,
    mat_vec,
    quat_matrix,
    quat_rate,
    sub,
)
from rw_ros.params.errors import ParameterError
from rw_ros.params.specs import (
    BOOL,
    DOUBLE,
    DOUBLE_ARRAY,
    STRING_ARRAY,
    ParamTable,
    param,
)

Vector = NDArray[np.float64]



@dataclass(frozen=True)
class ClockParams:
    """Whether and how fast the spacecraft paces `/clock`."""

    publish: bool = param(False, BOOL, '-', 'publish /clock (all nodes then use sim time)')
    speed: float = param(1.0, DOUBLE, '-', 'simulated seconds per wall second when publishing '
                         '/clock; 0.0: as fast as the wheels keep up', low=0.0, runtime=True)


@dataclass(frozen=True)
class SpacecraftConfig:
    """Every parameter of spacecraft_node, validated; see doc/interface.md for the contract."""

    inertia: tuple[float, ...] = param(
        (), DOUBLE_ARRAY, 'kg·m²', 'inertia about the centre of mass, wheels included, nine '
        'doubles row-major (symmetric, positive definite, a rigid body\'s: I1 + I2 >= I3)',
        length=9, required=True, low=-MAX_INERTIA_KG_M2, high=MAX_INERTIA_KG_M2)
    wheels: tuple[str, ...] = param(
        (), STRING_ARRAY, '-', "wheel namespaces, e.g. ['/rw1', '/rw2', '/rw3']", required=True)
    initial_attitude: tuple[float, ...] = param(
        IDENTITY_XYZW, DOUBLE_ARRAY, '-', 'attitude of body in inertial at start, x y z w '
        '(normalised on start; not zero)', length=4, low=-MAX_QUATERNION_COMPONENT,
        high=MAX_QUATERNION_COMPONENT)
    initial_rate: tuple[float, ...] = param(
        (0.0, 0.0, 0.0), DOUBLE_ARRAY, 'rad/s', 'body rates at start, body frame', length=3,
        low=-MAX_BODY_RATE_RAD_S, high=MAX_BODY_RATE_RAD_S)
    publish_rate: float = param(100.0, DOUBLE, 'Hz', 'imu and angular_momentum rate',
                                low=MIN_RATE_HZ, high=MAX_RATE_HZ)
    wheel_timeout: float = param(0.5, DOUBLE, 's', 'a wheel silent this long exerts nothing '
                                 'until heard again', low=0.0, low_open=True, runtime=True)
    clock: ClockParams = field(default_factory=ClockParams)

    @property
    def inertia_matrix(self) -> NDArray[np.float64]:
        """Inertia J, kg·m², shape (3, 3), body frame."""
        return np.array(self.inertia, dtype=np.float64).reshape(3, 3)


def _check_relations(c: SpacecraftConfig, source: str) -> None:
    """Checks that involve more than one element or parameter."""
    check_inertia('inertia', c.inertia, source)
    check_wheel_names('wheels', c.wheels, source)
    check_quaternion('initial_attitude', c.initial_attitude, source)


SPACECRAFT: ParamTable[SpacecraftConfig] = ParamTable(SpacecraftConfig, _check_relations)
"""spacecraft_node's parameter table."""


@dataclass(frozen=True)
class BodyState:
    """The spacecraft at `time_s` (SI; vectors numpy shape (3,), quaternion x y z w)."""

    time_s: float
    attitude_xyzw: Vector  # body in inertial, unit
    rate_body_rad_s: Vector  # ω, body frame
    accel_body_rad_s2: Vector  # mean ω̇ over the step that ended at time_s, body frame
    momentum_inertial: Vector  # total H = R(q) (J ω + h), N·m·s, inertial frame
    wheel_momentum_body: Vector  # h = Σ h_i, N·m·s, body frame
    wheels_heard: tuple[str, ...]  # wheels whose messages covered the whole last step
    wheels_timed_out: tuple[str, ...]  # silent longer than wheel_timeout: exert nothing
    rejected_messages: int  # non-finite, beyond bounds, unknown wheel, or older than applied
    physics_errors: int = 0  # steps whose result was not finite: the state was kept instead


@dataclass
class _Segment:
    """One wheel's contribution over (start, end]: h linear from h0 to h1, wrench torque held.

    `wrench` is None for a fresh start (a wheel heard for the first time, or again after a
    gap): its momentum enters the total without any torque on the body.
    """

    start: float
    end: float
    h0: V3
    h1: V3
    wrench: V3 | None

    def h_at(self, t: float) -> V3:
        """Wheel momentum at t within the segment, N·m·s, body frame."""
        if t >= self.end or self.end <= self.start:
            return self.h1
        f = max(t - self.start, 0.0) / (self.end - self.start)
        h0, h1 = self.h0, self.h1
        return (h0[0] + (h1[0] - h0[0]) * f, h0[1] + (h1[1] - h0[1]) * f,
                h0[2] + (h1[2] - h0[2]) * f)


class _Track:
    """The messages of one wheel: pairs wrench and momentum by stamp into segments."""

    def __init__(self) -> None:
        self.segments: list[_Segment] = []
        self.pending: dict[int, list[V3 | None]] = {}  # stamp ns -> [wrench, momentum]
        self.last_stamp_s = -math.inf  # stamp of the last segment formed
        self.h_now: V3 = ZERO  # momentum at the integrator's time
        self.heard = False

    def h_at(self, t: float) -> V3:
        """Wheel momentum at t (≥ the integrator's time), held beyond the last segment."""
        h = self.h_now
        for seg in self.segments:
            if t <= seg.start:
                return h
            if t <= seg.end:
                return seg.h_at(t)
            h = seg.h1
        return h

    def impulse(self, t0: float, t1: float) -> V3:
        """∫ wrench torque dt over [t0, t1], N·m·s, body frame (fresh starts exert nothing)."""
        total = ZERO
        for seg in self.segments:
            if seg.wrench is not None:
                overlap = min(seg.end, t1) - max(seg.start, t0)
                if overlap > 0.0:
                    total = add(total, seg.wrench, overlap)
        return total

    def covered_until(self) -> float:
        """Time up to which this wheel's messages are complete, s."""
        return self.segments[-1].end if self.segments else self.last_stamp_s


_EPS_S = 1e-9  # stamps come in whole nanoseconds: closer than this is the same instant


class Spacecraft:
    """The rigid body of doc/model.md §9 with N wheels, stepped at the wheels' period.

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
        j = config.inertia_matrix
        self._j: M3 = tuple(j.ravel().tolist())  # type: ignore[assignment]
        self._j_inv: M3 = tuple(np.linalg.inv(j).ravel().tolist())  # type: ignore[assignment]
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
        q = Rotation.from_quat(c.initial_attitude).as_quat()
        self._q: Q4 = tuple(float(v) for v in q)  # type: ignore[assignment]
        self._t = 0.0
        self._tracks = [_Track() for _ in c.wheels]
        self._h_inertial = mat_vec(quat_matrix(self._q), mat_vec(self._j, c.initial_rate))
        self._accel: V3 = ZERO
        self._ext: V3 = ZERO
        self._rejected = 0
        self._physics_errors = 0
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

    def wheel_telemetry(self, wheel: str, stamp_s: float, torque_body: Sequence[float],
                        momentum_body: Sequence[float]) -> bool:
        """Take a wheel's `wrench` torque and `momentum` of one stamp at once (as the offline
        loop has them); the same as the two calls, False (counted) if either is refused."""
        index = self._index.get(wheel)
        wrench = _vector3(torque_body, MAX_WHEEL_TORQUE_NM)
        h = _vector3(momentum_body, MAX_WHEEL_MOMENTUM_NMS)
        track = self._tracks[index] if index is not None else None
        if (track is None or wrench is None or h is None or not math.isfinite(stamp_s)
                or stamp_s <= track.last_stamp_s + _EPS_S / 2
                or round(stamp_s * 1e9) in track.pending):
            self._rejected += 1
            return False
        if track.pending:
            track.pending.clear()  # older halves: they will never pair
        self._add_segment(track, stamp_s, wrench, h)
        return True

    def set_external_torque(self, torque_body: Sequence[float]) -> bool:
        """Hold an external torque (N·m, body frame) from now on; False if non-finite or beyond
        MAX_EXTERNAL_TORQUE_NM."""
        v = _vector3(torque_body, MAX_EXTERNAL_TORQUE_NM)
        if v is None:
            self._rejected += 1
            return False
        self._ext = v
        return True

    def _receive(self, wheel: str, stamp_s: float, values: Sequence[float], slot: int) -> bool:
        index = self._index.get(wheel)
        v = _vector3(values, MAX_WHEEL_TORQUE_NM if slot == 0 else MAX_WHEEL_MOMENTUM_NMS)
        track = self._tracks[index] if index is not None else None
        if (track is None or v is None or not math.isfinite(stamp_s)
                or stamp_s <= track.last_stamp_s + _EPS_S / 2):
            self._rejected += 1
            return False
        key = round(stamp_s * 1e9)
        entry = track.pending.setdefault(key, [None, None])
        if entry[slot] is not None:
            self._rejected += 1
            return False
        entry[slot] = v
        wrench, h = entry
        if wrench is not None and h is not None:
            del track.pending[key]
            if track.pending:  # drop halves older than this pair: they will never pair
                track.pending = {k: e for k, e in track.pending.items() if k > key}
            self._add_segment(track, stamp_s, wrench, h)
        return True

    def _add_segment(self, track: _Track, stamp_s: float, wrench: V3, h: V3) -> None:
        """Append a wheel's message pair as a segment, or start it fresh."""
        last = track.covered_until()
        fresh = (not track.heard or last < self._t - _EPS_S
                 or stamp_s - last > self._config.wheel_timeout)
        track.heard = True
        track.last_stamp_s = stamp_s
        if not fresh:
            track.segments.append(_Segment(last, stamp_s, track.h_at(last), h, wrench))
        elif stamp_s <= self._t + _EPS_S:  # at or before the integrator's time: join H now
            jump = mat_vec(quat_matrix(self._q), sub(h, track.h_now))
            self._h_inertial = add(self._h_inertial, jump)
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

    def _wheel_h(self, t: float) -> V3:
        total = ZERO
        for tr in self._tracks:
            total = add(total, tr.h_at(t))
        return total

    def _wheel_terms(self, t0: float, t1: float) -> tuple[V3, V3, V3, V3]:
        """Σ h at t0, mid-step and t1, and the mean torque on H over [t0, t1] (body frame).

        The torque is `τ_ext + Σ (impulse_i + Δh_i) / dt`: the wrench's reaction part cancels
        the momentum change, what remains is the imbalance (and a restarted wheel's jump).
        """
        dt = t1 - t0
        tm = t0 + 0.5 * dt
        x0 = y0 = z0 = xm = ym = zm = x1 = y1 = z1 = ix = iy = iz = 0.0
        for tr in self._tracks:
            segs = tr.segments
            if len(segs) == 1 and segs[0].start == t0 and segs[0].end == t1:
                seg = segs[0]  # the usual case: one wheel period, aligned with the step
                a, b = seg.h0, seg.h1
                ha, hm, hb = a, ((a[0] + b[0]) * 0.5, (a[1] + b[1]) * 0.5,
                                 (a[2] + b[2]) * 0.5), b
                if seg.wrench is not None:
                    w = seg.wrench
                    ix, iy, iz = ix + w[0] * dt, iy + w[1] * dt, iz + w[2] * dt
            else:
                ha, hm, hb = tr.h_now, tr.h_at(tm), tr.h_at(t1)
                ix, iy, iz = add((ix, iy, iz), tr.impulse(t0, t1))
            x0, y0, z0 = x0 + ha[0], y0 + ha[1], z0 + ha[2]
            xm, ym, zm = xm + hm[0], ym + hm[1], zm + hm[2]
            x1, y1, z1 = x1 + hb[0], y1 + hb[1], z1 + hb[2]
        e = self._ext
        torque = (e[0] + (ix + x1 - x0) / dt, e[1] + (iy + y1 - y0) / dt,
                  e[2] + (iz + z1 - z0) / dt)
        return (x0, y0, z0), (xm, ym, zm), (x1, y1, z1), torque

    def _rate_from(self, q: Q4, h_inertial: V3, h: V3) -> V3:
        """ω = J⁻¹ (R(q)ᵀ H_N − h), rad/s, body frame."""
        return mat_vec(self._j_inv, sub(mat_t_vec(quat_matrix(q), h_inertial), h))

    def advance(self, t_end_s: float) -> BodyState:
        """Integrate from `time_s` to `t_end_s` in one RK4 step with what has been received.

        Call it at the wheels' period (every stamp), or a divisor of it.
        """
        t0 = self._t
        dt = t_end_s - t0
        if dt <= 0.0:
            return self.state()
        h0, h_mid, h1, torque = self._wheel_terms(t0, t_end_s)
        rate0 = self._rate_from(self._q, self._h_inertial, h0)
        hs = (h0, h_mid, h1)
        q, big_h = self._rk4(self._q, self._h_inertial, torque, hs, dt)
        norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
        q = (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)
        rate1 = self._rate_from(q, big_h, h1)
        accel = ((rate1[0] - rate0[0]) / dt, (rate1[1] - rate0[1]) / dt,
                 (rate1[2] - rate0[2]) / dt)
        finite = math.isfinite(math.fsum((*q, *big_h, *rate1, *accel)))
        if finite:
            self._q, self._h_inertial, self._accel = q, big_h, accel
        else:  # never a non-finite state: keep the last one, and say so (physics_errors)
            self._physics_errors += 1
            self._accel = ZERO
        self._t = t_end_s
        self._consume(t_end_s)
        # Σ h at t_end is h1 and the rate from it rate1, as `state` would compute them again
        return self._state(h1, rate1) if finite else self.state()

    def _rk4(self, q: Q4, big_h: V3, torque_body: V3, hs: tuple[V3, V3, V3],
             dt: float) -> tuple[Q4, V3]:
        """One classical RK4 step of dq/dt = ½ q ⊗ ω, dH_N/dt = R(q) τ_B; h at t0, mid, end."""
        j_inv = self._j_inv

        def f(qs: Q4, hn: V3, h: V3) -> tuple[Q4, V3]:
            r = quat_matrix(qs)
            rate = mat_vec(j_inv, sub(mat_t_vec(r, hn), h))
            return quat_rate(qs, rate), mat_vec(r, torque_body)

        def at(s: float, dq: Q4, dh: V3) -> tuple[Q4, V3]:
            return ((q[0] + s * dq[0], q[1] + s * dq[1], q[2] + s * dq[2], q[3] + s * dq[3]),
                    add(big_h, dh, s))

        k1 = f(q, big_h, hs[0])
        k2 = f(*at(0.5 * dt, *k1), hs[1])
        k3 = f(*at(0.5 * dt, *k2), hs[1])
        k4 = f(*at(dt, *k3), hs[2])
        s = dt / 6.0
        dq = tuple(a + 2.0 * b + 2.0 * c + d
                   for a, b, c, d in zip(k1[0], k2[0], k3[0], k4[0], strict=True))
        dh = tuple(a + 2.0 * b + 2.0 * c + d
                   for a, b, c, d in zip(k1[1], k2[1], k3[1], k4[1], strict=True))
        return at(s, dq, dh)  # type: ignore[arg-type]

    def _consume(self, t: float) -> None:
        """Drop what the step used; flag wheels heard over it and wheels timed out."""
        heard, timed_out = [], []
        timeout = self._config.wheel_timeout
        for ns, tr in zip(self._config.wheels, self._tracks, strict=True):
            tr.h_now = tr.h_at(t)
            if tr.segments and tr.segments[-1].end <= t + _EPS_S:
                tr.last_stamp_s = tr.segments[-1].end
                tr.segments.clear()
            else:
                tr.segments = [s for s in tr.segments if s.end > t + _EPS_S]
            covered = tr.covered_until()
            if covered >= t - _EPS_S:
                heard.append(ns)
            elif t - covered > timeout:
                timed_out.append(ns)
        self._heard, self._timed_out = tuple(heard), tuple(timed_out)

    def state(self) -> BodyState:
        """The body now: attitude, rates, acceleration of the last step, momenta, wheel flags."""
        h = self._wheel_h(self._t)
        return self._state(h, self._rate_from(self._q, self._h_inertial, h))

    def _state(self, h: V3, rate: V3) -> BodyState:
        """The body now, given Σ h (N·m·s) and the rate from it (rad/s), body frame."""
        return BodyState(self._t, np.array(self._q), np.array(rate), np.array(self._accel),
                         np.array(self._h_inertial), np.array(h), self._heard, self._timed_out,
                         self._rejected, self._physics_errors)


def _vector3(values: Sequence[float], bound: float = math.inf) -> V3 | None:
    """A finite 3-vector with no component beyond `bound` as a tuple of floats, or None."""
    try:
        if isinstance(values, np.ndarray):
            values = values.tolist()
        a, b, c = values
        a, b, c = float(a), float(b), float(c)
    except (TypeError, ValueError):
        return None
    if abs(a) <= bound and abs(b) <= bound and abs(c) <= bound and math.isfinite(a + b + c):
        return (a, b, c)
    return None
