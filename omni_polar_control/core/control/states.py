"""What the supervisor reads and reports: its states, the fault bits, its limits (no ROS).

The numbers of `ControllerStatus` and `WheelFault` are the messages'
(``ControllerState.STATUS_*``, ``WheelState.FAULT_*``; test_supervisor.py
reads them from the ``.msg`` files).
"""

import enum
from dataclasses import dataclass
from typing import NamedTuple

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.types import HoldReason


class ControllerStatus(enum.IntEnum):
    """What the controller did in a cycle (``ControllerState.STATUS_*``)."""

    IDLE = 0        # waiting for inputs: 0 V
    RUNNING = 1     # law running
    HOLD_ZERO = 2   # an input is missing, stale or invalid, or the drives are off: 0 V
    ERROR = 3       # the law failed: 0 V


class WheelFault(enum.IntFlag):
    """The wheel state's fault bits the supervisor acts on (``WheelState.FAULT_*``)."""

    NONE = 0
    COUNTER_FROZEN = 2
    BACKEND = 4
    COMMAND_TIMEOUT = 8
    ESTOP = 32
    INACTIVE = 128


#: The bits as plain ints: tested once per cycle, where IntFlag arithmetic costs a microsecond.
ESTOP_BITS, BACKEND_BITS, INACTIVE_BITS, COMMAND_TIMEOUT_BITS = (
    int(WheelFault.ESTOP), int(WheelFault.BACKEND | WheelFault.COUNTER_FROZEN),
    int(WheelFault.INACTIVE), int(WheelFault.COMMAND_TIMEOUT))


@dataclass(frozen=True)
class InputLimits:
    """How inputs are judged (the node parameters of the same names).

    Attributes
    ----------
    input_timeout_s : float
        Inputs that arrived longer ago than this [s] give 0 V, > 0.
    stamp_tolerance_s : float
        Inputs stamped further than this [s] from their arrival give 0 V, > 0.
    stamp_offset_s : float
        Added to the outgoing stamps [s] (tests of clock offsets; 0 otherwise).
    """

    input_timeout_s: float = 0.1
    stamp_tolerance_s: float = 0.75
    stamp_offset_s: float = 0.0

    def __post_init__(self):
        require_range("input_timeout_s", self.input_timeout_s, 0.0, low_open=True)
        require_range("stamp_tolerance_s", self.stamp_tolerance_s, 0.0, low_open=True)

    @classmethod
    def from_values(cls, values):
        """Return the limits of node parameter ``values`` ({name: value})."""
        return cls(float(values["input_timeout_s"]), float(values["stamp_tolerance_s"]),
                   float(values["stamp_offset_s"]))


class CycleReport(NamedTuple):
    """One control cycle, for the controller's state message."""

    t: float                  #: the cycle's outgoing stamp [s]
    status: ControllerStatus
    out: object               #: the law's ControlOutput (None while holding)
    compute_s: float          #: [s] of this cycle's work
    overruns: int             #: since start
    cycle: int                #: cycles since start
    hold: HoldReason
    pose: object              #: (stamp [s], z) stepped on, or None
    flags: object             #: LimitFlags.INPUT_STALE if an input is stale, else None
