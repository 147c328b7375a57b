"""3-vectors, 3×3 matrices and quaternions as tuples of floats, for the integrator's hot loop.

scipy's Rotation builds and compares attitudes where it is cheap (start, outputs); inside the
spacecraft's integrator it would cost about 20 µs a call (object construction and checks), and
numpy about 1 µs per operation on 3-vectors, which at four stages per step would dominate
`rw-ros loop`. The integrator therefore works on tuples of floats with the same algebra
(quaternions x y z w, v_inertial = R(q) v_body, as scipy and ROS).
"""

from __future__ import annotations

V3 = tuple[float, float, float]
M3 = tuple[float, float, float, float, float, float, float, float, float]  # row-major
Q4 = tuple[float, float, float, float]
ZERO: V3 = (0.0, 0.0, 0.0)


def quat_matrix(q: Q4) -> M3:
    """Rotation matrix R(q), row-major, of a unit quaternion x y z w (body to inertial)."""
    x, y, z, w = q
    return (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
            2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
            2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))


def mat_vec(m: M3, v: V3) -> V3:
    """m v for a row-major 3×3 matrix."""
    a, b, c = v
    return (m[0] * a + m[1] * b + m[2] * c, m[3] * a + m[4] * b + m[5] * c,
            m[6] * a + m[7] * b + m[8] * c)


def mat_t_vec(m: M3, v: V3) -> V3:
    """mᵀ v for a row-major 3×3 matrix."""
    a, b, c = v
    return (m[0] * a + m[3] * b + m[6] * c, m[1] * a + m[4] * b + m[7] * c,
            m[2] * a + m[5] * b + m[8] * c)


def quat_rate(q: Q4, rate_body: V3) -> Q4:
    """dq/dt = ½ q ⊗ (ω, 0) for body rates ω (rad/s, body frame), x y z w."""
    x, y, z, w = q
    a, b, c = rate_body
    return (0.5 * (w * a + y * c - z * b), 0.5 * (w * b + z * a - x * c),
            0.5 * (w * c + x * b - y * a), -0.5 * (x * a + y * b + z * c))


def add(u: V3, v: V3, s: float = 1.0) -> V3:
    """u + s v."""
    return (u[0] + s * v[0], u[1] + s * v[1], u[2] + s * v[2])


def sub(u: V3, v: V3) -> V3:
    """u − v."""
    return (u[0] - v[0], u[1] - v[1], u[2] - v[2])
