"""The hardware node: a lifecycle node owning counters and motor outputs.

configure opens the backend (and writes 0 V), activate starts the fixed-rate
loop, deactivate / cleanup / shutdown / error write 0 V. The loop is the
robot's sample clock: each cycle reads the counters and publishes them as
``wheel_states`` (sensor-data QoS, numbered by ``cycle``, stamped with the
read time); `omni_polar_hw.safety.CommandGate` decides what reaches the DAC.

``sync`` (`omni_polar_hw.sample_sync`): ``sample_triggered`` (default) writes
a command when it arrives if it answers the newest reading or the one before
it (``WheelVoltages.reading_cycle``); the cycle itself writes only a stop (0 V:
timeout, refused command, e-stop, fault), otherwise the DAC holds the last
voltage, also through a missed sample (no answer within 1.5 periods,
counted). ``free_running`` writes the latest command at each cycle, as before.
Each ``wheel_states`` carries the read→write latency of the last answer
written and the missed / stale counts; ``/diagnostics`` their summary.
The real-time options (`omni_polar_control.nodes.realtime`) are applied at
the first configure; a refusal fails the configure with the reason.
A latched fault (backend error,
frozen counters, an exception in the loop) writes 0 V and takes the node
through the lifecycle error transition to unconfigured; before the loop stops
(on any deactivation) one last ``wheel_states`` goes out with the fault bits
and ``FAULT_INACTIVE``, so upstream sees the reason, not silence; with
``exit_on_error`` the process then exits with code 1. SIGINT / SIGTERM end
the spin and the last write is 0 V; the exit code is then 0.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.sampling import SyncMode
from omni_polar_control.nodes import realtime, wire
from omni_polar_control.nodes.conversions import (
    Answer,
    NodeClock,
    WheelSample,
    ns_to_fields,
    ns_to_stamp,
    stamp_to_seconds,
    wheel_sample_from_msg,
)
from omni_polar_control.nodes.ros_params import check_update, declare_selected
from omni_polar_control.nodes.ros_shutdown import (
    freeze_startup_objects,
    init,
    make_executor,
    try_shutdown,
)
from omni_polar_hw import hw_messages
from omni_polar_hw.backends.base import Backend, BackendError
from omni_polar_hw.encoders import EncoderDecoder, EncoderFault
from omni_polar_hw.hw_services import EstopAndDiagnostics
from omni_polar_hw.node_config import (
    PARAMETERS,
    SELECTORS,
    BackendKind,
    build,
    make_backend,
    refuse,
)
from omni_polar_hw.safety import CommandGate, Fault
from omni_polar_hw.sample_sync import AnswerTracker, SampledWrites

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

OK = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class HardwareNode(EstopAndDiagnostics, LifecycleNode):
    """See the module docstring. Parameters: `omni_polar_hw.node_config.PARAMETERS`."""

    def __init__(self, **kwargs):
        super().__init__("hardware_node", **kwargs)
        from nav_msgs.msg import Odometry

        from omni_polar_msgs.msg import WheelState, WheelVoltages

        # The rows its backend and plant read; a value given for another is refused.
        _, self.rows = declare_selected(self, PARAMETERS, SELECTORS, refuse)
        # Run-time changes (applied at the next configure) are refused with a reason
        # naming the parameter when they are NaN, out of range or of the wrong type.
        self.add_on_set_parameters_callback(lambda ps: check_update(PARAMETERS, ps))
        self.auto_activate = bool(self.get_parameter("auto_activate").value)
        self.exit_code = None
        self.cfg = None
        self.backend = None
        self._latch = self._apply = None  # the backend's latch_ and apply_fraction (configure)
        self.gate = None
        self.decoder = None
        self._timer = None
        self._idle_timers = []     # the backend's idle call, phased between reads
        self._estopped = False
        self._log = None
        self._stats = hw_messages.CycleStats()
        self._clock_now = NodeClock(self)  # the stamps' clock (ROS time if use_sim_time)
        self._fault_text = ""
        self._writes = None        # sample_sync.SampledWrites: what to write, when
        self._last_cmd = None      # the DacCommand last written
        self._last_state = None    # the WheelState last published (for the last word)
        self._realtime_done = False
        # Direct calls in one process, each called with every conv.WheelSample before the
        # topic is published (bringup --single-process: the whole path; bringup's hardware
        # process: the odometry, whose pose carries the sample to the controller).
        self.state_sinks = []
        # With defer_monitoring, what is only for monitoring (sim/true_pose, wheel_states
        # when sample-triggered, and whatever the sinks hand to `later`) waits until this
        # cycle's answer is written or the next cycle begins: meanwhile the cores are the
        # controller's (two cores).
        self.defer_monitoring = False
        self._later = []
        self._WheelState = WheelState
        self._WheelVoltages = WheelVoltages
        self._Odometry = Odometry
        self.pub_state = self.create_publisher(WheelState, "wheel_states", qos_profile_sensor_data)
        self.pub_pose = None
        # Best-effort on the sample path (publishers stay reliable, so echo and bags match):
        # a late retransmission would answer an old reading anyway, and the reliable
        # protocol's acknowledgements are traffic on the path (docs/architecture.md).
        # Raw: the command's bytes are read by hand (`omni_polar_control.nodes.wire`).
        self.sub_cmd = self.create_subscription(WheelVoltages, "wheel_voltage_cmd",
                                                self.on_command, qos_profile_sensor_data,
                                                raw=True)
        self.create_estop_and_diagnostics()

    # -- lifecycle -------------------------------------------------------------
    def on_configure(self, state):
        """Build the configuration, open the backend, write 0 V."""
        values = {p.name: self.get_parameter(p.name).value for p in self.rows}
        try:
            self.cfg = build(values)
        except OmniPolarError as e:
            self.get_logger().error(f"bad parameters: {e}")
            return FAILURE
        if not self._realtime_done:
            try:
                done = realtime.apply(self.cfg.realtime)
            except OmniPolarError as e:
                self.get_logger().error(f"real-time options: {e}")
                return FAILURE
            self._realtime_done = True
            if done:
                self.get_logger().info(f"real-time: {', '.join(done)}")
        self._frame = self.get_parameter("frame_id").value
        self._odom_frame = self.get_parameter("odom_frame").value  # of sim/true_pose
        self._check_stamp = bool(self.get_parameter("check_command_stamp").value)
        self._stamp_offset_ns = int(round(self.get_parameter("stamp_offset_s").value * 1e9))
        self._offset_warned = False
        self._period = 1.0 / self.cfg.rate_hz
        self.backend = make_backend(self.cfg)
        self._latch = float(self.backend.latch_fraction)
        self._apply = float(self.backend.apply_fraction)
        try:
            self.backend.open()
        except BackendError as e:
            self.get_logger().error(f"cannot open the {self.cfg.backend.value} backend: {e}")
            self.backend = None
            return FAILURE
        self.gate = CommandGate(self.cfg.safety, self.cfg.stage)
        self._writes = SampledWrites(self.gate, AnswerTracker(self.cfg.sync, self._period),
                                     self._period)
        if self._estopped:
            self.gate.estop()
        self.decoder = EncoderDecoder(self.cfg.encoder)
        path = self.get_parameter("write_log_path").value
        self._log = open(path, "a", buffering=1) if path else None  # noqa: SIM115
        if self.cfg.backend is BackendKind.SIM and self.pub_pose is None:
            self.pub_pose = self.create_publisher(self._Odometry, "sim/true_pose", 10)
        self._fault_text = ""
        return OK if self._write_zero() else FAILURE

    def on_activate(self, state):
        """Take the current counts as zero and start the loop."""
        try:
            self.decoder.reset(self.backend.read_counts())
        except BackendError as e:
            self.get_logger().error(f"backend failed at activation: {e}")
            return FAILURE
        self._stats.restart()
        self._writes.restart()
        self.gate.set_active(True)
        if type(self.backend).idle is not Backend.idle and self._period <= MAX_IDLE_PERIOD_S:
            # A timer fires at its creation + k periods, on schedule whatever its callbacks'
            # delays: the idle timer first, the loop's (1 - IDLE_PHASE) of a period later.
            idle_timer = self.create_timer(self._period, self._idle)
            start = time.monotonic()
            time.sleep((1.0 - IDLE_PHASE) * self._period)
            self._timer = self.create_timer(self._period, self._cycle)
            self._idle_timers = [idle_timer]
            phase = 1.0 - (time.monotonic() - start) / self._period
            if abs(phase - IDLE_PHASE) > 0.1:  # the sleep overslept (a stall): it still works
                self.get_logger().info(f"idle call at {phase:.2f} of a period after the reads")
        else:
            self._timer = self.create_timer(self._period, self._cycle)
        self.get_logger().info(
            f"active: {self.cfg.backend.value} backend at {self.cfg.rate_hz} Hz, "
            f"{self.cfg.sync.value}")
        return OK

    def on_deactivate(self, state):
        """Stop the loop and write 0 V; ERROR if a fault brought us here."""
        self._publish_last()
        self._stop_loop()
        ok = self._write_zero()
        return ERROR if (self.gate and self.gate.latched) or not ok else OK

    def on_cleanup(self, state):
        """Write 0 V and close the backend."""
        self._release()
        return OK

    def on_shutdown(self, state):
        """Write 0 V and close the backend."""
        self._stop_loop()
        self._release()
        return OK

    def on_error(self, state):
        """Write 0 V (if the device still listens), close it, go to unconfigured."""
        self._stop_loop()
        self._release()
        if self.get_parameter("exit_on_error").value:
            self.exit_code = 1
        return OK

    # -- helpers ---------------------------------------------------------------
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
        """Write 0 V; return False (and log) if the backend refuses."""
        if self.backend is None or self.cfg is None:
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

    # -- the loop ----------------------------------------------------------------
    def _cycle(self):
        if self.gate is None or not self.gate.active:
            return
        try:
            self._cycle_inner()
        except BackendError as e:
            self._stats.counts["backend_errors"] += 1
            self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors
            self._fault(Fault.BACKEND, f"exception in the loop: {e!r}")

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
        if self.pub_pose is not None:
            pose = self.backend.true_pose()
            if pose is not None:  # pose and twist of the read instant, published maybe later
                vel = getattr(self.backend, "body_velocity", None)
                vel = None if vel is None else tuple(float(v) for v in vel)
                self.later(lambda: self.pub_pose.publish(hw_messages.fill_true_pose(
                    self._Odometry(), stamp, pose, vel, self._odom_frame, self._frame)))

    def _publish_state(self, msg):
        self._last_state = msg
        self.pub_state.publish(msg)

    def _idle(self):
        """Let the backend work off the sample's path (the sim: its plant to the next read)."""
        if self.gate is None or not self.gate.active:
            return
        try:
            self.backend.idle(self._next_read())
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
            self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors
            self._fault(Fault.BACKEND, f"exception writing a command: {e!r}")


def main(args=None, companions=None):
    """Run the node; return the process exit code (0, or 1 after a fault).

    Parameters
    ----------
    args : list of str, optional
        The process's arguments (rclpy's ``--ros-args`` among them).
    companions : callable, optional
        Called with the hardware node once it exists; returns more nodes to
        spin in this process's executor (bringup's hardware process hosts the
        odometry this way). They are destroyed before the hardware node, after
        its last write (0 V). A failure to make them is a failure of this
        process: 0 V, exit code 1.
    """
    stop = init(args)
    node = None
    others = []
    code = 0
    try:
        node = HardwareNode()
        if companions is not None:
            others = list(companions(node))
        if node.auto_activate:
            if node.trigger_configure() != OK or node.trigger_activate() != OK:
                node.exit_code = 1  # standalone and not running: say so
        executor = make_executor(node.get_parameter("executor").value)
        for n in (node, *others):
            executor.add_node(n)
        freeze_startup_objects()
        while not stop and rclpy.ok() and node.exit_code is None:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as e:
        print(f"hardware_node: {e!r}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.stop_outputs()  # the last write is 0 V, whatever happened
            code = code or (node.exit_code or 0)
            for other in others:
                other.destroy_node()
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
