"""The hardware node's writes: each write logged, 0 V, release, the fault's way out.

A mixin of `omni_polar_hw.hardware_node.HardwareNode` (as `hw_services` is), kept
apart so the node file reads as its lifecycle. Every write goes through
`OutputWrites._write`: it notes when the outputs took it (`Backend.apply_fraction`
of the call in) for the sample clock's latencies, and appends a line to the
write log (``write_log_path``: wall time, DAC codes, volts), the record the
safety tests judge deadlines on. `OutputWrites._write_zero` never raises: it is
the last line of defence.
"""

import time

from omni_polar_control.nodes.conversions import wheel_sample_from_msg
from omni_polar_control.nodes.conversions_fields import ns_to_stamp
from omni_polar_hw.safety import Fault


class OutputWrites:
    """Writing the outputs, stopping the loop and latching a fault (hardware node)."""

    def _stop_loop(self):
        if self.gate is not None:
            self.gate.set_active(False)
        for timer in [self._timer, *self._idle_timers]:
            if timer is not None:
                timer.cancel()
                self.destroy_timer(timer)
        self._timer, self._idle_timers = None, []

    def _publish_last(self):
        """Publish one last wheel state: the latched faults, e-stop and ``FAULT_INACTIVE``."""
        self.run_later()  # a wheel state kept back goes first: the last one follows it
        msg = self._last_state
        if msg is None or self.gate is None or not self.gate.active:
            return
        self._last_state = None
        faults = Fault.INACTIVE | self.gate.latched
        if self.gate.estopped:
            faults |= Fault.ESTOP
        # A new reading (same counts, now, 0 V), so a controller steps on it at once.
        msg.header.stamp = ns_to_stamp(self._clock_now.ns() + self._stamp_offset_ns)
        msg.cycle = msg.cycle + 1
        msg.applied_voltage = [0.0, 0.0, 0.0]
        msg.faults = int(msg.faults) | int(faults)
        msg.answered_cycle, msg.answer_latency = 0, float("nan")
        try:
            sample = wheel_sample_from_msg(msg)
            for sink in self.state_sinks:
                sink(sample)
            self.pub_state.publish(msg)
            self.run_later()
        except Exception as e:  # never in the way of the 0 V that follows
            self.get_logger().error(f"could not publish the last wheel state: {e!r}")

    def _write(self, cmd):
        start = time.monotonic()
        self.backend.write_outputs(cmd)
        end = time.monotonic()
        # When the outputs took it: `Backend.apply_fraction` of the call in.
        applied = start + (end - start) * self._apply
        self._last_cmd = cmd
        if self._writes is not None:
            self._writes.written(applied)
        if self._log is not None:
            self._log.write(f"{time.time() - (end - applied):.6f} "
                            f"{' '.join(map(str, cmd.codes))} "
                            f"{' '.join(f'{v:.6f}' for v in cmd.volts)}\n")

    def _write_zero(self):
        """Write 0 V; return False (and log) if the backend refuses.

        While a board fault is being mended (`omni_polar_hw.hw_recovery`) nothing is
        written: the board is gone or unconfigured, and holds 0 V by itself.
        """
        if self.backend is None or self.cfg is None:
            return True
        if self.gate is not None and self.gate.suspended:
            return True
        try:
            self._write(self.cfg.stage.zero())
            return True
        except Exception as e:  # the last line of defence: never raise from here
            self.get_logger().error(f"could not write 0 V: {e}")
            return False

    def _release(self):
        self._write_zero()
        if self.backend is not None:
            try:
                self.backend.close()
            except Exception as e:
                self.get_logger().error(f"closing the backend: {e}")
            self.backend = None
        if self._log is not None:
            self._log.close()
            self._log = None

    def stop_outputs(self):
        """Write 0 V and release the device (called on the way out of main)."""
        self._stop_loop()
        self._release()

    def _fault(self, fault, text):
        self._fault_text = text
        self.get_logger().error(f"fault: {text}: 0 V, error state")
        if self.gate is not None:
            self.gate.latch_fault(fault)
        self._write_zero()
        self.trigger_deactivate()  # on_deactivate returns ERROR -> on_error
