"""Flywheel imbalance geometry (doc/model.md §5): the rotating radial frame and its wrench.

`û(θ) = cos θ e1 + sin θ e2`, where `e1` is the body x axis projected onto the plane normal to
the spin axis `â` (the body y axis when `â` is along x) and `e2 = â × e1`, so `û` turns
right-handed about `â`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Vector = NDArray[np.float64]
V3 = tuple[float, float, float]

# Below this |â·x| is taken as 1: the x axis is then (anti)parallel to â and e1 comes from y.
_PARALLEL = 1.0 - 1e-12


def normalised(v: tuple[float, float, float] | Vector) -> Vector:
    """Unit vector along v (shape (3,)); v must be non-zero."""
    a = np.asarray(v, dtype=np.float64)
    return a / np.linalg.norm(a)


def radial_basis(axis_body: Vector) -> tuple[Vector, Vector]:
    """Unit vectors (e1, e2), body frame, spanning the plane normal to the axis `axis_body`."""
    a = normalised(axis_body)
    ref = np.array([1.0, 0.0, 0.0])
    if abs(float(a @ ref)) >= _PARALLEL:
        ref = np.array([0.0, 1.0, 0.0])
    e1 = ref - (ref @ a) * a
    e1 /= np.linalg.norm(e1)
    e2 = cross(a, e1)
    return e1, e2


def rotate_plane(c: float, s: float, phase_rad: float) -> tuple[float, float]:
    """Rotate plane coordinates (c, s) in the (e1, e2) basis by phase_rad about â."""
    cp, sp = math.cos(phase_rad), math.sin(phase_rad)
    return c * cp - s * sp, c * sp + s * cp


def cross(a: Vector, b: Vector) -> Vector:
    """Cross product of two 3-vectors (np.cross costs ~40 µs per call on short arrays)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def imbalance_wrench(speed_rad_s: float, angle_rad: float, static_kgm: float,
                     dynamic_kgm2: float, static_phase_rad: float, dynamic_phase_rad: float,
                     e1: V3, e2: V3, position_m: V3) -> tuple[V3, V3]:
    """Instantaneous imbalance force (N) and torque incl. r × F (N·m), body frame, 3-tuples.

    Plain floats (e1, e2 and the position as tuples): the wheel calls it on every output, where
    numpy's per-call cost on 3-vectors is many times the arithmetic.
    """
    w2 = speed_rad_s * speed_rad_s
    fs = static_kgm * w2
    td = dynamic_kgm2 * w2
    cf, sf = math.cos(angle_rad + static_phase_rad), math.sin(angle_rad + static_phase_rad)
    ct, st = math.cos(angle_rad + dynamic_phase_rad), math.sin(angle_rad + dynamic_phase_rad)
    force = plane_vector(fs, cf, sf, e1, e2)
    torque = plane_vector(td, ct, st, e1, e2)
    return force, add_cross(torque, position_m, force)


def imbalance_momentum(speed_rad_s: float, angle_rad: float, static_kgm: float,
                       dynamic_kgm2: float, static_phase_rad: float, dynamic_phase_rad: float,
                       e1: V3, e2: V3, position_m: V3) -> V3:
    """Off-axis angular momentum of the imbalanced rotor about the centre of mass, N·m·s.

    U_d ω û(θ + φ_d + π/2) (products of inertia) plus r × U_s ω û(θ + φ_s + π/2) (the offset
    mass's circle): at constant ω minus its rate is exactly `imbalance_wrench`'s torque
    (doc/model.md §5, full coupling), so it is that torque at θ + π/2 with ω² → ω.
    """
    return imbalance_wrench(1.0, angle_rad + 0.5 * math.pi, static_kgm * speed_rad_s,
                            dynamic_kgm2 * speed_rad_s, static_phase_rad, dynamic_phase_rad,
                            e1, e2, position_m)[1]


def plane_vector(scale: float, c: float, s: float, e1: V3, e2: V3) -> V3:
    """scale · (c e1 + s e2) for 3-tuples, as numpy evaluates it element by element."""
    return (scale * (c * e1[0] + s * e2[0]), scale * (c * e1[1] + s * e2[1]),
            scale * (c * e1[2] + s * e2[2]))


def add_cross(v: V3, a: V3, b: V3) -> V3:
    """v + a × b for 3-tuples, as numpy evaluates it element by element."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return (v[0] + (a1 * b2 - a2 * b1), v[1] + (a2 * b0 - a0 * b2), v[2] + (a0 * b1 - a1 * b0))


def add_plane_terms(force: V3, torque: V3, plane: tuple[float, float, float, float],
                    scale: float, e1: V3, e2: V3, pos: V3) -> tuple[V3, V3]:
    """(force + F, torque + τ + r × F) for plane terms (F e1, e2, τ e1, e2) times scale, body."""
    f = plane_vector(scale, plane[0], plane[1], e1, e2)
    t = plane_vector(scale, plane[2], plane[3], e1, e2)
    force = (force[0] + f[0], force[1] + f[1], force[2] + f[2])
    return force, add_cross((torque[0] + t[0], torque[1] + t[1], torque[2] + t[2]), pos, f)
