"""One reaction wheel: its parameters, inputs, the physics step and what it reports.

`wheel` holds `Wheel` (the step's driver); `output` the `Output` it reports and the wrench it
averages; `commands` the modes, `CommandResult` and the command current; `state` the rotor's
state and the noise stream; `parameters` the frozen `WheelConfig`; `inputs` the input events and
schedules; `segments`, `fast_path`, `rotor`, `drive`, `friction`, `harmonics`, `imbalance`,
`sensor`, `thermal` the physics of one step; `sampling` and `speed_loop` the checks of a
configuration's rates and gains.
"""

from rw_ros.model.wheel.commands import IMPLAUSIBLE, MODES, CommandResult
from rw_ros.model.wheel.output import Output, wrap_angle
from rw_ros.model.wheel.wheel import Wheel

__all__ = ['IMPLAUSIBLE', 'MODES', 'CommandResult', 'Output', 'Wheel', 'wrap_angle']
