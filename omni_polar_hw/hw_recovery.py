"""The hardware node's recovery from the board faults a reopen mends (serial backend).

A mixin of `omni_polar_hw.hardware_node.HardwareNode` (as `hw_writes` is). With
``serial.reconnect``, a `omni_polar_hw.backends.base.RecoverableError` on the
loop's or a command's path (a reset board, an unplugged or silent one) does not
latch a fault; instead, in the same cycle:

- the fault is named in the write log (``<wall time> fault board_reset`` or
  ``link_lost``: three fields, which the 7-field write readers skip);
- the gate holds 0 V and ignores commands (`CommandGate.suspend`); the board
  holds 0 V by itself: a reset one comes back with its outputs off, a lost one
  zeroes them ``serial.watchdog_ms`` after the last feed (its watchdog);
- each cycle until the link is back publishes the reading held (counts and
  angles kept, speeds 0, 0 V applied) with ``FAULT_BACKEND`` and the fault's
  own bit (``FAULT_BOARD_RESET`` / ``FAULT_LINK_LOST``): the controller holds
  (``BACKEND_FAULT``) and, once the bits clear, restarts its law at the pose it
  then measures (its soft start), the gate's slew limit starting from 0 V.

`omni_polar_hw.reconnect.Reconnector` says when to try (at once, then with a
doubling backoff): reopen the port by its path (a replug comes back under the
same name), configure the board again, read its counters, write 0 V (the first
write after the fault), rebase the decoder on the new counts (no jump: the
pose holds), log ``<wall time> recovered <fault> <outage [s]>``, take commands
again. Not mended within ``serial.reconnect_give_up_s``: a latched BACKEND fault,
as without reconnect (``exit_on_error``).
"""

import time

from omni_polar_control.nodes.conversions import WheelSample
from omni_polar_control.nodes.conversions_fields import ns_to_fields, stamp_to_seconds
from omni_polar_hw import hw_messages
from omni_polar_hw.backends.base import BackendError, BoardFault, RecoverableError
from omni_polar_hw.reconnect import LinkState, Reconnector
from omni_polar_hw.safety import Fault

#: The wheel state's fault bits while a fault is being mended.
FAULT_BITS = {BoardFault.RESET: Fault.BACKEND | Fault.BOARD_RESET,
              BoardFault.LINK_LOST: Fault.BACKEND | Fault.LINK_LOST}
#: The `CycleStats` count of each fault taken on.
_COUNT = {BoardFault.RESET: "board_resets", BoardFault.LINK_LOST: "links_lost"}


class BoardRecovery:
    """Reconnecting a lost board without leaving the active state (module docstring)."""

    _reconnect = None  # Reconnector with serial.reconnect, else None

    def configure_recovery(self):
        """Make the reconnect state machine if the configuration asks for it (configure)."""
        rc = self.cfg.reconnect
        self._reconnect = Reconnector(rc) if rc.enabled else None

    def board_fault(self, error):
        """Take a `BackendError`; return True if a reconnect takes it on (else: latch it).

        The fault is named in the write log at once; the caller runs a
        `recovery_cycle` in the same cycle (the flagged wheel state, a first attempt).
        """
        r = self._reconnect
        if r is None or not isinstance(error, RecoverableError) or self.gate is None:
            return False
        if r.state is not LinkState.CONNECTED:
            return True
        r.lost(error.fault, time.monotonic())
        self.gate.suspend(FAULT_BITS[error.fault])
        self._last_cmd = self.cfg.stage.zero()  # the board's reset or watchdog zeroes them
        counts = self._stats.counts
        counts[_COUNT[error.fault]] = counts.get(_COUNT[error.fault], 0) + 1
        self._fault_text = f"{error.fault.value}: {error}; reconnecting"
        self._log_event(f"fault {error.fault.value}")
        self.get_logger().error(f"board fault: {self._fault_text} (0 V, commands ignored)")
        return True

    def recovery_cycle(self):
        """One cycle while the link is down: an attempt if due, the held, flagged reading."""
        r = self._reconnect
        stamp_ns = self._clock_now.ns() + self._stamp_offset_ns
        now = time.monotonic()
        fault = r.fault
        if r.due(now) and not self._attempt() and r.state is LinkState.GAVE_UP:
            self._fault(Fault.BACKEND, f"{fault.value}: not mended within "
                        f"{r.config.give_up_s} s ({r.attempts} attempts)")
            return
        _, extra = self._stats.tick(now, self._period)
        cycle = self._stats.counts["cycles"] + 1
        self._stats.counts["cycles"] = cycle
        stamp, reading, faults = ns_to_fields(stamp_ns), self.decoder.held(), FAULT_BITS[fault]
        faults |= extra
        if self.state_sinks:
            sample = WheelSample(stamp_to_seconds(stamp), reading.angle, reading.velocity,
                                 int(faults), cycle, stamp)
            for sink in self.state_sinks:
                sink(sample)
        self._publish_state(hw_messages.fill_wheel_state(
            self._WheelState(), stamp, self._frame, cycle, reading, self._last_cmd, faults,
            self._writes.tracker))

    def _attempt(self):
        """Reopen, read, write 0 V, rebase; return True on success."""
        r = self._reconnect
        fault = r.fault
        try:
            self.backend.reopen()
            raw = self.backend.read_counts()
            self._write(self.cfg.stage.zero())  # the first write after the fault: 0 V
        except BackendError as e:
            r.failed(time.monotonic())
            self.get_logger().warn(f"reconnect attempt {r.attempts} failed: {e}; next in "
                                   f"{r.wait_s():.2f} s", throttle_duration_sec=1.0)
            return False
        self.decoder.rebase(raw)
        outage = r.succeeded(time.monotonic())
        self.gate.resume()
        self._writes.restart()
        self._fault_text = ""
        counts = self._stats.counts
        counts["recoveries"] = counts.get("recoveries", 0) + 1
        self._log_event(f"recovered {fault.value} {outage:.6f}")
        self.get_logger().warn(f"recovered from {fault.value} after {outage:.3f} s: board "
                               "configured again, counters rebased; 0 V until a new command")
        return True

    def _log_event(self, text):
        """Append ``<wall time> text`` to the write log (if any)."""
        if self._log is not None:
            self._log.write(f"{time.time():.6f} {text}\n")
