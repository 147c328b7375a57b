"""`rw-ros loop --out DIR`: the offline closed loop as a bag of the live nodes' topics.

Every wheel's telemetry topics (the contract's six, `truth/joint_states`, `temperature`) with
wheel_node's own messages (`TelemetryMessages`), each
wheel's `cmd/torque` (or `cmd/current`) at the control ticks, and the spacecraft's `imu`,
`angular_momentum`, `accel`, `pose` and the controller's `control_torque`, `attitude_error` and
`~/status` (the values of its control output: `error_deg` and flags), stamped as
the live nodes stamp them and received at their stamps (commands: at the tick). `rw-ros plot
DIR` draws it as it draws a recording of the live loop.

Every message is built by the live nodes' own conversions (`TelemetryMessages` of wheel_node,
`body_messages`, `control_messages` and `control_status` of spacecraft_node and
attitude_controller_node).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rw_ros.interface.names import command_topic, hardware_id, status_name, status_topic
from rw_ros.offline.loop import (
    CONTROLLER_NODE,
    ClosedLoop,
    LoopSetup,
    WheelEvent,
    setup_of,
    wheel_node_name,
)


def loop_records(loop: ClosedLoop, duration_s: float, rows: list[list[float]],
                 rate_hz: float | None = None,
                 progress: Callable[[int, int], None] | None = None
                 ) -> Iterator[tuple[str, int, Any]]:
    """Run the loop; yield (topic, receive time ns, message) as the nodes publish, in time order.

    The CSV rows of the same run are appended to `rows` as they come; `progress(done_ms,
    total_ms)` is called on every row.
    """
    from std_msgs.msg import Float64

    from rw_ros.nodes.conversions import TelemetryMessages
    from rw_ros.nodes.loop_conversions import body_messages, control_messages, control_status

    builders = []
    for ns in loop.names:
        config = loop.setup.wheels[ns]
        builders.append(TelemetryMessages(config.frame_id, config.joint_name,
                                          status_name(wheel_node_name(ns)), hardware_id(ns)))
    prefixes = [ns.rstrip('/') for ns in loop.names]
    command = command_topic(loop.mode)
    controller_status = status_topic(CONTROLLER_NODE)
    pending: list[tuple[str, int, Any]] = []

    def record(stamp_ns: int, what: str, value: object) -> None:
        if what == 'wheels':
            for prefix, builder, out in zip(prefixes, builders, value, strict=True):
                for topic, msg in builder.build(out, stamp_ns).items():
                    pending.append((f'{prefix}/{topic}', stamp_ns, msg))
        elif what == 'body':
            pending.extend((f'/{t}', stamp_ns, m)
                           for t, m in body_messages(stamp_ns, value).items())
        else:
            control, commands = value
            pending.extend((f'/{t}', stamp_ns, m)
                           for t, m in control_messages(stamp_ns, control).items())
            pending.append((controller_status, stamp_ns, control_status(stamp_ns, control)))
            pending.extend((f'{prefix}/{command}', stamp_ns, Float64(data=float(c)))
                           for prefix, c in zip(prefixes, commands, strict=True))

    total_ms = round(duration_s * 1e3)
    for row in loop.run(duration_s, rate_hz, record):
        rows.append(row)
        if progress is not None:
            progress(round(row[0] * 1e3), total_ms)
        yield from pending
        pending.clear()
    yield from pending


def write_loop_bag(params_file: str | Path | LoopSetup, duration_s: float, path: str | Path,
                   rate_hz: float | None = None,
                   progress: Callable[[int, int], None] | None = None,
                   body_coupling: bool = True, events: Sequence[WheelEvent] = ()
                   ) -> tuple[tuple[str, ...], NDArray[np.float64], int]:
    """Run the closed loop of a params file (or a loaded one) into a bag at `path`; (columns,
    rows, messages)."""
    from rw_ros.files.bags import write_messages

    loop = ClosedLoop(setup_of(params_file), body_coupling, events)
    rows: list[list[float]] = []
    count = write_messages(path, loop_records(loop, duration_s, rows, rate_hz, progress))
    return loop.columns, np.array(rows, dtype=np.float64), count
