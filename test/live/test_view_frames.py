"""The view's transform tree: a wheel frame's z is its spin axis, whatever the axis."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rw_ros.live.view_frames import FrameTree, axis_rotation_xyzw


@pytest.mark.parametrize('axis', [(0, 0, 1), (0, 0, -1), (1, 0, 0), (0, -2, 0), (1, 1, 1),
                                  (0.816496580927726, 0.0, 0.5773502691896258), (1e-3, 0, -1)])
def test_a_wheel_frame_points_its_z_along_the_axis(axis: tuple[float, ...]) -> None:
    q = axis_rotation_xyzw(axis)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(Rotation.from_quat(q).apply([0.0, 0.0, 1.0]),
                               np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)


def test_the_tree_is_inertial_body_then_each_wheel_by_namespace() -> None:
    tree = FrameTree()
    tree.set_wheel('/sc/rw2', (0, 1, 0), (0.1, 0.2, 0.3))
    tree.set_wheel('/rw1', (1, 0, 0), (0.0, 0.0, 0.0))
    attitude = tuple(Rotation.from_rotvec([0.1, 0.2, 0.3]).as_quat())
    got = tree.transforms(attitude)
    assert [(p, c) for p, c, _, _ in got] == [('inertial', 'body'), ('body', 'rw1'),
                                              ('body', 'sc_rw2')]
    assert got[0][3] == attitude and got[2][2] == (0.1, 0.2, 0.3)
