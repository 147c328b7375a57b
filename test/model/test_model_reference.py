"""Change detector: a stored trajectory of the busy wheel, beside (never instead of) closed forms.

A change to the physics that moves this trajectory must be deliberate: rerun
`PYTHONPATH=test python test/model/test_model_reference.py --regenerate` and say why in the
commit message.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from model_helpers import busy_wheel, profile

REFERENCE = Path(__file__).resolve().parents[1] / 'data' / 'reference_busy_wheel.csv'
COLUMNS = ('time_s', 'speed_rad_s', 'angle_rad', 'current_a', 'motor_torque_nm',
           'friction_torque_nm', 'momentum_y', 'wrench_force_x', 'wrench_torque_z')


def trajectory() -> np.ndarray:
    """The busy wheel's profile at 1 kHz physics, every 10th cycle, as rows of COLUMNS."""
    rows = []
    for o in profile(busy_wheel(1000.0))[::10]:
        rows.append((o.time_s, o.speed_rad_s, o.angle_rad, o.current_a, o.motor_torque_nm,
                     o.friction_torque_nm, o.momentum_body[1], o.wrench_force_body[0],
                     o.wrench_torque_body[2]))
    return np.array(rows)


def test_busy_wheel_matches_the_stored_trajectory() -> None:
    """Same trajectory as stored, to 1e-9 of each column's full scale."""
    stored = np.loadtxt(REFERENCE, delimiter=',', skiprows=1)
    now = trajectory()
    assert stored.shape == now.shape
    scale = np.maximum(np.abs(stored).max(axis=0), 1e-30)
    np.testing.assert_allclose(now / scale, stored / scale, rtol=0, atol=1e-9)


if __name__ == '__main__' and '--regenerate' in sys.argv:
    REFERENCE.parent.mkdir(exist_ok=True)
    np.savetxt(REFERENCE, trajectory(), delimiter=',', header=','.join(COLUMNS), comments='',
               fmt='%.17g')
    print(f'wrote {REFERENCE}')
