"""What the controller says on ``/diagnostics``: a level, a message and key/values (no ROS).

`ControllerHealth` takes each cycle's `CycleReport` (`record`: a few
assignments and one append, after the command is out) and condenses them on
demand (`status`) into a `Health`: OK while the law drives, WARN naming the
`HoldReason` while it holds 0 V, ERROR when the law faulted since the last
status (latched until then, so a fault between two statuses is still seen).
Its values are the achieved cycle rate (since the previous status, or the
first cycle, from the reports' stamps), the overruns, the compute time's p50 / p99 / max over
the last `WINDOW` cycles, the law's estimates and whether any sat at its
bound (the projection flags of the last step). The node turns a `Health`
into a ``diagnostic_msgs/DiagnosticStatus`` (`Level` is its byte).

`record` returns True when the level or the hold reason changed: the node
publishes at once then (at most every `MIN_GAP_S`), else every
`PERIOD_S`, so a hold is on ``/diagnostics`` well within 1.5 s.
"""

import collections
import enum
import math
from typing import NamedTuple

from omni_polar_control.core.control.states import ControllerStatus
from omni_polar_control.core.types import HoldReason, LimitFlags

#: Cycles the compute-time quantiles are taken over.
WINDOW = 1000
#: The status period [s] of the nodes (1 Hz, as the hardware's default).
PERIOD_S = 1.0
#: Least time [s] between two statuses published on a change.
MIN_GAP_S = 0.1
#: The projection flags that say an estimate sat at its bound, and the estimate's name.
AT_BOUND = ((LimitFlags.ALPHA_PROJECTED, "alpha"), (LimitFlags.BETA_PROJECTED, "beta"))


class Level(enum.IntEnum):
    """Severity (the byte of ``diagnostic_msgs/DiagnosticStatus.level``)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


class Health(NamedTuple):
    """One status: ``level``, ``message`` and ``values`` (``{key: text}``, in order)."""

    level: Level
    message: str
    values: dict


def quantiles_ms(seconds):
    """Return ``{"p50_ms", "p99_ms", "max_ms"}`` (text) of durations [s], nearest rank.

    Empty input: NaN for each.
    """
    s = sorted(seconds)
    if not s:
        return {"p50_ms": "nan", "p99_ms": "nan", "max_ms": "nan"}

    def q(f):
        return s[min(len(s) - 1, round(f * (len(s) - 1)))] * 1e3

    return {"p50_ms": f"{q(0.5):.3f}", "p99_ms": f"{q(0.99):.3f}", "max_ms": f"{s[-1] * 1e3:.3f}"}


def _text(value):
    """Return a value as text: floats to 6 significant digits, sequences comma-joined."""
    if isinstance(value, float):
        return f"{value:.6g}"
    if hasattr(value, "__len__") and not isinstance(value, str):
        return ", ".join(_text(float(v)) for v in value)
    return str(value)


class ControllerHealth:
    """The controller's cycles, condensed for ``/diagnostics`` (module doc).

    Parameters
    ----------
    rate_hz : float
        The nominal rate [Hz] (``rate_hz``), reported beside the achieved one.
    window : int
        Cycles the compute-time quantiles are taken over.
    """

    def __init__(self, rate_hz, window=WINDOW):
        self.rate_hz = float(rate_hz)
        self.compute = collections.deque(maxlen=int(window))
        self.last = None          # the latest CycleReport
        self.out = None           # the latest law output (its estimates and flags)
        self.faults = 0           # cycles whose law step faulted, since start
        self.holds = 0            # holds entered since start
        self.hold_since = None    # stamp [s] of the first cycle of the current hold
        self._fault_seen = False  # a fault since the last `status`
        self._key = None          # (status, hold) of the latest report
        self._rate_mark = None    # (stamp, cycle) at the last `status`
        self.rate = math.nan      # achieved cycles per second [Hz]

    def record(self, rep):
        """Take one cycle's report; return True if its level or hold reason changed."""
        self.last = rep
        if self._rate_mark is None:  # the first status's rate counts from here
            self._rate_mark = (rep.t, rep.cycle)
        self.compute.append(rep.compute_s)
        if rep.out is not None:
            self.out = rep.out
        if rep.status is ControllerStatus.ERROR:
            self.faults += 1
            self._fault_seen = True
        if rep.hold is not HoldReason.NONE:
            if self.hold_since is None:
                self.hold_since = rep.t
                self.holds += 1
        else:
            self.hold_since = None
        key = (rep.status, rep.hold)
        changed, self._key = key != self._key, key
        return changed

    def _measure_rate(self):
        rep = self.last
        mark = self._rate_mark
        if mark is not None and rep.t > mark[0]:
            self.rate = (rep.cycle - mark[1]) / (rep.t - mark[0])
        self._rate_mark = (rep.t, rep.cycle)

    def at_bound(self):
        """Return the names of the estimates at their bound in the last law step."""
        flags = LimitFlags(int(self.out.flags)) if self.out is not None else LimitFlags.NONE
        return [name for flag, name in AT_BOUND if flags & flag]

    def status(self, fault_text=""):
        """Return the `Health` now; clears the latched fault.

        Parameters
        ----------
        fault_text : str
            The law's last fault (``last_fault``), named in an ERROR message.
        """
        rep = self.last
        if rep is None:
            return Health(Level.STALE, "no cycle yet", {"rate_hz_target": f"{self.rate_hz:.1f}"})
        self._measure_rate()
        fault, self._fault_seen = self._fault_seen, False
        bound = self.at_bound()
        values = {"status": rep.status.name.lower(), "hold_reason": rep.hold.name.lower(),
                  "rate_hz_target": f"{self.rate_hz:.1f}", "rate_hz_achieved": f"{self.rate:.1f}",
                  "cycles": str(rep.cycle), "overruns": str(rep.overruns),
                  "law_faults": str(self.faults), "holds": str(self.holds)}
        values.update({f"compute_{k}": v for k, v in quantiles_ms(self.compute).items()})
        for name, value in (self.out.estimates.items() if self.out is not None else ()):
            values[name] = _text(value)
        values["estimate_at_bound"] = str(bool(bound))
        values["estimates_at_bound"] = ", ".join(bound) or "none"
        if fault or rep.status is ControllerStatus.ERROR:
            return Health(Level.ERROR, f"law fault: {fault_text or 'see the log'}: 0 V", values)
        if rep.hold is not HoldReason.NONE:
            held = rep.t - self.hold_since if self.hold_since is not None else 0.0
            values["hold_for_s"] = f"{held:.3f}"
            return Health(Level.WARN, f"hold: {rep.hold.name.lower()}: 0 V", values)
        text = "running" + (f" (estimate at its bound: {', '.join(bound)})" if bound else "")
        return Health(Level.OK, text, values)
