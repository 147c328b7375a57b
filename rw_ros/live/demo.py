"""The closed-loop demo: the same slew offline (`rw-ros loop`) and live through the nodes.

The spacecraft of config/closed_loop.yaml (four wheels in a pyramid, a 90° slew about an oblique
axis) runs twice from one derived params file: offline in this process, and live as separate
processes (the nodes `rw-ros launch` starts) on the spacecraft's paced `/clock` at clock.speed
0.0, recorded by `rw-ros record --use-sim-time` into a bag that
`rw_ros.interface.closed_loop.loop_columns` turns into `rw-ros loop`'s columns. The derived file
lowers the telemetry rate to DEMO_RATE_HZ (physics stays at 1 kHz) so that the live run, a round
trip between six processes per period, finishes in seconds of wall time.

Nothing of model time 0 may be lost: the live run starts as `rw-ros launch FILE --record DIR`
does, by one rule (`rw_ros.live.staged_start`): the recorder, the wheels and the controller first,
the spacecraft once the recorder has subscribed to their topics, its clock held at the start
until the recorder has subscribed to the spacecraft's too; then released to clock.speed 0.0.
The derived file holds the clock as well (clock.speed HELD_SPEED), so that a user who launches
it by hand sees the loop wait until told (the demo prints how).
"""

from __future__ import annotations

import math
import shutil
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rw_ros.interface.names import SPACECRAFT_NODE, WHEEL_NODE, fqn
from rw_ros.live.domain import use_free_domain
from rw_ros.live.staged_start import HELD_SPEED
from rw_ros.offline.loop import LoopSetup, load_loop
from rw_ros.params.errors import ParamsFileError
from rw_ros.params.input_files import read_text

DEMO_RATE_HZ = 10.0
"""Telemetry and imu rate of the demo's runs, Hz (the file's 100 Hz, lowered for wall time)."""
LIVE_WAIT_S = 180.0
"""Longest wall time the live run may take before the demo gives up on it."""


def demo_params(source: str | Path, out: str | Path) -> Path:
    """Write `source` with the demo's rates and a paced clock (speed 0.0); the new file's path."""
    doc = yaml.safe_load(read_text(source, 'params file', ParamsFileError))
    wheels = doc[f'/**/{WHEEL_NODE}']['ros__parameters']
    wheels['publish_rate'] = DEMO_RATE_HZ
    spacecraft = doc[fqn('/', SPACECRAFT_NODE)]['ros__parameters']
    spacecraft['publish_rate'] = DEMO_RATE_HZ
    spacecraft['wheel_timeout'] = 5.0  # s of wall time a node may take to answer a period
    # The clock starts (all but) frozen; run_live releases it to 0.0, as fast as the wheels keep
    # up, once the recorder has subscribed to every topic, so that no period goes unrecorded.
    spacecraft['clock'] = {'publish': True, 'speed': HELD_SPEED}
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    header = (f'# Derived by rw-ros demo from {source}: telemetry at {DEMO_RATE_HZ:g} Hz, '
              '/clock paced by the spacecraft, held at\n# its start until rw-ros demo sets '
              'clock.speed to 0.0 (as fast as the wheels keep up); wheel_timeout 5 s of wall '
              'time.\n')
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False), encoding='utf-8')
    return path


def coupling_lag_bound_deg(setup: LoopSetup, periods: int = 2) -> float:
    """How far the live loop's attitude error may part from `rw-ros loop`'s, degrees.

    Offline a coupled wheel (`body_accel_topic`) gets each cycle's body acceleration ω̇
    predicted (`rw_ros.offline.loop.BodyCoupling`); live, wheel_node applies the spacecraft's
    `accel` (ω̇ over the period just ended) from its arrival: over the next period, or the one
    after if it arrives after the next `/clock` (`periods` = 2). The rotors' inertial momentum then
    lags by Σ I â âᵀ (ω(t) − ω(t − periods·T)), so the body's rate leads by J⁻¹ Σ I â âᵀ ·
    periods·T · ω̇; over the slew's rise to max_slew_rate (and its fall) the attitude moves at most
    by ‖J⁻¹ Σ I â âᵀ‖ · periods·T · max_slew_rate before the controller corrects any of it. T is
    the wheels' period (1/publish_rate). 0.0 without coupled wheels.
    """
    rotors = np.zeros((3, 3))
    for c in setup.wheels.values():
        if c.body_accel_topic:
            axis = np.asarray(c.wheel.axis, dtype=np.float64)
            rotors += c.wheel.inertia * np.outer(axis, axis) / (axis @ axis)
    inertia = np.reshape(np.asarray(setup.spacecraft.inertia, dtype=np.float64), (3, 3))
    lead = float(np.linalg.norm(np.linalg.solve(inertia, rotors), 2))
    period_s = 1.0 / next(iter(setup.wheels.values())).publish_rate
    return math.degrees(lead * periods * period_s * setup.controller.max_slew_rate)


def _wait(what: str, done: Any, staged: Any, deadline: float, log_dir: Path) -> None:
    """Poll `done()` until true; RuntimeError when a process ends first or the deadline passes."""
    while not done():
        ended = [p.label for p in staged.ended()]
        if ended or time.monotonic() > deadline:
            why = f'{", ".join(ended)} ended' if ended else 'timed out'
            raise RuntimeError(f'waiting for {what}: {why}; logs in {log_dir}')
        time.sleep(0.1)


def run_live(params: Path, duration_s: float, bag_dir: Path,
             log_dir: Path) -> dict[str, np.ndarray]:
    """Run the loop's nodes to duration_s of model time, recorded into bag_dir; its columns.

    The columns are `rw-ros loop`'s (`rw_ros.interface.closed_loop.loop_columns` of the bag), rows
    from model time 0 to duration_s. An existing bag_dir is replaced. Raises RuntimeError.
    """
    from rw_ros.live.launch_runner import plan
    from rw_ros.live.staged_start import StagedStart

    use_free_domain()  # before rclpy starts: the nodes inherit it
    setup = load_loop(params)
    if bag_dir.exists():
        shutil.rmtree(bag_dir)
    bag_dir.parent.mkdir(parents=True, exist_ok=True)
    # the one start rule of rw-ros launch --record: the clock held until the recorder has
    # subscribed to every topic of the plan, then released to 0.0 (as fast as the nodes answer)
    staged = StagedStart(plan(params), bag_dir, 0.0, setup.controller.command_mode,
                         log_dir=log_dir, echo=None)
    _run_to(staged, setup, duration_s, log_dir)
    return _bag_columns(bag_dir, setup, duration_s)


def _run_to(staged: Any, setup: LoopSetup, duration_s: float, log_dir: Path) -> None:
    """Start the staged processes, wait for duration_s of model time, stop them all."""
    from rw_ros.nodes.spacecraft_node import CLOCK_START_NS

    period_ns = round(1e9 / setup.spacecraft.publish_rate)
    end_ns = CLOCK_START_NS + round(duration_s * 1e9) + 2 * period_ns
    statuses: list[str] = []
    try:
        deadline = time.monotonic() + LIVE_WAIT_S
        problem = staged.start()
        if problem:
            raise RuntimeError(f'{problem}; logs in {log_dir}')
        _wait(f'{duration_s:g} s of model time', lambda: staged.clock_ns() >= end_ns, staged,
              deadline, log_dir)
    finally:
        # the nodes first, then the recorder, which writes what it has received and closes
        statuses += staged.failures(staged.stop())
    if statuses:
        raise RuntimeError(f'{"; ".join(statuses)}; logs in {log_dir}')


def _bag_columns(bag_dir: Path, setup: LoopSetup, duration_s: float) -> dict[str, np.ndarray]:
    """The loop's columns of the recorded bag, from model time 0 to duration_s."""
    from rw_ros.files.bags import open_bag
    from rw_ros.interface.closed_loop import TIME_COLUMN
    from rw_ros.interface.closed_loop import loop_columns as columns_of
    from rw_ros.model.attitude import AttitudeController

    bag = open_bag(bag_dir)
    # the target as the offline loop's controller holds it (normalised), for the same error_deg
    target = AttitudeController(setup.controller).target.as_quat().tolist()
    columns = columns_of(bag.messages, target, list(setup.spacecraft.wheels))
    keep = columns[TIME_COLUMN] <= duration_s + 1e-9
    return {name: values[keep] for name, values in columns.items()}
