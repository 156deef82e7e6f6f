"""A graph's measured timing, replayed offline: when each reading came, when its answer.

A graph's sample clock is not the ideal one. On a busy machine a reading
comes 15-25 ms after the one before instead of 10 (the hardware's process
stalled: the DAC held its voltage meanwhile), and the read→write latency's
p99 is several times its p50: some answers come after the next reading, some
never. `ReplayedTiming` gives the offline simulator both sequences, in order
and cyclically (``SimOptions.latency_trace_s`` and ``interval_trace_s``, e.g.
a bag's ``WheelState.answer_latency`` values and the intervals between its
stamps): reading ``k`` is taken ``intervals[k-1]`` after reading ``k - 1``,
and its answer is written ``latencies[k]`` after it, by the hardware node's
rule (``omni_polar_hw.sample_sync``): if it comes before the reading after
next (it answers the newest reading or the one before) and no answer to a
newer reading was written already. Between writes the last voltage holds
(the DAC's zero-order hold), so a missing answer (``inf`` or NaN) is a missed
sample.
"""

import bisect
import math


class ReplayedTiming:
    """The sample instants and the voltage over each period.

    Parameters
    ----------
    latencies_s : sequence of float
        Latency [s] of the answer to reading ``k`` (``latencies_s[k % len]``);
        ``inf`` or NaN: never answered.
    dt : float
        The nominal period [s]: every interval if ``intervals_s`` is None.
    intervals_s : sequence of float or None
        [s] from reading ``k`` to reading ``k + 1`` (``intervals_s[k % len]``).
    """

    def __init__(self, latencies_s, dt, intervals_s=None):
        self._lat = tuple(float(v) for v in latencies_s)
        self._dt = float(dt)
        self._iv = None if intervals_s is None else tuple(float(v) for v in intervals_s)
        self._queue = []          # (write time, reading k, voltage), by write time
        self._last = -1           # newest reading whose answer was written
        self.voltage = (0.0, 0.0, 0.0)
        self.written = 0
        self.refused = 0

    def interval(self, k):
        """Return [s] from reading ``k`` to reading ``k + 1``."""
        return self._dt if self._iv is None else self._iv[k % len(self._iv)]

    def offer(self, k, t, voltage):
        """Queue the answer to reading ``k`` (read at ``t`` [s]) at its latency."""
        d = self._lat[k % len(self._lat)]
        after_next = t + self.interval(k) + self.interval(k + 1)
        if math.isfinite(d) and d >= 0.0 and t + d < after_next:
            bisect.insort(self._queue, (t + d, k, tuple(voltage)))
        else:
            self.refused += 1

    def segments(self, k, t):
        """Return ``[(voltage, duration), ...]`` from reading ``k`` (at ``t``) to the next."""
        end = t + self.interval(k)
        out, start = [], t
        queue = self._queue
        while queue and queue[0][0] < end:
            at, j, u = queue.pop(0)
            if j <= self._last:  # an answer to a newer reading was written first: stale
                self.refused += 1
                continue
            if at > start:
                out.append((self.voltage, at - start))
                start = at
            self.voltage, self._last = u, j
            self.written += 1
        out.append((self.voltage, end - start))
        return out
