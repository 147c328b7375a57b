"""The closed loop's physical bounds and the checks the spacecraft and the controller share.

The bounds are what a node takes in (doc/interface.md, "Bounds"); the checks refuse an inertia,
a quaternion, a wheel list or wheel axes that no spacecraft has, with a `ParameterError` naming
the parameter. `spacecraft` and `attitude` build their parameter tables on them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from rw_ros.model.floatvec import Q4
from rw_ros.params.errors import ParameterError

IDENTITY_XYZW = (0.0, 0.0, 0.0, 1.0)
_NAMESPACE = re.compile(r'(/[A-Za-z_][A-Za-z0-9_]*)+\Z')

# Physical bounds of what the closed loop takes in (doc/interface.md, "Bounds"): beyond them a
# value is not a spacecraft's, and the nodes refuse it rather than let it reach the state.
MAX_WHEELS = 32
"""Most wheels one spacecraft (or controller) takes: flight designs carry three to six."""
MAX_INERTIA_KG_M2 = 1e9
"""Largest magnitude of an inertia element, kg·m² (the ISS is about 1e8)."""
MAX_BODY_RATE_RAD_S = 1e3
"""Largest body rate component, rad/s (gyros saturate near 35 rad/s)."""
MAX_WHEEL_TORQUE_NM = 1e4
"""Largest wheel `wrench` torque component, N·m (the ISS's CMGs give about 260)."""
MAX_WHEEL_MOMENTUM_NMS = 1e6
"""Largest wheel `momentum` component, N·m·s (the ISS's CMGs store about 4,800)."""
MAX_WHEEL_SPEED_RAD_S = 1e5
"""Largest wheel speed in `joint_states`, rad/s (about a million rpm; flight wheels stay below
1,000 rad/s)."""
MAX_EXTERNAL_TORQUE_NM = 1e4
"""Largest `external_torque` component, N·m."""
MAX_QUATERNION_COMPONENT = 1e3
"""Largest magnitude of a quaternion component given to be normalised."""
MAX_DURATION_S = 1e6
"""Longest simulated time, s (11.6 days): `rw-ros simulate` and `rw-ros loop` run at most this
long, and a time in a profile or a scenario is at most this (beyond, a step count overflows)."""
MIN_RATE_HZ, MAX_RATE_HZ = 1e-3, 1e4
"""Range of the loop's rates (publish_rate, control_rate), Hz: as wheel_node's publish_rate."""


def check_inertia(name: str, values: Sequence[float], source: str) -> None:
    """Refuse an inertia (nine doubles, row-major) that is not symmetric positive definite, or
    whose principal moments break the triangle inequality (no rigid body has them)."""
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
    if eig[0] + eig[1] < eig[2] * (1.0 - 1e-9):
        raise ParameterError(name, list(values), "a rigid body's inertia: principal moments "
                             f'{", ".join(f"{e:.6g}" for e in eig)} break the triangle '
                             'inequality (the two smaller must add up to at least the largest), '
                             'kg·m²', source)


def unit_quaternion(values: Sequence[float]) -> Q4 | None:
    """A quaternion (x y z w) normalised, or None if it is not four finite components of at most
    MAX_QUATERNION_COMPONENT with a norm of at least 1e-9 (nothing to normalise)."""
    try:
        q = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        return None
    if len(q) != 4 or not all(math.isfinite(v) and abs(v) <= MAX_QUATERNION_COMPONENT
                              for v in q):
        return None
    norm = math.sqrt(math.fsum(v * v for v in q))
    if norm < 1e-9:
        return None
    return (q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm)


def check_quaternion(name: str, values: Sequence[float], source: str) -> None:
    """Refuse a quaternion (x y z w) that cannot be normalised."""
    if unit_quaternion(values) is None:
        raise ParameterError(name, list(values), 'a non-zero quaternion x, y, z, w '
                             '(normalised on start)', source)


def check_wheel_names(name: str, wheels: Sequence[str], source: str) -> None:
    """Refuse an empty wheel list, more than MAX_WHEELS, duplicates, or names that are not ROS
    namespaces."""
    if not wheels:
        raise ParameterError(name, list(wheels), "at least one wheel namespace, e.g. ['/rw1']",
                             source)
    if len(wheels) > MAX_WHEELS:
        raise ParameterError(name, f'a list of {len(wheels)} wheels', f'at most {MAX_WHEELS} '
                             'wheel namespaces', source)
    for ns in wheels:
        if not _NAMESPACE.match(ns):
            raise ParameterError(name, list(wheels), f'namespaces like /rw1 ({ns!r} is not '
                                 'one)', source)
    if len(set(wheels)) != len(wheels):
        raise ParameterError(name, list(wheels), 'each wheel namespace once', source)


def unit_axes(wheel_axes: Sequence[float]) -> NDArray[np.float64]:
    """The axes (three doubles per wheel) as unit rows, shape (N, 3); a zero axis stays zero.

    An axis whose norm overflows or underflows is first scaled by its largest component, so that
    axes of any finite length (1e308 included) keep their direction; the others are divided by
    their norm as they are (the same bits as ever).
    """
    axes = np.array(wheel_axes, dtype=np.float64).reshape(-1, 3)
    with np.errstate(over='ignore', under='ignore'):
        norms = np.linalg.norm(axes, axis=1, keepdims=True)
    odd = ~np.isfinite(norms) | (norms < 1e-150)
    if np.any(odd):
        scale = np.max(np.abs(axes), axis=1, keepdims=True)
        scaled = np.divide(axes, scale, out=np.zeros_like(axes), where=scale > 0.0)
        axes = np.where(odd, scaled, axes)
        norms = np.linalg.norm(axes, axis=1, keepdims=True)
    return np.divide(axes, norms, out=np.zeros_like(axes), where=norms > 0.0)
