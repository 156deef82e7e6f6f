"""The hardware side of the sample clock: which command to write, when; free of ROS.

Each cycle of the hardware node reads the counters (reading ``k``, cycle
number and read time) and publishes them. A command names the reading it
answers (``WheelVoltages.reading_cycle``). `AnswerTracker` decides, for a
command arriving between cycles, whether the node writes it at once:

- **Sample-triggered** (`SyncMode.SAMPLE_TRIGGERED`): written when it
  arrives if it answers the newest reading, or the one before it (a slow
  link: its answer came after the next read) provided nothing answering a
  newer reading was written yet; a command answering an older reading, or a
  reading already answered, is not written (counted ``stale``). A command
  answering no reading (cycle 0: a stop from the controller's watchdog, a
  tool) is written when it arrives. A reading whose own answer is not written
  within ``deadline_periods`` (1.5) periods of its read is a **missed sample**
  (counted; a late answer is still written if the rule above lets it): the DAC
  keeps the last voltage meanwhile (zero-order hold, as a DAC does); 0 V only
  after ``command_timeout_s``, by the command gate.
- **Free-running** (`SyncMode.FREE_RUNNING`): every command is taken and
  written at the next cycle, as before; nothing is counted stale or missed.

Either way each write of a command answering a new reading gives a
read→write latency (`on_write`), reported with the next reading
(`take_answer`) and summarised for ``/diagnostics`` (`latency_summary`).
"""

from collections import deque

from omni_polar_control.core.sampling import SyncMode


class AnswerTracker:
    """Readings, the commands answering them, and the latencies (see the module doc).

    Parameters
    ----------
    mode : SyncMode
    period : float
        The hardware's period [s] (``1 / rate_hz``).
    deadline_periods : float
        An answer later than this many periods after its reading misses the sample.
    depth : int
        Readings remembered (older ones are stale by rule anyway).
    window : int
        Latencies kept for `latency_summary`.
    """

    def __init__(self, mode, period, deadline_periods=1.5, depth=8, window=2000):
        self.mode = mode
        self.deadline = deadline_periods * period
        self._depth = depth
        self._reads = {}                    # cycle -> read time, the last `depth`, in order
        self._newest = 0
        self._pending = {}                  # cycle -> read time, not yet answered or missed
        self.last_written = 0               # newest reading a written command answered
        self._answer = (0, float("nan"))    # (cycle, latency) since the last take
        self.latencies = deque(maxlen=window)
        self.counts = {"missed": 0, "stale": 0, "answered": 0}

    @property
    def triggered(self):
        """Whether commands are written when they arrive (sample-triggered)."""
        return self.mode is SyncMode.SAMPLE_TRIGGERED

    def restart(self):
        """Forget readings and answers (a new activation numbers its cycles from 1)."""
        self._reads.clear()
        self._newest = 0
        self._pending.clear()
        self.last_written = 0
        self._answer = (0, float("nan"))

    def on_read(self, cycle, t):
        """Register reading ``cycle`` read at monotonic ``t`` [s]; count the missed ones."""
        self._expire(t)
        c, t = int(cycle), float(t)
        reads = self._reads
        reads[c] = t
        if len(reads) > self._depth:
            del reads[next(iter(reads))]
        self._newest = c
        if self.triggered:
            self._pending[c] = t

    @property
    def newest(self):
        """The newest reading's cycle (0 before the first)."""
        return self._newest

    def offer(self, reading_cycle):
        """Return whether a command answering ``reading_cycle`` is to be written now.

        Free-running: always True (the cycle writes it). Sample-triggered: see
        the module doc; a refusal is counted ``stale``.
        """
        c = int(reading_cycle)
        if not self.triggered or c == 0:
            return True
        if c in self._reads and c > self.last_written and c >= self._newest - 1:
            return True
        self.counts["stale"] += 1
        return False

    def on_write(self, reading_cycle, t):
        """Note a write at monotonic ``t`` [s] of a command answering ``reading_cycle``.

        Returns
        -------
        float or None
            The read→write latency [s] if this is the first write answering
            that reading (and it is known), else None.
        """
        c = int(reading_cycle)
        if c == 0 or c <= self.last_written:
            return None
        t_read = self._reads.get(c)
        if t_read is None:
            return None
        self.last_written = c
        for j in [j for j in self._pending if j <= c]:
            # An older reading's own answer can no longer be written (it would be stale).
            t_j = self._pending.pop(j)
            self.counts["answered" if j == c and t - t_j <= self.deadline else "missed"] += 1
        latency = t - t_read
        self.latencies.append(latency)
        self._answer = (c, latency)
        return latency

    def take_answer(self):
        """Return ``(cycle, latency [s])`` of the last answer since the previous call.

        ``(0, nan)`` when no command answering a reading was written since.
        """
        answer, self._answer = self._answer, (0, float("nan"))
        return answer

    def latency_summary(self):
        """Return ``{"latency_p50_ms", "latency_p99_ms", "latency_max_ms"}`` of the window."""
        if not self.latencies:
            return {}
        s = sorted(self.latencies)

        def q(f):
            return s[min(len(s) - 1, round(f * (len(s) - 1)))] * 1e3

        return {"latency_p50_ms": f"{q(0.5):.3f}", "latency_p99_ms": f"{q(0.99):.3f}",
                "latency_max_ms": f"{s[-1] * 1e3:.3f}"}

    def _expire(self, now):
        for j in [j for j, t_j in self._pending.items() if now - t_j > self.deadline]:
            del self._pending[j]
            self.counts["missed"] += 1


class SampledWrites:
    """What the node writes, when: the command gate's decisions on the sample clock.

    The node does the I/O (read, write, publish); this decides. ``on_cycle``
    and ``on_command`` return the command to write now (or None: write
    nothing, the DAC holds), and the node reports each completed write with
    `written`, which books the read→write latency.

    Parameters
    ----------
    gate : omni_polar_hw.safety.CommandGate
    tracker : AnswerTracker
    period : float
        The hardware's period [s].
    """

    def __init__(self, gate, tracker, period):
        self.gate = gate
        self.tracker = tracker
        self.period = period
        self._reading = 0      # the reading the gate's command answers
        self._pending = None   # (reading) of the command returned for writing, not yet written
        self._last_write = None

    def restart(self):
        """Start a new activation: forget readings, the command's reading, the last write."""
        self.tracker.restart()
        self._reading = 0
        self._pending = None
        self._last_write = None

    def on_cycle(self, now, dt, cycle, t_read):
        """Decide the cycle after reading ``cycle`` at ``t_read`` [s]; return a `CycleOutput`.

        Its ``command`` is None when nothing is to be written (sample-triggered
        and no stop); free-running it is the gate's command of this cycle.
        """
        self.tracker.on_read(cycle, t_read)
        out = self.gate.step(now, dt, hold=self.tracker.triggered)
        if out.command is not None:
            self._pending = 0 if out.safety_stop else self._reading
        return out

    def on_command(self, values, reading_cycle, now, stamp_age=None):
        """Take a command arrived at ``now`` [s]; return the `DacCommand` to write now, or None.

        Free-running: the gate keeps it for the next cycle (None). Sample-
        triggered: a command answering a recent reading is returned (see
        `AnswerTracker.offer`); a stale one is dropped before the gate sees it,
        so it does not refresh the command's age either.
        """
        if not self.tracker.offer(reading_cycle):
            return None
        self.gate.submit(values, now, stamp_age)
        self._reading = int(reading_cycle)
        g = self.gate
        if not self.tracker.triggered or not g.active or g.estopped or g.latched \
                or g.suspended:
            return None
        last = self._last_write
        out = g.step(now, self.period if last is None else now - last)
        self._pending = 0 if out.safety_stop else self._reading
        return out.command

    def quiet(self):
        """Whether only a stop can be written before the next read.

        Free-running the cycle writes, right after its read; sample-triggered once
        the newest reading's answer is written (a late answer to it may still come
        while it is not).
        """
        t = self.tracker
        return not t.triggered or t.last_written >= t.newest

    def written(self, t):
        """Note that the command last returned was written at ``t`` [s]; book its latency."""
        self._last_write = t
        if self._pending:
            self.tracker.on_write(self._pending, t)
        self._pending = None
