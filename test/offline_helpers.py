"""The offline closed loop's test helpers: a shipped loop with changes, and one run's rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rw_ros.model.attitude import CONTROLLER
from rw_ros.model.spacecraft import SPACECRAFT
from rw_ros.model.wheel.parameters import WHEEL
from rw_ros.offline.loop import ClosedLoop, LoopSetup, load_loop

REPO = Path(__file__).resolve().parents[1]
PYRAMID = REPO / 'config' / 'closed_loop.yaml'
THREE = REPO / 'config' / 'closed_loop_three_wheels.yaml'


def variant(path: Path, wheel: dict | None = None, spacecraft: dict | None = None,
            controller: dict | None = None,
            speeds: tuple[float, ...] | None = None) -> LoopSetup:
    """A shipped loop with changes to every wheel, the spacecraft and the controller."""
    setup = load_loop(path)
    wheels = {}
    for i, (ns, c) in enumerate(setup.wheels.items()):
        changes = dict(wheel or {})
        if speeds is not None:
            changes['wheel.initial_speed'] = speeds[i]
        wheels[ns] = WHEEL.from_flat(changes, base=c)
    return LoopSetup(SPACECRAFT.from_flat(spacecraft or {}, base=setup.spacecraft),
                     CONTROLLER.from_flat(controller or {}, base=setup.controller), wheels)


def run(setup: LoopSetup, duration_s: float, rate_hz: float = 10.0
        ) -> tuple[tuple[str, ...], np.ndarray]:
    """Columns and rows of a loop run."""
    loop = ClosedLoop(setup)
    return loop.columns, np.array(list(loop.run(duration_s, rate_hz)))
