"""`rw-ros view`'s transform tree: `inertial` -> `body` from the pose, `body` -> each wheel.

What a Foxglove 3D panel needs to draw the body and its wheels, as foxglove.FrameTransforms (the
`/tf` of a ROS 2 robot; rw_ros publishes no `/tf`). The body's transform is the spacecraft's
`pose` (body in inertial, at the origin); a wheel's frame sits at its `wheel.position` with its
z axis along `wheel.axis` (both body frame), the two parameters the wheel node has (asked of it
over its parameter service, so any running wheel is drawn where it is, without its file). The
wheel's spin angle is not drawn: at 100 Hz a wheel at hundreds of rad/s would only alias.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from rw_ros.interface.closed_loop import BODY_FRAME, INERTIAL_FRAME, wheel_frame

WHEEL_PARAMETERS = ('wheel.axis', 'wheel.position')
"""The wheel node's parameters its frame is built from (body frame, normalised axis; m)."""


def axis_rotation_xyzw(axis_body: Sequence[float]) -> tuple[float, float, float, float]:
    """The rotation (x y z w) taking the body's z axis onto `axis_body` (any non-zero length):
    the wheel frame's orientation in the body, its z the spin axis."""
    axis = np.asarray(axis_body, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    z = np.array([0.0, 0.0, 1.0])
    if np.dot(axis, z) < -1.0 + 1e-12:  # antiparallel: align_vectors has no unique answer
        return (1.0, 0.0, 0.0, 0.0)  # half a turn about x
    rotation, _ = Rotation.align_vectors([axis], [z])
    return tuple(float(v) for v in rotation.as_quat())


class FrameTree:
    """The latest transforms of the tree, as (parent, child, translation m, rotation x y z w)."""

    def __init__(self) -> None:
        self.wheels: dict[str, tuple[tuple[float, ...], tuple[float, ...]]] = {}
        """Wheel namespace -> (position m, rotation x y z w), once its parameters are known."""

    def set_wheel(self, namespace: str, axis_body: Sequence[float],
                  position_body_m: Sequence[float]) -> None:
        """Place the wheel of `namespace`: its spin axis and position, body frame."""
        self.wheels[namespace] = (tuple(float(v) for v in position_body_m),
                                  axis_rotation_xyzw(axis_body))

    def transforms(self, attitude_xyzw: Sequence[float]
                   ) -> list[tuple[str, str, tuple[float, ...], tuple[float, ...]]]:
        """The whole tree at a body attitude (body in inertial, x y z w): inertial -> body,
        then body -> each wheel placed so far, in namespace order."""
        out = [(INERTIAL_FRAME, BODY_FRAME, (0.0, 0.0, 0.0),
                tuple(float(v) for v in attitude_xyzw))]
        for ns in sorted(self.wheels):
            position, rotation = self.wheels[ns]
            out.append((BODY_FRAME, wheel_frame(ns), position, rotation))
        return out
