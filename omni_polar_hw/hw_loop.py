"""The hardware node's loop: read, decide the write, publish; commands as they arrive.

A mixin of `omni_polar_hw.hardware_node.HardwareNode` (as `hw_services` is), kept
apart so the node file reads as its lifecycle. `SampleLoop._cycle` is the timer's
callback, one sample of the robot's clock: read the counters (stamped at their
latch), decode them, let `omni_polar_hw.sample_sync.SampledWrites` say what the
cycle writes (sample-triggered: only a stop), hand the sample to the direct sinks
and publish it, then the monitoring (kept back with ``defer_monitoring`` until
the answer is written). `SampleLoop.on_command` / `on_answer` take a command and
write it at once if it answers a recent reading. `SampleLoop._idle` is the
backend's work between reads. Any error on these paths latches a fault: 0 V,
but a board fault a reconnect mends (`omni_polar_hw.hw_recovery`).
Every k-th cycle hands ``joint_states`` to `later` too (`hw_services`).
"""

import time

from omni_polar_control.core.sampling import SyncMode
from omni_polar_control.nodes import wire
from omni_polar_control.nodes.conversions import Answer, WheelSample
from omni_polar_control.nodes.conversions_fields import ns_to_fields, stamp_to_seconds
from omni_polar_control.sim.mocap import MocapFeed
from omni_polar_hw import hw_messages
from omni_polar_hw.backends.base import BackendError
from omni_polar_hw.encoders import EncoderFault
from omni_polar_hw.safety import Fault

#: Where between two reads the backend's `Backend.idle` runs, as a fraction of the
#: period after the read: after the answer has normally been written (a fifth to a
#: half of a period in), early enough that the idle work (the sim: about 20-40 us per
#: ms of plant, 0.2-0.4 ms at 100 Hz) is done before the next read. The sim then takes
#: its plant on to the next read's instant (`_next_read`) once the answer is written;
#: while it is not, only to now, and the read integrates the rest (0.8 ms at 100 Hz,
#: one substep of its plant's 1 ms; at 0.85 it was 1.5 ms: two).
IDLE_PHASE = 0.92
#: Above this period the loop is not about latency, and activation would wait too long
#: to phase the idle call (1 - IDLE_PHASE of a period).
MAX_IDLE_PERIOD_S = 0.05


class SampleLoop:
    """The sample loop, the idle call and the command inputs of the hardware node."""

    def _cycle(self):
        if self.gate is None or not self.gate.active:
            return
        # While a board fault is being mended (`hw_recovery`), the cycle is its.
        step = self.recovery_cycle if self.gate.suspended else self._cycle_inner
        if self._guarded(step):
            # A board fault a reconnect takes on: named in this cycle's wheel state,
            # and a first attempt at once (a reset board is configured again now).
            self._guarded(self.recovery_cycle)

    def _guarded(self, step):
        """Run ``step``; latch a fault on an error; True if a reconnect took it on instead."""
        try:
            step()
        except BackendError as e:
            self._stats.counts["backend_errors"] += 1
            if self.board_fault(e):
                return True
            self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors
            self._fault(Fault.BACKEND, f"exception in the loop: {e!r}")
        return False

    def _cycle_inner(self):
        self.run_later()  # no answer came: the last cycle's monitoring goes out now
        # The reading is stamped when the counters latch (`Backend.latch_fraction` of the
        # read in: its start for the sim, which steps its plant to that instant and then
        # computes). Stamped after the read, a preemption inside it on a loaded machine
        # made the stamp ms late for the pose: the law carried its reference past the
        # robot (0.26 mm spikes in a 0.04 mm RMS).
        # Both clocks are read last before the read, so the stamp is the latch's instant
        # and not the bookkeeping's before it.
        stamp_ns = self._clock_now.ns() + self._stamp_offset_ns
        now = t_read = time.monotonic()
        raw = self.backend.read_counts()
        if self._latch:
            lag = (time.monotonic() - now) * self._latch
            t_read += lag
            stamp_ns += int(lag * 1e9)
        dt, extra = self._stats.tick(now, self._period)
        stamp = ns_to_fields(stamp_ns)  # a Time is built with the message (after the write)
        reading = self.decoder.update(raw, dt)
        if reading.faults and reading.faults & EncoderFault.JUMP:  # flag ops cost ~1 us each
            self._stats.counts["jumps"] += 1
            extra |= Fault.COUNTER_JUMP
        frozen = self.gate.check_frozen(reading.delta)
        cycle = self._stats.counts["cycles"] + 1
        # Sample-triggered, the cycle writes only a stop; an answer is written on arrival.
        out = self._writes.on_cycle(now, dt, cycle, t_read)
        if out.command is not None:
            self._write(out.command)
        self._stats.counts["cycles"] = cycle
        faults = out.faults | extra if extra else out.faults
        held = self._last_cmd  # what the DAC held over the reading, whenever the message is built

        def message():
            return hw_messages.fill_wheel_state(
                self._WheelState(), stamp, self._frame, cycle, reading, held, faults,
                self._writes.tracker)

        if True in frozen:
            self._publish_state(message())
            wheels = [i + 1 for i in range(3) if frozen[i]]
            self._fault(Fault.COUNTER_FROZEN, f"counter frozen on wheel(s) {wheels}")
            return
        # The sample goes on first (direct calls in one process, its message after; else
        # the topic); what is only for monitoring follows.
        if self.state_sinks:
            sample = WheelSample(stamp_to_seconds(stamp), reading.angle, reading.velocity,
                                 int(faults), cycle, stamp)
            for sink in self.state_sinks:
                sink(sample)
        if self.defer_monitoring and self.cfg.sync is SyncMode.SAMPLE_TRIGGERED:
            # The pose carries the wheel state to the controller, so this message is
            # monitoring too: it waits for the answer like the rest, and no reader of it
            # (the controller's process among them) is woken while the law runs.
            self.later(lambda: self._publish_state(message()), first=True)
        else:
            self._publish_state(message())
        if self.joint_states_due(cycle):
            self.later(lambda: self.publish_joint_states(stamp, reading, held))
        if self.pub_pose is not None:
            pose = self.backend.true_pose()
            if pose is not None:  # pose and twist of the read instant, published maybe later
                vel = getattr(self.backend, "body_velocity", None)
                vel = None if vel is None else tuple(float(v) for v in vel)
                self.later(lambda: self.pub_pose.publish(hw_messages.fill_true_pose(
                    self._Odometry(), stamp, pose, vel, self._odom_frame, self._frame)))
                if self._mocap is not None:  # its captures of the truth, when due
                    self._mocap.add_truth(stamp_ns * 1e-9, pose)
                    self.later(lambda: self._publish_mocap(stamp_ns * 1e-9))

    def _configure_mocap(self):
        """Start the emulated motion capture if the configuration has it (sim backend)."""
        self._mocap = None
        if not self.cfg.mocap_enabled:
            return
        self._mocap = MocapFeed(self.cfg.mocap)
        if self._pub_mocap is None:
            self._pub_mocap = self.create_publisher(self._PoseStamped, "mocap/pose", 10)

    def _publish_mocap(self, now_s):
        """Publish the emulated captures due by ``now_s`` [s], oldest first."""
        for stamp_s, position, quaternion in self._mocap.due(now_s):
            self._pub_mocap.publish(hw_messages.fill_mocap_pose(
                self._PoseStamped(), round(stamp_s * 1e9), self.cfg.mocap_frame, position,
                quaternion))

    def _publish_state(self, msg):
        self._last_state = msg
        self.pub_state.publish(msg)

    def _idle(self):
        """Let the backend work off the sample's path (the sim: its plant to the next read)."""
        if self.gate is None or not self.gate.active:
            return
        try:
            self.backend.idle(self._next_read())
            if self._mocap is not None:  # off the sample's path: captures due meanwhile
                self._publish_mocap(self._clock_now.ns() * 1e-9 + self._stamp_offset_ns * 1e-9)
        except BackendError as e:
            self._stats.counts["backend_errors"] += 1
            self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors, as in the loop
            self._fault(Fault.BACKEND, f"exception in the idle call: {e!r}")

    def _next_read(self):
        """Return the next read's monotonic instant [s] if only a stop can come before it.

        Else None. Given it, the sim takes its plant there (`SimBackend.idle`), so the
        read has no integration left on the sample's path.
        """
        if self._timer is None or not self._writes.quiet():
            return None
        ns = self._timer.time_until_next_call()
        return time.monotonic() + ns * 1e-9 if ns is not None and ns > 0 else None

    def later(self, fn, first=False):
        """Run ``fn`` (monitoring work) now, or with ``defer_monitoring`` after the answer.

        ``first``: before what this cycle kept back so far (the wheel state, before the
        odometry's messages made from it).
        """
        if self.defer_monitoring:
            self._later.insert(0 if first else len(self._later), fn)
        else:
            fn()

    def run_later(self):
        """Run the monitoring work `later` kept back, oldest first."""
        while self._later:
            self._later.pop(0)()

    # -- inputs ------------------------------------------------------------------
    def on_command(self, data):
        """Take a ``WheelVoltages`` (bytes or message); sample-triggered, write it in time.

        Written now if it answers a recent reading. Bytes that do not deserialize
        are refused (0 V), as an invalid command is.
        """
        if self._writes is None:
            return
        answer = wire.answer_of(data, self._WheelVoltages)
        if answer is None:
            self.get_logger().warn("refused a wheel_voltage_cmd that does not deserialize",
                                   throttle_duration_sec=1.0)
            answer = Answer((), 0, None)  # no voltages: the gate refuses it
        self.on_answer(answer)

    def on_answer(self, answer):
        """Take a `omni_polar_control.nodes.conversions.Answer` (`on_command`'s, or direct)."""
        if self._writes is None:
            return
        age = None
        if self._check_stamp and answer.stamp_s is not None:
            # Arrival minus stamp: not an age (the stamp is the controller's clock, maybe
            # another host's); the gate ages commands from arrival and refuses only a gap
            # beyond stamp_tolerance_s. A gap beyond the timeout is a clock offset: say so once.
            age = self._clock_now.seconds() - answer.stamp_s
            if abs(age) > self.cfg.safety.command_timeout_s and not self._offset_warned:
                self._offset_warned = True
                self.get_logger().warn(
                    f"commands arrive {age:+.3f} s from their stamps (clock offset to the "
                    f"controller's host?): ages count from arrival; beyond "
                    f"{self.cfg.safety.stamp_tolerance_s} s they are not taken "
                    "(/diagnostics: command_stamp_gap_s)")
        cmd = self._writes.on_command(answer.voltage, answer.reading_cycle,
                                      time.monotonic(), age)
        try:
            if cmd is not None:
                self._write(cmd)
            self.run_later()  # the answer is out (or was not taken): monitoring may go
        except BackendError as e:
            self._stats.counts["backend_errors"] += 1
            if not self.board_fault(e):  # taken on: the next cycle names it and mends it
                self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors
            self._fault(Fault.BACKEND, f"exception writing a command: {e!r}")
