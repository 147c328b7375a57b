"""One physics step as a walk over regimes: each takes a segment of the step or passes it on.

The step's inputs are held (the command current `i_c`, the angle-averaged ripple factor and
cogging, one noise draw, the body's angular acceleration α). The rotor equation
`I ω̇ = τ_m − τ_f − I α` is then solved segment by segment: `REGIMES` lists, in the order they
are tried, every regime with what it covers and how it is solved; `EVENTS` lists the speeds and
instants at which a segment ends. Friction comes from `friction`, the drive's current from
`drive`, the rotor's solutions from `rotor`; nothing here repeats their formulas.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from rw_ros.model.wheel.drive import (
    L_CURRENT,
    L_EMF,
    L_SPEED,
    Limits,
    Piece,
    current_piece,
    limited_current,
    limiter_command,
)
from rw_ros.model.wheel.friction import sliding_friction_nm, stick_friction_nm
from rw_ros.model.wheel.rotor import ExpSegment, Linear2, integrate, phi, time_to

_INF = math.inf
MAX_SEGMENTS = 32
_NO_CURRENT = Piece(0.0, 0.0, -_INF, _INF, 0)


class Step:
    """The held inputs of one step and the state the segments carry forward (SI units)."""

    __slots__ = (
        'inertia', 'alpha', 'has_friction', 'tc', 'ts', 'b', 'ws', 'band', 'has_motor',
        'idle', 'add', 'kt', 'i_c', 'lam', 'tau_d', 'lim', 'wmax', 'h',
        'w', 'i', 't_rem', 'dth', 'w2', 'motor_work', 'friction_work', 'flags',
        'tau_m', 'tau_f', 's0', 'released', 'cache', 'i_settled')

    def __init__(self) -> None:
        for name in self.__slots__:
            setattr(self, name, 0.0)
        self.lim = Limits(_INF, 0.0, 0.0, 1.0, _INF, 0.0)
        self.cache: tuple[float, float, Limits, Piece] | None = None

    # --------------------------------------------------------------- shared pieces
    def direction(self) -> float:
        """Sign of the motion: of ω, or at rest the way the drive breaks away."""
        w = self.w
        return 1.0 if w > 0.0 else -1.0 if w < 0.0 else self.s0

    def coulomb(self, aw: float) -> float:
        """Coulomb plus Stribeck friction magnitude at |ω| = aw, N·m (0 without friction)."""
        if aw >= self.band:  # beyond the band the Stribeck term is below rounding
            return self.tc
        return sliding_friction_nm(aw, self.tc, self.ts, self.ws)

    def piece(self, s: float, aw: float, outward: bool) -> Piece:
        """The lag-free drive current as an affine piece in |ω| (idle: no current)."""
        if not self.has_motor or self.idle:
            return _NO_CURRENT
        c = self.cache  # the piece stays valid inside its interval, for the same inputs
        if (c is not None and c[3].inner < aw < c[3].outer and c[0] == s and c[1] == self.i_c
                and c[2] is self.lim):
            return c[3]
        p = current_piece(s, aw, self.i_c, outward, self.lim)
        self.cache = (s, self.i_c, self.lim, p)
        return p

    def settled(self, s: float, aw: float) -> bool:
        """Whether the driver current equals the lag-free current (snapped to it if so)."""
        if not self.has_motor or self.lam == 0.0 or self.idle or self.i == self.i_settled:
            return True
        p = self.piece(s, aw, True)
        target = s * (p.j0 + p.j1 * aw)
        if abs(self.i - target) <= 1e-15 * (abs(self.i) + abs(target)) + 1e-300:
            self.i = self.i_settled = target
            return True
        return False

    def finish(self, dt: float, w_end: float, dth: float, w2: float, motor_work: float,
               friction_work: float, tau_m: float, i_end: float) -> None:
        """Book a segment of length dt that ends at w_end with motor torque tau_m."""
        self.t_rem -= dt
        self.w = w_end
        self.dth += dth
        self.w2 += w2
        self.motor_work += motor_work
        self.friction_work += friction_work
        self.tau_m = tau_m
        self.i = i_end
        if w_end != 0.0:
            s = 1.0 if w_end > 0.0 else -1.0
            self.tau_f = self.b * w_end + s * self.coulomb(abs(w_end))
        else:
            self.tau_f = stick_friction_nm(tau_m - self.inertia * self.alpha, self.ts)

    def levels(self, s: float, aw: float, inner: float, outer: float,
               slowing: bool) -> float:
        """The next event speed |ω| in the direction of motion (EVENTS), or ±inf."""
        if slowing:
            best = max(inner, 0.0)
            if self.band < aw:
                best = max(best, self.band)
            if 0.0 < self.wmax < aw:
                best = max(best, self.wmax)
            return best
        best = outer
        if aw < self.wmax:
            best = min(best, self.wmax)
        return best


# ------------------------------------------------------------------- regimes
def _stick(st: Step) -> bool:
    """At rest: friction cancels the drive while it is within breakaway (also a lagging one)."""
    if st.w != 0.0 or st.released:
        return False
    rest = st.inertia * st.alpha
    if not st.has_motor:
        d = st.add - rest
        if abs(d) <= st.ts:
            st.finish(st.t_rem, 0.0, 0.0, 0.0, 0.0, 0.0, st.add, 0.0)
            return True
        st.s0 = 1.0 if d > 0.0 else -1.0
        return False
    lim = st.lim
    p = st.piece(1.0, 0.0, True)
    st.flags |= p.flags
    if st.settled(1.0, 0.0):
        d = st.add + st.kt * p.j0 - rest
        if abs(d) <= st.ts:
            st.finish(st.t_rem, 0.0, 0.0, 0.0, 0.0, 0.0, st.add + st.kt * p.j0, p.j0)
            return True
        st.s0 = 1.0 if d > 0.0 else -1.0
        return False

    def drive(i: float) -> float:
        return st.add + st.kt * limited_current(1.0, 0.0, i, lim)[0] - rest

    d0 = drive(st.i)
    if abs(d0) > st.ts:
        st.s0 = 1.0 if d0 > 0.0 else -1.0
        return False
    decay = math.exp(-st.lam * st.t_rem)
    i_end = st.i_c + (st.i - st.i_c) * decay
    d_end = drive(i_end)
    if abs(d_end) <= st.ts:
        i_end = limited_current(1.0, 0.0, i_end, lim)[0]
        st.finish(st.t_rem, 0.0, 0.0, 0.0, 0.0, 0.0, st.add + st.kt * i_end, i_end)
        return True
    sign = 1.0 if d_end > 0.0 else -1.0  # breakaway while the lagging current rises
    i_b = (sign * st.ts - st.add + rest) / st.kt
    t_b = min(st.t_rem, math.log((st.i - st.i_c) / (i_b - st.i_c)) / st.lam)
    st.finish(t_b, 0.0, 0.0, 0.0, 0.0, 0.0, st.add + st.kt * i_b, i_b)
    st.s0 = sign
    st.released = True
    return True


def _net(st: Step, s: float, w: float, p: Piece, cf: float) -> tuple[float, float, float]:
    """(m0, m1, ω̇) of the affine motor torque m0 + m1 ω of a lag-free piece at ω."""
    m0 = st.add + st.kt * s * p.j0
    m1 = st.kt * p.j1
    return m0, m1, (m0 + m1 * w - s * cf - st.b * w) / st.inertia - st.alpha


def _hold(st: Step) -> bool:
    """At wheel.max_speed while the drive pushes outward: the motor torque meets friction."""
    w = st.w
    if st.wmax <= 0.0 or abs(w) != st.wmax:
        return False
    s = 1.0 if w > 0.0 else -1.0
    p = st.piece(s, st.wmax, True)
    if s * _net(st, s, w, p, st.coulomb(st.wmax))[2] <= 0.0:
        return False
    tau_f = st.b * w + s * st.coulomb(st.wmax)
    tau_m = tau_f + st.inertia * st.alpha
    dth = w * st.t_rem
    i_hold = (tau_m - st.add) / st.kt if st.has_motor else 0.0
    st.flags |= L_SPEED
    st.finish(st.t_rem, w, dth, w * w * st.t_rem, tau_m * dth, tau_f * dth, tau_m, i_hold)
    return True


def _affine(st: Step, s: float, m0: float, m1: float, inner: float, outer: float,
            j0: float, j1: float, cf: float) -> None:
    """Solve ω̇ = a0 − k (ω − ω0) exactly up to the next event (EVENTS) or the step's end."""
    w = st.w
    aw = abs(w)
    a0 = (m0 + m1 * w - s * cf - st.b * w) / st.inertia - st.alpha
    k = (st.b - m1) / st.inertia
    t_ev, target = st.t_rem, None
    if a0 != 0.0:
        bound = st.levels(s, aw, inner, outer, s * a0 < 0.0)
        if math.isfinite(bound):
            t = time_to(k, a0, s * bound - w)
            if t < t_ev:
                t_ev, target = t, s * bound
    phi1, phi2, psi = phi(k, t_ev)
    w_end = w + a0 * phi1 if target is None else target
    dth = w * t_ev + a0 * phi2
    w2 = w * w * t_ev + 2.0 * w * a0 * phi2 + a0 * a0 * psi
    st.finish(t_ev, w_end, dth, w2, m0 * dth + m1 * w2, s * cf * dth + st.b * w2,
              m0 + m1 * w_end, s * (j0 + j1 * abs(w_end)))


def _over(st: Step) -> bool:
    """Above a lowered wheel.max_speed with the drive pushing outward: the drive is cut."""
    w = st.w
    if st.wmax <= 0.0 or abs(w) <= st.wmax:
        return False
    s = 1.0 if w > 0.0 else -1.0
    if st.has_motor:
        p = st.piece(s, abs(w), False)
        outward, rest = p.j0 + p.j1 * abs(w) > 0.0, st.add  # cogging and noise stay
    else:
        outward, rest = s * st.add > 0.0, 0.0  # the commanded torque is the drive
    if not outward:
        return False  # the drive pulls it in: the other regimes solve that
    st.flags |= L_SPEED
    _affine(st, s, rest, 0.0, st.wmax, _INF, 0.0, 0.0, st.coulomb(abs(w)))
    return True


def _outside_band(st: Step, s: float, aw: float, a_sign: float) -> bool:
    return aw > st.band or (aw == st.band and s * a_sign > 0.0) or st.band == 0.0


def _lagging(st: Step) -> bool:
    """A driver current settling exponentially, no limit clipping it: closed form."""
    if not st.has_motor or st.lam == 0.0 or st.idle:
        return False
    s = st.direction()
    w = st.w
    aw = abs(w)
    if aw < st.band or aw > st.lim.limiter_speed_rad_s or st.settled(s, aw):
        return False
    lim = st.lim
    cf = st.coulomb(aw)
    i0, i_c, lam = st.i, st.i_c, st.lam
    p = (st.add + st.kt * i_c - s * cf) / st.inertia - st.alpha
    k = st.b / st.inertia
    seg = ExpSegment(w, p, k, st.kt * (i0 - i_c) / st.inertia, lam)
    if aw == st.band and st.band > 0.0 and s * seg.a0 <= 0.0:
        return False
    if aw == lim.limiter_speed_rad_s and s * seg.a0 > 0.0:
        return False
    t_end = st.t_rem
    imax = lim.max_current_a
    clamp = False
    if abs(i_c) > imax and abs(i0) < imax:  # the current reaches the current limit
        t_c = math.log((i0 - i_c) / (math.copysign(imax, i_c) - i_c)) / lam
        if t_c <= t_end:
            t_end, clamp = t_c, True
    # Events on each monotone stretch of ω (it has at most one extremum).
    t_m = seg.extremum()
    t0, w_at, hit = 0.0, w, None
    for stop in ((t_m, t_end) if t_m < t_end else (t_end,)):
        rate = seg.rate(0.5 * (t0 + stop))
        slowing = s * rate < 0.0
        bound = st.levels(s, abs(w_at), -_INF, lim.limiter_speed_rad_s, slowing)
        if math.isfinite(bound) and (bound != abs(w_at) or t0 > 0.0):
            t = seg.crossing(s * bound, stop) if t0 == 0.0 else _shifted(seg, s * bound, t0, stop)
            if t <= stop:
                t_end, hit = t, s * bound
                break
        t0, w_at = stop, seg.speed(stop)
    w_end = seg.speed(t_end) if hit is None else hit
    # The closed form holds only while no limit clips the current: else integrate numerically.
    aw_max = max(aw, abs(w_end), abs(seg.speed(t_m)) if t_m < t_end else 0.0)
    i_end = i_c + (i0 - i_c) * math.exp(-lam * t_end)
    if clamp:
        i_end = math.copysign(imax, i_c)
    for j in (s * i0, s * i_end):
        if limited_current(s, aw_max, j, lim)[0] != j and not (clamp and abs(j) == imax):
            return False
    if clamp:
        st.flags |= L_CURRENT
    dth = seg.angle(t_end)
    w2, we = seg.integrals(t_end)
    cf_w = s * cf
    st.finish(t_end, w_end, dth, w2, (st.add + st.kt * i_c) * dth + st.kt * (i0 - i_c) * we,
              cf_w * dth + st.b * w2, st.add + st.kt * i_end, i_end)
    return True


def _shifted(seg: ExpSegment, level: float, t0: float, t1: float) -> float:
    """First crossing of `level` on [t0, t1] (monotone there) by bisection, s; inf if none."""
    f0, f1 = seg.speed(t0) - level, seg.speed(t1) - level
    if (f0 > 0.0) == (f1 > 0.0) and f1 != 0.0:
        return _INF
    lo, hi = t0, t1
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if (seg.speed(mid) - level > 0.0) == (f0 > 0.0):
            lo = mid
        else:
            hi = mid
    return hi


def _coupled(st: Step) -> bool:
    """The overspeed limiter through a lagging driver, no limit clipping: 2-state closed form."""
    lim = st.lim
    wl = lim.limiter_speed_rad_s
    w = st.w
    aw = abs(w)
    if (not st.has_motor or st.lam == 0.0 or st.idle or wl == _INF or aw < wl
            or aw < st.band):
        return False
    s = 1.0 if w > 0.0 else -1.0
    if limited_current(s, aw, s * st.i, lim)[0] != s * st.i:
        return False  # clamped by a limit: numerical
    inertia, ks, tau = st.inertia, lim.limiter_gain_as, st.tau_d
    cf = st.coulomb(aw)
    a = (-st.b / inertia, st.kt / inertia, -ks / tau, -1.0 / tau)
    c = ((st.add - s * cf) / inertia - st.alpha, (st.i_c + s * ks * wl) / tau)
    if aw == wl and s * (a[0] * w + a[1] * st.i + c[0]) <= 0.0:
        return False  # on the threshold, moving inwards
    seg = Linear2(a, c, (w, st.i))
    wmax = st.wmax

    def margin(om: float, i: float) -> float:  # > 0 while this regime holds
        a_om = s * om
        j = s * i
        hi = min(lim.max_current_a, max(0.0, (lim.bus_voltage_v - lim.back_emf_vs * a_om)
                                        / lim.resistance_ohm))
        lo = max(-lim.max_current_a, -(lim.bus_voltage_v + lim.back_emf_vs * a_om)
                 / lim.resistance_ohm)
        m = min(a_om - wl if aw > wl else 1.0, hi - j, j - lo)
        return min(m, wmax - a_om) if 0.0 < wmax else m

    t_ev = seg.first_root(margin, st.t_rem)
    hit = math.isfinite(t_ev)
    if not hit:
        t_ev = st.t_rem
    w_end, i_end = seg.state(t_ev)
    if hit:  # land exactly on the level or the clamp that ended the segment
        a_end = s * w_end
        if abs(a_end - wl) <= 1e-9 * wl:
            w_end = s * wl
        elif 0.0 < wmax and abs(a_end - wmax) <= 1e-9 * wmax:
            w_end = s * wmax
        else:
            i_end = s * limited_current(s, a_end, s * i_end, lim)[0]
    dth, w2, wi = seg.integrals(t_ev)
    st.flags |= L_SPEED
    st.finish(t_ev, w_end, dth, w2, st.add * dth + st.kt * wi, s * cf * dth + st.b * w2,
              st.add + st.kt * i_end, i_end)
    return True


def _lag_free_affine(st: Step) -> bool:
    """A lag-free (or settled, or clamped) current, piecewise affine in |ω|: closed form."""
    s = st.direction()
    w = st.w
    aw = abs(w)
    if st.has_motor and not st.settled(s, aw):
        return False
    p = st.piece(s, aw, True)
    cf = st.coulomb(aw)
    m0, m1, a = _net(st, s, w, p, cf)
    if aw == p.inner and s * a <= 0.0:  # on a piece boundary, moving inwards
        p = st.piece(s, aw, False)
        m0, m1, a = _net(st, s, w, p, cf)
    if not _outside_band(st, s, aw, a):
        return False
    if (st.lam > 0.0 and p.flags & (L_SPEED | L_CURRENT | L_EMF) == L_SPEED
            and abs(a) * st.h > 1e-13 * (aw + 1e-300)):
        return False  # the limiter acting through a lagging driver, unclamped: not affine
    st.flags |= p.flags
    _affine(st, s, m0, m1, p.inner, p.outer, p.j0, p.j1, cf)
    return True


def _numerical(st: Step) -> bool:
    """What no closed form covers: Dormand–Prince sub-steps of the exact right-hand side."""
    s = st.direction()
    lim, lag = st.lim, st.lam > 0.0 and not st.idle
    kt, add, inertia, alpha, b = st.kt, st.add, st.inertia, st.alpha, st.b
    i_c = 0.0 if st.idle else st.i_c
    flags = [0]

    # The segment keeps one direction s (it ends at zero speed), so the right-hand side is
    # continued smoothly through zero instead of switching friction's sign inside a sub-step.
    def rhs(t: float, w: float, i: float) -> tuple[float, float, float, float, float]:
        aw = s * w
        di = 0.0
        if st.has_motor:
            jc = limiter_command(s, aw, i_c, lim) if not st.idle else 0.0
            j, fl = limited_current(s, aw, s * i if lag else jc, lim)
            flags[0] |= fl | (L_SPEED if aw > lim.limiter_speed_rad_s else 0)
            tm = add + kt * s * j
            if lag:
                di = s * (jc - j) / st.tau_d
        else:
            tm = add
        tf = b * w + s * st.coulomb(aw)
        return (tm - tf) / inertia - alpha, di, w * w, tm * w, tf * w

    def project(w: float, i: float) -> float:
        if not st.has_motor:
            return 0.0
        aw = s * w
        jc = limiter_command(s, aw, i_c, lim) if not st.idle else 0.0
        return s * limited_current(s, aw, s * i if lag else jc, lim)[0]

    levels = [0.0] if st.w != 0.0 else []
    for lv in (st.band, lim.limiter_speed_rad_s if lag else 0.0, st.wmax):
        if 0.0 < lv < _INF:
            levels.append(s * lv)
    w_scale = max(abs(st.w), st.ws if st.has_friction else 0.0, 1e-3)
    i_scale = max(abs(st.i), abs(i_c), 1e-3)
    out = integrate(rhs, st.w, st.i, st.t_rem, levels, w_scale, i_scale, project)
    st.flags |= flags[0]
    i_end = project(out.w, out.i)
    st.finish(out.dt, out.w, out.dth, out.w2, out.motor_work, out.friction_work,
              add + kt * i_end, i_end)
    if out.w == 0.0:
        st.released = False
    return True


class Regime(NamedTuple):
    """One regime of the rotor: its name, what it covers, and its solver (False: pass it on)."""

    name: str
    covers: str
    solve: Callable[[Step], bool]


# Tried in this order for every segment; the numerical one takes whatever is left.
REGIMES = (
    Regime('stick', 'at rest while the drive (lagging or not) is within breakaway', _stick),
    Regime('hold', 'at wheel.max_speed while the drive pushes outward', _hold),
    Regime('over', 'above a lowered wheel.max_speed, drive pushing outward (cut)', _over),
    Regime('lagging', 'driver current settling exponentially, no limit clipping it', _lagging),
    Regime('coupled', 'overspeed limiter through a lagging driver, no limit clipping it',
           _coupled),
    Regime('affine', 'lag-free current, affine in |ω| between limiter and limit boundaries',
           _lag_free_affine),
    Regime('numerical', 'Stribeck band; a lagging current that a limit clips',
           _numerical),
)

# Where a segment ends (the step is split there, so each regime sees one smooth piece).
EVENTS = (
    ('zero speed', 'the stiction rule decides: stick, or slip in the drive\'s direction'),
    ('wheel.max_speed', 'reached from below: held; from above (lowered): held from there'),
    ('Stribeck band edge', 'friction stops being constant: numerical inside the band'),
    ('drive piece boundary', 'overspeed limiter threshold, current limit, back-EMF limit '
     'starting or ending, no motoring torque left'),
    ('current limit reached', 'a lagging current reaches motor.max_current (closed form)'),
    ('breakaway', 'a lagging current at rest reaches breakaway (closed form)'),
)


_SOLVERS = tuple(r.solve for r in REGIMES)


def run_step(st: Step) -> None:
    """Walk the regimes over the step's segments until the step is used up."""
    st.released = False
    st.i_settled = math.nan
    for _ in range(MAX_SEGMENTS):
        if st.t_rem <= 0.0:
            return
        for solve in _SOLVERS:
            if solve(st):
                break
