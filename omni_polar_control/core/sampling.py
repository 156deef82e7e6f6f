"""The robot's one sample clock, as the controller sees it: free of ROS.

The hardware node's fixed-rate cycle reads the counters and numbers each
reading (``wheel_states.cycle``, stamped with the read time); odometry copies
cycle and stamp into the pose. In the sample-triggered mode
(`SyncMode.SAMPLE_TRIGGERED`) the controller steps its law once per reading:

- `SamplePairer` pairs each pose with the wheel state of the same cycle (the
  law needs the pose and the wheel speeds of one instant);
- `SampleClock` accepts each reading once (a duplicate or an older one is
  refused, so the law never sees a sample twice), gives the law its ``dt``
  from the stamps (not from a timer of its own), counts skipped readings and
  estimates the period the stamps actually show, against which the node's
  ``rate_hz`` is only a check.

The free-running mode (`SyncMode.FREE_RUNNING`) is the older scheme kept for
comparison: hardware and controller on their own timers.
"""

import enum
import math
import statistics
from collections import deque
from dataclasses import dataclass

from omni_polar_control.core.errors import ParameterError, require_range


class SyncMode(enum.Enum):
    """How the controller and the hardware node share time."""

    FREE_RUNNING = "free_running"          # each on its own timer: 1-2 periods of delay
    SAMPLE_TRIGGERED = "sample_triggered"  # one clock, the hardware's: ~1 ms of delay

    @classmethod
    def parse(cls, text, name="sync"):
        """Return the mode named ``text``; raise `ParameterError` naming ``name`` if none."""
        try:
            return cls(str(text).strip().lower())
        except ValueError:
            raise ParameterError(name, text, f"must be one of {', '.join(SYNC_CHOICES)}") \
                from None


#: The values of a ``sync`` parameter.
SYNC_CHOICES = tuple(m.value for m in SyncMode)


@dataclass(frozen=True)
class SampleStep:
    """One accepted reading.

    Attributes
    ----------
    cycle : int
        The hardware's cycle number of the reading.
    stamp : float
        Its read time [s].
    dt : float
        [s] from the previous accepted reading's stamp to this one's, capped at
        ``max_dt_periods`` nominal periods; the nominal period for the first.
    skipped : int
        Readings between the previous accepted one and this one (0 normally).
    first : bool
        The first reading, or the first after the hardware restarted its count.
    """

    cycle: int
    stamp: float
    dt: float
    skipped: int
    first: bool


def stamp_plausible(stamp, now, tolerance):
    """Whether ``stamp`` [s] is finite and at most ``tolerance`` [s] ahead of ``now`` [s].

    ``now`` is the arrival on the receiver's clock. A stamp from the future,
    taken, makes every real one after it look old (or late) for good: the
    receiver then drops them all, or never finds one fresh.
    """
    return math.isfinite(stamp) and stamp - now <= tolerance


def reading_in_order(stamp, last, now, tolerance):
    """Whether a reading stamped ``stamp`` [s] may follow the last one taken.

    ``last`` is the stamp of the last reading taken (None: none yet), ``now``
    the arrival [s] on the receiver's clock. Refused: a stamp `stamp_plausible`
    refuses, and one older than ``last``.
    """
    return stamp_plausible(stamp, now, tolerance) and (last is None or stamp >= last)


class SampleClock:
    """Accept each reading once; ``dt`` and the period from the stamps.

    Parameters
    ----------
    nominal_period : float
        The expected period [s] (``1 / rate_hz``): the first ``dt``, the cap's
        unit, and what `period` is checked against.
    max_dt_periods : float
        Cap of ``dt`` in nominal periods (a long gap must not make one huge
        integration step).
    window : int
        Intervals the period estimate is the median of.
    """

    def __init__(self, nominal_period, max_dt_periods=3.0, window=50):
        self.nominal_period = require_range("nominal_period", nominal_period, 0.0,
                                            low_open=True)
        self.max_dt = max_dt_periods * self.nominal_period
        self._intervals = deque(maxlen=window)
        self.last = None
        self.counts = {"accepted": 0, "duplicates": 0, "skipped": 0, "restarts": 0}

    def reset(self):
        """Forget the last reading (the next one is a first)."""
        self.last = None

    def accept(self, cycle, stamp):
        """Offer the reading ``cycle`` read at ``stamp`` [s].

        Returns
        -------
        SampleStep or None
            None for a reading stamped at or before the last accepted one (a
            duplicate or an older reading): the law must not see it. Cycle 0
            (a pose not from a wheel state) is judged by its stamp alone.
        """
        cycle = int(cycle)
        last = self.last
        if last is not None and stamp <= last.stamp:
            self.counts["duplicates"] += 1
            return None
        if cycle == 0 and last is not None:  # not numbered (not from a wheel state)
            step = SampleStep(0, stamp, min(stamp - last.stamp, self.max_dt), 0, False)
            self.counts["accepted"] += 1
            self.last = step
            return step
        first = last is None or cycle <= last.cycle  # a newer stamp, a lower cycle: restart
        if first:
            if last is not None:
                self.counts["restarts"] += 1
            step = SampleStep(cycle, stamp, self.nominal_period, 0, True)
        else:
            gap = cycle - last.cycle
            interval = stamp - last.stamp
            self._intervals.append(interval / gap)
            step = SampleStep(cycle, stamp, min(interval, self.max_dt), gap - 1, False)
            self.counts["skipped"] += gap - 1
        self.counts["accepted"] += 1
        self.last = step
        return step

    @property
    def period(self):
        """The period [s] the stamps show (median per reading), nominal until measured."""
        if not self._intervals:
            return self.nominal_period
        return statistics.median(self._intervals)

    def rate_error(self):
        """Return ``period / nominal_period - 1``: how far the stamps are from ``rate_hz``."""
        return self.period / self.nominal_period - 1.0

    def overrun(self, step, compute_s):
        """Whether a step overran: readings were skipped, or the compute took over a period."""
        return step.skipped > 0 or compute_s > self.period

    def age(self, now):
        """Return [s] since the last accepted reading's stamp (inf before the first)."""
        return math.inf if self.last is None else now - self.last.stamp


class SamplePairer:
    """Pair each pose with the wheel state of the same cycle.

    The wheel state normally arrives first (one hop from the hardware; the
    pose has two). A pose whose wheel state is not there yet waits for it; a
    pose of cycle 0 (not from a wheel state) pairs with the newest wheel
    state at once. If a newer wheel state arrives while a pose still waits,
    the pose's own was lost: it pairs with the newest one older than it, or
    that newer one if there is none (counted as ``unmatched``).

    Parameters
    ----------
    depth : int
        Wheel states kept.
    """

    def __init__(self, depth=8):
        self._wheels = deque(maxlen=depth)   # (cycle, item), cycles increasing
        self._pose = None                    # (cycle, item) waiting for its wheel state
        self.counts = {"paired": 0, "unmatched": 0}

    def reset(self):
        """Forget everything kept."""
        self._wheels.clear()
        self._pose = None

    def add_wheels(self, cycle, item):
        """Keep a wheel state; return ``(pose, wheels)`` if it completes a waiting pose."""
        cycle = int(cycle)
        if self._wheels and cycle <= self._wheels[-1][0]:
            self._wheels.clear()  # the hardware restarted its count
        self._wheels.append((cycle, item))
        if self._pose is None:
            return None
        pc, pose = self._pose
        if cycle == pc:
            return self._pair(pose, item, matched=True)
        if cycle > pc:  # the pose's own wheel state was lost
            older = [w for c, w in self._wheels if c < pc]
            return self._pair(pose, older[-1] if older else item, matched=False)
        return None

    def add_pose(self, cycle, item):
        """Offer a pose; return ``(pose, wheels)`` when its wheel state is known, else None."""
        cycle = int(cycle)
        if not self._wheels:
            self._pose = (cycle, item)
            return None
        if cycle == 0:
            return self._pair(item, self._wheels[-1][1], matched=True)
        for c, w in reversed(self._wheels):
            if c == cycle:
                return self._pair(item, w, matched=True)
        if cycle < self._wheels[-1][0]:
            older = [w for c, w in self._wheels if c < cycle]
            return self._pair(item, older[-1] if older else self._wheels[-1][1], matched=False)
        self._pose = (cycle, item)
        return None

    def _pair(self, pose, wheels, matched):
        self._pose = None
        self.counts["paired" if matched else "unmatched"] += 1
        return pose, wheels
