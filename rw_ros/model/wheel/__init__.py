"""One reaction wheel: its parameters, inputs, the physics step and what it reports.

`wheel` holds `Wheel` (the step's driver) and `Output`; `parameters` the frozen `WheelConfig`;
`inputs` the input events and schedules; `segments`, `fast_path`, `rotor`, `drive`, `friction`,
`harmonics`, `imbalance`, `sensor`, `thermal` the physics of one step; `sampling` and
`speed_loop` the checks of a configuration's rates and gains.
"""

from rw_ros.model.wheel.wheel import IMPLAUSIBLE, MODES, CommandResult, Output, Wheel, wrap_angle

__all__ = ['IMPLAUSIBLE', 'MODES', 'CommandResult', 'Output', 'Wheel', 'wrap_angle']
