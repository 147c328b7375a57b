"""The rotor equation over one segment of a physics step: closed forms and a numerical fallback.

Within a segment the rotor equation `I ω̇ = τ_m − τ_f − I α` (α: the body's angular acceleration
about the axis, held over the step) is one of three kinds:

- affine, `ω̇ = a0 − k (ω − ω0)`: a constant or back-EMF/limiter-affine current, friction frozen
  outside the Stribeck band. `phi` gives ω, θ and ∫ω² exactly; `time_to` the time to a speed.
- affine plus the driver's exponential, `ω̇ = p − k ω + r e^(−λt)`: a lagging current that no
  limit clips during the segment. `ExpSegment` gives ω, ω̇ and θ exactly; ∫ω² and ∫ω e^(−λt)
  by Gauss–Legendre quadrature on pieces with λ·length ≤ 2 (at rounding, see `_GL_X`, `_GL_W`).
- anything else (inside the Stribeck band, the overspeed limiter with a lagging current, a
  lagging current that a limit clips): `integrate` sub-steps the exact right-hand side with the
  Dormand–Prince 5(4) pair under error control, and lands on speed levels (zero speed, the band's
  edge, ...) by solving for the sub-step's length.

No general-purpose ODE solver fits the whole step: scipy's `solve_ivp` with events costs
milliseconds per step and cannot hold a wheel at exactly zero speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

# Taylor coefficients in (−x) of φ1/t, φ2/t² and ψ/t³ (see phi); 14 terms reach rounding at
# x = 0.2: φ1 = t Σ (−x)ⁿ/(n+1)!, φ2 = t² Σ (−x)ⁿ/(n+2)!, ψ = t³ Σ (2ⁿ⁺² − 2)(−x)ⁿ/((n+3)(n+2)!).
_C_PHI1 = tuple(1.0 / math.factorial(n + 1) for n in range(14))
_C_PHI2 = tuple(1.0 / math.factorial(n + 2) for n in range(14))
_C_PSI = tuple((2.0 ** (n + 2) - 2.0) / ((n + 3) * math.factorial(n + 2)) for n in range(14))


def _horner(coefficients: tuple[float, ...], y: float) -> float:
    """Σ cₙ yⁿ by Horner's rule."""
    acc = 0.0
    for c in reversed(coefficients):
        acc = acc * y + c
    return acc


def phi(k: float, t: float) -> tuple[float, float, float]:
    """φ1 = ∫₀ᵗ e^(−kτ) dτ, φ2 = ∫₀ᵗ φ1 and ψ = ∫₀ᵗ φ1², stable for k → 0 (k ≥ 0 1/s, t s).

    With them ω(t) = ω0 + a0 φ1, θ(t) = θ0 + ω0 t + a0 φ2 and ∫ω² = ω0² t + 2 ω0 a0 φ2 + a0² ψ.
    Below x = kt = 0.2 the series avoid the cancellation of the closed forms.
    """
    x = k * t
    if x < 2e-4:  # the usual case (viscous drag only): four terms reach rounding
        phi1 = t * (1.0 - x * (1 / 2 - x * (1 / 6 - x / 24)))
        phi2 = t * t * (1 / 2 - x * (1 / 6 - x * (1 / 24 - x / 120)))
        psi = t * t * t * (1 / 3 - x * (1 / 4 - x * (7 / 60 - x / 24)))
    elif x < 0.2:
        phi1 = t * _horner(_C_PHI1, -x)
        phi2 = t * t * _horner(_C_PHI2, -x)
        psi = t * t * t * _horner(_C_PSI, -x)
    else:
        e1 = math.expm1(-x)  # e^(−x) − 1
        phi1 = -e1 / k
        phi2 = (t - phi1) / k
        # ∫φ1² = (t − 2 φ1 + (1 − e^(−2x)) / 2k) / k², with 1 − e^(−2x) = −e1 (2 + e1)
        psi = (t - 2.0 * phi1 - e1 * (2.0 + e1) / (2.0 * k)) / (k * k)
    return phi1, phi2, psi


def phi1(k: float, t: float) -> float:
    """(1 − e^(−kt)) / k for any real k (1/s), t s; t itself at k = 0."""
    x = k * t
    if abs(x) < 1e-3:
        return t * (1.0 - x * (0.5 - x * (1 / 6 - x / 24)))
    return -math.expm1(-x) / k


def time_to(k: float, a0: float, dw: float) -> float:
    """Time for ω = ω0 + a0 φ1(t) to change by dw (same sign as a0), s; inf if never reached."""
    q = dw / a0
    if q <= 0.0:
        return math.inf
    if k == 0.0:
        return q
    kq = k * q
    if kq >= 1.0:
        return math.inf
    return -math.log1p(-kq) / k


# Gauss–Legendre, 6 nodes on [0, 1]: on a piece with λ·length ≤ 2 the error of ∫e^(−λt) is
# below 2e-12 of it, and far below for the slower parts of ω.
_GL_X = (0.033765242898423986, 0.16939530676686776, 0.38069040695840156,
         0.6193095930415985, 0.8306046932331322, 0.966234757101576)
_GL_W = (0.08566224618958517, 0.1803807865240693, 0.23395696728634552,
         0.23395696728634552, 0.1803807865240693, 0.08566224618958517)


class ExpSegment:
    """ω̇ = p − k ω + r e^(−λt) from ω0: ω, ω̇, θ − θ0 in closed form (k ≥ 0, λ > 0, λ ≠ k)."""

    __slots__ = ('w0', 'a0', 'k', 'r', 'lam', 'dk')

    def __init__(self, w0: float, p: float, k: float, r: float, lam: float) -> None:
        if abs(lam - k) < 1e-9 * lam:  # a coincidence of time constants: move λ off it
            lam = k + 1e-9 * lam
        self.w0, self.k, self.r, self.lam = w0, k, r, lam
        self.a0 = p - k * w0 + r  # ω̇(0)
        self.dk = lam - k

    def speed(self, t: float) -> float:
        """ω(t), rad/s."""
        k = self.k
        p1 = phi1(k, t)
        if self.dk * t < -1.0:  # k ≫ λ: e^(−kt) φ1(λ − k, t) would overflow in its factor
            e = (math.exp(-k * t) - math.exp(-self.lam * t)) / self.dk
        else:
            e = math.exp(-k * t) * phi1(self.dk, t)  # ∫₀ᵗ e^(−k(t−u)) e^(−λu) du
        return self.w0 + self.a0 * p1 + self.r * (e - p1)

    def rate(self, t: float) -> float:
        """ω̇(t), rad/s²."""
        d = self.lam * self.r / self.dk
        return (self.a0 - d) * math.exp(-self.k * t) + d * math.exp(-self.lam * t)

    def angle(self, t: float) -> float:
        """θ(t) − θ0, rad."""
        k, lam = self.k, self.lam
        p1k, p2k, _ = phi(k, t)
        ie = (p1k - phi1(lam, t)) / self.dk  # ∫₀ᵗ of the convolution above
        return self.w0 * t + self.a0 * p2k + self.r * (ie - p2k)

    def extremum(self) -> float:
        """Time of the one zero of ω̇ (s), inf if ω is monotone."""
        d = self.lam * self.r / self.dk
        a = self.a0 - d
        if a == 0.0 or d == 0.0 or -d / a <= 0.0:
            return math.inf
        t = math.log(-d / a) / self.dk
        return t if t > 0.0 else math.inf

    def crossing(self, level: float, t_end: float) -> float:
        """First time in (0, t_end] at which ω = level, on a monotone stretch (s); inf if none."""
        f0 = self.w0 - level
        f1 = self.speed(t_end) - level
        if f0 == 0.0 or f1 == 0.0 or (f0 > 0.0) == (f1 > 0.0):
            return t_end if f1 == 0.0 else math.inf
        lo, hi = 0.0, t_end
        t = t_end * f0 / (f0 - f1)
        for _ in range(60):  # Newton, kept inside the bracket
            f = self.speed(t) - level
            if f == 0.0:
                return t
            if (f > 0.0) == (f0 > 0.0):
                lo = t
            else:
                hi = t
            d = self.rate(t)
            step = t - f / d if d != 0.0 else 0.5 * (lo + hi)
            if not lo < step < hi:
                step = 0.5 * (lo + hi)
            if abs(step - t) <= 1e-16 * t_end:
                return step
            t = step
        return t

    def integrals(self, t_end: float) -> tuple[float, float]:
        """(∫ω² dt, ∫ω e^(−λt) dt) over [0, t_end], by Gauss–Legendre on short pieces."""
        k, lam, r, w0 = self.k, self.lam, self.r, self.w0
        u = self.a0 - r  # ω = ω0 + u φ1(k, t) + r (e^(−kt) − e^(−λt)) / (λ − k)
        rd = r / self.dk
        small_k = k * t_end < 1e-3
        w2 = we = 0.0
        t0 = 0.0
        piece = 2.0 / lam
        exp = math.exp
        while t0 < t_end:
            length = t_end - t0
            if length > piece and exp(-lam * t0) > 1e-18:
                length = piece
            for x, wt in zip(_GL_X, _GL_W, strict=True):
                t = t0 + x * length
                ek, el = exp(-k * t), exp(-lam * t)
                if small_k:
                    y = k * t
                    p1 = t * (1.0 - y * (0.5 - y * (1 / 6 - y / 24)))
                else:
                    p1 = (1.0 - ek) / k
                om = w0 + u * p1 + rd * (ek - el)
                w2 += wt * length * om * om
                we += wt * length * om * el
            t0 += length
        return w2, we


# Dormand–Prince 5(4): nodes, stage rows, 5th-order weights and the error weights.
_DP_C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0)
_DP_A = ((), (1 / 5,), (3 / 40, 9 / 40), (44 / 45, -56 / 15, 32 / 9),
         (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
         (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656))
_DP_B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84)
_DP_E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)

# (ω̇, i̇, ω², τ_m ω, τ_f ω) at (t, ω, i)
Rhs = Callable[[float, float, float], tuple[float, float, float, float, float]]


def _dp_step(f: Rhs, t: float, w: float, i: float, dt: float
             ) -> tuple[float, float, tuple[float, float, float, float], float, float]:
    """One Dormand–Prince step: (ω, i, (θ, ∫ω², ∫τ_mω, ∫τ_fω) increments, err ω, err i)."""
    (a21,), (a31, a32), (a41, a42, a43), (a51, a52, a53, a54), (a61, a62, a63, a64, a65) = (
        _DP_A[1:])
    b1, _, b3, b4, b5, b6 = _DP_B
    e1, _, e3, e4, e5, e6, e7 = _DP_E
    c2, c3, c4, c5 = _DP_C[1:5]
    k1 = f(t, w, i)
    w2, i2 = w + dt * a21 * k1[0], i + dt * a21 * k1[1]
    k2 = f(t + c2 * dt, w2, i2)
    w3 = w + dt * (a31 * k1[0] + a32 * k2[0])
    i3 = i + dt * (a31 * k1[1] + a32 * k2[1])
    k3 = f(t + c3 * dt, w3, i3)
    w4 = w + dt * (a41 * k1[0] + a42 * k2[0] + a43 * k3[0])
    i4 = i + dt * (a41 * k1[1] + a42 * k2[1] + a43 * k3[1])
    k4 = f(t + c4 * dt, w4, i4)
    w5 = w + dt * (a51 * k1[0] + a52 * k2[0] + a53 * k3[0] + a54 * k4[0])
    i5 = i + dt * (a51 * k1[1] + a52 * k2[1] + a53 * k3[1] + a54 * k4[1])
    k5 = f(t + c5 * dt, w5, i5)
    w6 = w + dt * (a61 * k1[0] + a62 * k2[0] + a63 * k3[0] + a64 * k4[0] + a65 * k5[0])
    i6 = i + dt * (a61 * k1[1] + a62 * k2[1] + a63 * k3[1] + a64 * k4[1] + a65 * k5[1])
    k6 = f(t + dt, w6, i6)
    ks = (k1, k3, k4, k5, k6)
    bs = (b1, b3, b4, b5, b6)
    w1 = w + dt * sum(b * k[0] for b, k in zip(bs, ks, strict=True))
    i1 = i + dt * sum(b * k[1] for b, k in zip(bs, ks, strict=True))
    stage_w = (w, w3, w4, w5, w6)
    quad = (dt * sum(b * x for b, x in zip(bs, stage_w, strict=True)),
            dt * sum(b * k[2] for b, k in zip(bs, ks, strict=True)),
            dt * sum(b * k[3] for b, k in zip(bs, ks, strict=True)),
            dt * sum(b * k[4] for b, k in zip(bs, ks, strict=True)))
    k7 = f(t + dt, w1, i1)
    es = (e1, e3, e4, e5, e6)
    ew = dt * (sum(e * k[0] for e, k in zip(es, ks, strict=True)) + e7 * k7[0])
    ei = dt * (sum(e * k[1] for e, k in zip(es, ks, strict=True)) + e7 * k7[1])
    return w1, i1, quad, ew, ei


class Integrated:
    """What `integrate` returns: time used, end state, integrals, the level reached (or None)."""

    __slots__ = ('dt', 'w', 'i', 'dth', 'w2', 'motor_work', 'friction_work', 'level')

    def __init__(self) -> None:
        self.dt = self.w = self.i = 0.0
        self.dth = self.w2 = self.motor_work = self.friction_work = 0.0
        self.level: float | None = None


def integrate(f: Rhs, w: float, i: float, t_end: float, levels: Sequence[float],
              w_scale: float, i_scale: float, project: Callable[[float, float], float],
              rtol: float = 1e-11) -> Integrated:
    """Integrate ω and the driver current i over [0, t_end] until ω reaches one of `levels`.

    `project(ω, i)` clamps the driver state after each sub-step (the limits clamp the driver
    itself); `levels` are speeds (signed) that end the segment exactly when reached.
    """
    out = Integrated()
    t = 0.0
    dt = t_end
    atol_w, atol_i = 1e-15 * w_scale, 1e-15 * i_scale
    for _ in range(20000):
        if t >= t_end:
            break
        dt = min(dt, t_end - t)
        w1, i1, quad, ew, ei = _dp_step(f, t, w, i, dt)
        err = max(abs(ew) / (atol_w + rtol * max(abs(w), abs(w1))),
                  abs(ei) / (atol_i + rtol * max(abs(i), abs(i1))))
        if err > 1.0 and dt > 1e-9 * t_end:  # (a floor on the sub-step: no Zeno)
            dt *= max(0.1, 0.9 * err ** -0.2)
            continue
        hit = next((lv for lv in levels if (w - lv) * (w1 - lv) <= 0.0 and w != lv), None)
        if hit is not None:  # shorten the sub-step to land on the level (secant, bracketed)
            lo, hi, f_lo, f_hi = 0.0, dt, w - hit, w1 - hit
            for _ in range(80):
                d = hi - (f_hi * (hi - lo) / (f_hi - f_lo)) if f_hi != f_lo else 0.5 * (lo + hi)
                if not lo < d < hi:
                    d = 0.5 * (lo + hi)
                w1, i1, quad, _, _ = _dp_step(f, t, w, i, d)
                g = w1 - hit
                if g == 0.0 or hi - lo <= 1e-15 * dt:
                    break
                if (g > 0.0) == (f_lo > 0.0):
                    lo, f_lo = d, g
                else:
                    hi, f_hi = d, g
            dt = d
            w1 = hit
        t += dt
        i1 = project(w1, i1)
        out.dth += quad[0]
        out.w2 += quad[1]
        out.motor_work += quad[2]
        out.friction_work += quad[3]
        w, i = w1, i1
        if hit is not None:
            out.level = hit
            break
        dt *= min(5.0, 0.9 * err ** -0.2) if err > 0.0 else 5.0
    out.dt, out.w, out.i = t, w, i
    return out


class Linear2:
    """ẋ = A x + c for x = (ω, i) (A 2×2, det A > 0, tr A < 0): the closed form, exactly.

    x(t) = x* + e^(At) (x0 − x*), with x* = −A⁻¹ c and the 2×2 exponential from its eigenvalues;
    ∫(x − x*) = A⁻¹ (x(t) − x0), and ∫(x − x*)(x − x*)ᵀ = P solves A P + P Aᵀ = y yᵀ − y0 y0ᵀ.
    """

    __slots__ = ('a', 'xs', 'y0', 'mu', 'nu', 'real', 'det', 'rate')

    def __init__(self, a: tuple[float, float, float, float], c: tuple[float, float],
                 x0: tuple[float, float]) -> None:
        a11, a12, a21, a22 = a
        det = a11 * a22 - a12 * a21
        self.a, self.det = a, det
        self.xs = ((a12 * c[1] - a22 * c[0]) / det, (a21 * c[0] - a11 * c[1]) / det)
        self.y0 = (x0[0] - self.xs[0], x0[1] - self.xs[1])
        mu = 0.5 * (a11 + a22)
        disc = mu * mu - det
        self.mu, self.real, self.nu = mu, disc >= 0.0, math.sqrt(abs(disc))
        self.rate = abs(mu) + self.nu  # the fastest mode, 1/s

    def _exp(self, t: float) -> tuple[float, float]:
        """(e^(μt) C(t), e^(μt) S(t)) with e^(At) = e^(μt) [C I + S (A − μ I)]."""
        mu, nu = self.mu, self.nu
        if nu * t < 1e-4:
            em = math.exp(mu * t)
            x2 = (nu * t) ** 2 * (1.0 if self.real else -1.0)
            return em * (1.0 + x2 / 2.0), em * t * (1.0 + x2 / 6.0)
        if self.real:
            e1, e2 = math.exp((mu + nu) * t), math.exp((mu - nu) * t)
            return 0.5 * (e1 + e2), 0.5 * (e1 - e2) / nu
        em = math.exp(mu * t)
        return em * math.cos(nu * t), em * math.sin(nu * t) / nu

    def y(self, t: float) -> tuple[float, float]:
        """x(t) − x*."""
        ec, es = self._exp(t)
        a11, a12, a21, a22 = self.a
        mu = self.mu
        y1, y2 = self.y0
        return (ec * y1 + es * ((a11 - mu) * y1 + a12 * y2),
                ec * y2 + es * (a21 * y1 + (a22 - mu) * y2))

    def state(self, t: float) -> tuple[float, float]:
        """x(t) = (ω rad/s, i A)."""
        y1, y2 = self.y(t)
        return self.xs[0] + y1, self.xs[1] + y2

    def integrals(self, t: float) -> tuple[float, float, float]:
        """(∫ω dt, ∫ω² dt, ∫ω i dt) over [0, t]."""
        a11, a12, a21, a22 = self.a
        det = self.det
        y1, y2 = self.y(t)
        u1, u2 = self.y0
        d1, d2 = y1 - u1, y2 - u2
        g1 = (a22 * d1 - a12 * d2) / det  # ∫y = A⁻¹ (y(t) − y0)
        g2 = (a11 * d2 - a21 * d1) / det
        q11, q12, q22 = y1 * y1 - u1 * u1, y1 * y2 - u1 * u2, y2 * y2 - u2 * u2
        tr = a11 + a22
        den = 4.0 * tr * det
        p11 = (q11 * (2.0 * tr * a22 - 2.0 * a12 * a21)
               - 2.0 * a12 * (2.0 * a22 * q12 - a12 * q22)) / den
        p12 = (2.0 * a11 * (2.0 * a22 * q12 - a12 * q22) - 2.0 * a21 * a22 * q11) / den
        xs1, xs2 = self.xs
        return (xs1 * t + g1, p11 + 2.0 * g1 * xs1 + xs1 * xs1 * t,
                p12 + g1 * xs2 + xs1 * g2 + xs1 * xs2 * t)

    def first_root(self, g: Callable[[float, float], float], t_end: float) -> float:
        """First t in (0, t_end] where g(ω, i) (affine) changes sign, s; inf if none seen.

        g along the solution is a sum of two modes: sampled at steps of 1/(2 × fastest rate)
        (and a quarter period when oscillating), then refined by bisection.
        """
        n = 2 + int(2.0 * self.rate * t_end)
        if not self.real and self.nu > 0.0:
            n = max(n, 2 + int(4.0 * self.nu * t_end / math.pi))
        n = min(n, 400)
        t_prev, g_prev = 0.0, g(*self.state(0.0))
        if g_prev == 0.0:  # starting on a boundary, moving into the regime
            g_prev = 1.0
        for k in range(1, n + 1):
            t = t_end * k / n
            gk = g(*self.state(t))
            if gk == 0.0 or (gk > 0.0) != (g_prev > 0.0):
                lo, hi = t_prev, t
                for _ in range(100):
                    mid = 0.5 * (lo + hi)
                    if mid in (lo, hi):
                        break
                    if (g(*self.state(mid)) > 0.0) == (g_prev > 0.0):
                        lo = mid
                    else:
                        hi = mid
                return hi
            t_prev, g_prev = t, gk
        return math.inf
