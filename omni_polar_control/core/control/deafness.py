"""When a process that was stopped stays deaf to an input: it stops itself once more.

After a stop of the controller's process (SIGSTOP, a starved core), about one
stop in 10-30 leaves it hearing nothing more from one other process while that
process goes on publishing and stays matched: every topic of that process,
reliable or best effort, for any executor. It is Fast DDS's shared-memory
transport: the same stops over UDP alone never did (docs/results.md,
stopped-processes-transports), and bringup runs its nodes so. Where shared
memory stays (rmw_fastrtps adds it itself under LOCALHOST discovery), a
subscription made anew, a new DDS participant in the same process and the
process started anew under its PID all stayed deaf; another stop of 2.5-3 s
healed it, where stops of 0.5 s and 1 s did not, and 2 s only half the time
(measured). So the remedy is that stop: `DeafWatch` says when, and the node
stops its own process for ``deaf_stop_s`` (0 V meanwhile: the hardware's
command timeout), a helper process continuing it.

The rule, judged on the node's own clock at its watchdog's ticks:

- the process was stopped: a tick came more than ``gap_s`` after the one
  before (the watchdog ticks every few tens of ms when it runs);
- an input that arrived in the ``gap_s`` before the stop (it was flowing)
  has not arrived since the resume, for ``after_s``, while its publisher is
  still matched (a publisher that went away is a different fault: the holds
  deal with it).

One verdict per stop; the remedy's own stop is a stop too, so a remedy that did
not heal is judged again, up to ``DeafWatch.tries`` times in a row.
"""

import dataclasses
import math

__all__ = ["AFTER_S", "SELF_STOP", "DeafWatch"]

#: What the node's log says when it stops itself (benchmarks count these lines).
SELF_STOP = "stops itself to hear again"
#: [s] Silence after the resume before an input is judged deaf: resumes drove again within
#: 0.03-0.38 s beside two busy loops (bench_stop); a verdict too early costs one more stop.
AFTER_S = 0.4


@dataclasses.dataclass
class DeafWatch:
    """Judge, at each watchdog tick, whether this process came back deaf to an input.

    Parameters
    ----------
    gap_s : float
        [s] A tick this long after the previous one means the process was
        stopped (the controller's ``input_timeout_s``).
    after_s : float
        [s] Silence of a flowing, matched input after the resume before it is
        judged deaf; 0 or less: never.
    tries : int
        Verdicts in a row on the same inputs (each remedy's stop judged again)
        before the watch gives up on them until they are heard again.
    """

    gap_s: float
    after_s: float = AFTER_S
    tries: int = 2
    _last: float | None = None     # the previous tick [s]
    _resumed: float | None = None  # the first tick after the stop being judged [s]
    _mid: float = 0.0              # the middle of that gap: arrivals after it are the resume's
    _flowing: tuple = ()           # the inputs judged after that stop
    _deaf: tuple = ()              # the last verdict's inputs, judged again after a stop
    _streak: int = 0               # verdicts in a row on them

    def check(self, now, arrived, matched):
        """Return the names of the inputs judged deaf at ``now`` [s], or an empty tuple.

        Parameters
        ----------
        now : float
            [s] This tick, on the clock of ``arrived``.
        arrived : dict
            Input name -> the arrival [s] of its latest message (None: none yet).
        matched : callable
            ``matched(name)``: whether a publisher of that input is matched now
            (asked only when a verdict is due: it costs a call into the middleware).
        """
        if self.after_s <= 0.0 or not math.isfinite(now):
            return ()
        last, self._last = self._last, now
        if last is not None and now - last > self.gap_s:
            # Callbacks may run between the resume and this tick, and between the last tick
            # and the stop: an arrival in the gap's first half came before the stop.
            self._resumed, self._mid = now, 0.5 * (last + now)
            flowing = {n for n, t in arrived.items()
                       if t is not None and last - self.gap_s <= t <= self._mid}
            self._flowing = tuple(sorted(flowing | set(self._deaf)))
        if self._resumed is None:
            return ()
        quiet = [n for n in self._flowing if arrived[n] is None or arrived[n] <= self._mid]
        if not quiet:
            self._resumed, self._deaf, self._streak = None, (), 0  # all heard again
            return ()
        if now - self._resumed < self.after_s:
            return ()
        self._resumed = None  # one verdict per stop
        deaf = tuple(n for n in quiet if matched(n))
        self._streak = self._streak + 1 if deaf and deaf == self._deaf else 1
        self._deaf = deaf
        return deaf if self._streak <= self.tries else ()
