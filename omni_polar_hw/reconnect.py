"""When the hardware node tries to reopen a board it lost, free of ROS.

`Reconnector` is the state machine of a link that a `RecoverableError`
(`omni_polar_hw.backends.base.BoardFault`: a reset board, an unplugged or
silent one) took down: CONNECTED -> RECONNECTING at the fault, with a first
attempt at once (a reset board is there, and is configured again within the
cycle); each failed attempt waits ``backoff_s``, doubling up to
``MAX_BACKOFF_FACTOR`` times that; a success goes back to CONNECTED. With
``give_up_s`` > 0, a link still down that long after the fault is GAVE_UP:
the node then latches a BACKEND fault (0 V, error state, ``exit_on_error``).
The node (`omni_polar_hw.hw_recovery`) does the reopening; this says when.
"""

import enum
import math
from dataclasses import dataclass

from omni_polar_control.core.errors import require_range

#: The longest wait between two attempts, in multiples of ``backoff_s``.
MAX_BACKOFF_FACTOR = 16
#: How long after a recovery [s] ``/diagnostics`` still warns with the fault mended.
RECOVERED_NOTE_S = 10.0


class LinkState(enum.Enum):
    """The board link as the node sees it."""

    CONNECTED = "connected"
    RECONNECTING = "reconnecting"  # 0 V, commands ignored, wheel states held and flagged
    GAVE_UP = "gave_up"  # no success within give_up_s: a latched fault follows


@dataclass(frozen=True)
class ReconnectConfig:
    """How a lost board is reopened.

    Attributes
    ----------
    enabled : bool
        Reopen after a `RecoverableError`; False: it latches a BACKEND fault.
    backoff_s : float
        Wait [s] after the first failed attempt; doubles at each failure up to
        ``MAX_BACKOFF_FACTOR`` times this.
    give_up_s : float
        Give up [s] after the fault if the link is still down; 0: never.
    """

    enabled: bool = True
    backoff_s: float = 0.1
    give_up_s: float = 0.0

    def __post_init__(self):
        require_range("serial.reconnect_backoff_s", self.backoff_s, 0.0, low_open=True)
        require_range("serial.reconnect_give_up_s", self.give_up_s, 0.0)


class Reconnector:
    """The link's state, its attempts and their schedule (module docstring).

    Parameters
    ----------
    config : ReconnectConfig

    Attributes
    ----------
    state : LinkState
    fault : object or None
        The fault being mended (a `BoardFault`), None while connected.
    attempts : int
        Failed attempts since the fault.
    recoveries : int
        Faults mended since construction.
    last : tuple or None
        ``(fault, outage [s], when mended [s])`` of the last fault mended.
    """

    def __init__(self, config=None):
        self.config = config or ReconnectConfig()
        self.state = LinkState.CONNECTED
        self.fault = None
        self.attempts = 0
        self.recoveries = 0
        self.last = None
        self._since = math.nan
        self._next = math.inf

    def lost(self, fault, now):
        """Note a fault at ``now`` [s] (monotonic); the first attempt is due at once."""
        self.state = LinkState.RECONNECTING
        self.fault = fault
        self.attempts = 0
        self._since = now
        self._next = now

    def due(self, now):
        """Whether an attempt is due at ``now`` [s]."""
        return self.state is LinkState.RECONNECTING and now >= self._next

    def wait_s(self):
        """Return the wait [s] after the failures so far (0 before the first)."""
        if self.attempts == 0:
            return 0.0
        factor = min(2 ** (self.attempts - 1), MAX_BACKOFF_FACTOR)
        return self.config.backoff_s * factor

    def failed(self, now):
        """Note a failed attempt at ``now`` [s]; return the new `LinkState`."""
        self.attempts += 1
        self._next = now + self.wait_s()
        give_up = self.config.give_up_s
        if give_up > 0.0 and now - self._since >= give_up:
            self.state = LinkState.GAVE_UP
        return self.state

    def succeeded(self, now):
        """Note that the link is back at ``now`` [s]; return the outage [s]."""
        outage = now - self._since
        self.last = (self.fault, outage, now)
        self.recoveries += 1
        self.state = LinkState.CONNECTED
        self.fault = None
        self._next = math.inf
        return outage

    def note(self, now):
        """Return a text on the last recovery within `RECOVERED_NOTE_S` of ``now``, or ""."""
        if self.last is None or now - self.last[2] > RECOVERED_NOTE_S:
            return ""
        fault, outage, _ = self.last
        name = getattr(fault, "value", str(fault))
        return f"recovered from {name} after {outage:.3f} s ({self.recoveries} so far)"
