"""controller_node: runs one of the core's controllers, once per hardware sample.

Inputs: ``polar_pose`` (z, and the ω and fault bits of the wheel state it
came from; best effort, the newest only), ``wheel_states`` (ω and the fault
bits again, for a pose that does not carry them; sensor-data QoS) and
``reference``. Outputs: ``wheel_voltage_cmd`` and ``controller_state``.

Timing (``sync``, `omni_polar_control.core.sampling`): ``sample_triggered``
(default) steps the law on each pose, with the wheel state of the same hardware
cycle: the one the pose carries (``has_wheel_state``: the odometry sets it, so
one message crosses DDS on the sample path), else the ``wheel_states`` one
paired with it (`SamplePairer`); each reading once (`SampleClock`: a
duplicate or older one is ignored), with ``dt`` from the stamps; the command
names the reading it answers (``reading_stamp``, ``reading_cycle``), so the
hardware writes it at once. The law thus runs at the hardware's rate;
``rate_hz`` is then a check (a warning when the stamps show another rate), and
an overrun is a skipped reading or a compute longer than the period. A
watchdog timer (every ``input_timeout_s`` / 4) publishes 0 V (HOLD_ZERO,
answering no reading) while no sample came for ``input_timeout_s``; a
refused pose or wheel state gives 0 V at once. ``free_running`` is the older
scheme kept for comparison: a timer at ``rate_hz`` steps on the latest inputs.
``bringup --single-process`` feeds the node by direct calls
(``on_wheel_sample``, ``on_pose_sample``: `conversions.WheelSample`,
`PoseSample`) and takes its commands the same way (``command_sinks``, a
`conversions.Answer` before the message is built).

Safety rule: if any input is missing, older than ``input_timeout_s``
(judged by its arrival on this node's clock: the stamp is the sender's clock,
maybe another host's), stamped further than ``stamp_tolerance_s`` from its
arrival (a clock that far off, or an old message), or was refused
(NaN, inf, wrong frame, r < 0), the command is 0 V and the status
HOLD_ZERO, never a stale law step. When inputs come back the controller is
reset: its soft start blends from the pose it then measures. The same
happens when the reference restarts (``reference_time`` goes backwards) or
switches (its ``name`` changes).

The controller follows the hardware's state: while ``wheel_states`` says the
drives are not driven (``FAULT_ESTOP``, ``FAULT_COMMAND_TIMEOUT``,
``FAULT_BACKEND`` / ``FAULT_COUNTER_FROZEN``, ``FAULT_INACTIVE``), or an
input is stale, it holds 0 V without stepping the law (HOLD_ZERO, the reason
in ``hold_reason``: `omni_polar_control.core.types.HoldReason`; LINK_LOST
when the hardware's samples stopped coming). Entering a hold freezes the
law's adaptation and integrators (``freeze``); leaving it resets the law to
the pose it then measures (soft start from where the robot is) and resumes
them. The trajectory node pauses its reference meanwhile. An adaptive law keeps its estimates over
these resets (the drive did not change); they start from the parameters
only when the node starts.

The reference is carried from its stamp to the pose's stamp (the instant
the counters were read) with its own derivatives (z_d + ż_d Δ + z̈_d Δ²/2):
the law compares the pose with the reference at the same instant, as in
the offline simulator, whatever the phases of the three nodes. (Carried to
the cycle's time instead, the law drove z(t_pose) to z_d(now) and the robot
led the reference by ż_d (now - t_pose): 2 mrad of φ on the demo ellipse.)

Gains may be changed while running (``ros2 param set``); each change is
validated twice (range table, then ``ControllerConfig.validate``) and
refused with the reason. The robot description (`robot.*`, shared by every
node: geometry, drives), controller kind, preset and rate are read-only;
``alpha_nominal`` and ``beta_nominal`` start at ``robot.drive.*``.
``controller: platform`` (`omni_polar_control.core.platform.law`) also has
the ``platform.*`` parameters (`omni_polar_control.core.params.platform_params`)
and takes its nominal body, wheels, drives and friction from ``robot.*``.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from omni_polar_control.core.controllers import make_controller
from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.identification import excitation
from omni_polar_control.core.params import robot_description
from omni_polar_control.core.reference.references import carry
from omni_polar_control.core.sampling import SampleClock, SamplePairer, SyncMode
from omni_polar_control.core.types import (
    HoldReason,
    LimitFlags,
    Measurement,
    ReferenceSample,
    fast_frozen,
)
from omni_polar_control.nodes import controller_params as cp
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import realtime, wire
from omni_polar_control.nodes.ros_params import check_update, declare_all, given_values
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_msgs.msg import (
    ControllerState,
    PolarPose,
    PolarReference,
    WheelState,
    WheelVoltages,
)


class ControllerNode(Node):
    """Fixed-rate controller (see module doc)."""

    def __init__(self, **kwargs):
        super().__init__("controller_node", **kwargs)
        self._clock_now = conv.NodeClock(self)  # the arrival times' clock
        # The law's rows only (controller_params): a value given for another's is refused.
        sel = declare_all(self, cp.FIXED[:1])
        cp.refuse(sel, given_values(self))
        fixed = {**sel, **declare_all(self, cp.fixed_rows(sel)[1:])}
        self.gains = cp.law_rows(fixed)
        self.table = cp.fixed_rows(sel) + self.gains
        self.values = {**fixed, **declare_all(self, self.gains)}
        built = cp.build(self.values)
        # excite: not a law of the paper, so not a ControllerKind (sim, tables iterate those).
        self.kind_name, self.kind, self.preset = built.law, built.kind, built.preset
        self.excite = self.kind is None
        self.sync = built.sync
        self.config = built.control
        if self.excite:
            self.controller = excitation.ExcitationController(
                built.excite, robot_description.geometry(fixed))
            # The injected part alone, answering the same reading: the fit's instrument.
            self.excite_pub = self.create_publisher(WheelVoltages, "excitation", 10)
        else:
            self.controller = make_controller(self.kind, self.config)
        self.add_on_set_parameters_callback(self.on_params)

        self.period = 1.0 / fixed["rate_hz"]
        self.frame = fixed["frame_id"]
        self.base_frame = fixed["base_frame"]
        self.pose = self.wheels = self.ref = None   # (stamp, payload)
        self._arrived = {"pose": None, "wheels": None, "ref": None}  # this node's clock [s]
        self._offset_warned = set()
        self._sample_arrival = None  # sample-triggered: arrival of the last reading stepped on
        self.refused = 0
        self.overruns = 0
        self.cycle = 0
        self.running = False
        self.hold = HoldReason.NONE
        self._wheel_faults = 0      # fault bits of the latest wheel state
        self._ref_key = None
        self._last_start = None
        self._pose_reading = None  # free-running: (stamp, cycle) of the latest pose
        self.clock = SampleClock(self.period)
        self.pairer = SamplePairer()
        self.command_sinks = []  # bringup --single-process: called with each conv.Answer
        self.cmd_pub = self.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
        self.state_pub = self.create_publisher(ControllerState, "controller_state", 10)
        # Best-effort, as wheel_states (the publisher stays reliable): a retransmitted pose
        # would be an old sample; see the hardware node's command subscription. One deep: a
        # node that fell behind (a stall, a starved core) steps on the newest pose next, not
        # on a queue of old ones whose commands the hardware would refuse as stale.
        newest = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        # Raw: the pose's bytes are read by hand (wire), not through a message object.
        self.sub_pose = self.create_subscription(PolarPose, "polar_pose", self.on_pose, newest,
                                                 raw=True)
        self.sub_wheels = self.create_subscription(WheelState, "wheel_states", self.on_wheels,
                                                   qos_profile_sensor_data)
        # The reference stays reliable and ten deep. Best-effort and one deep, a CI run saw
        # 24 V on resuming after a 3 s SIGSTOP of this process and commands for 1 s after
        # the trajectory node was killed; reliable, it was once in a dozen such stops under
        # two busy loops never taken again (0 V for good: safe, but the robot stays).
        self.create_subscription(PolarReference, "reference", self.on_reference, 10)
        if self.sync is SyncMode.SAMPLE_TRIGGERED:
            self.create_timer(fixed["input_timeout_s"] / 4.0, self.watchdog)
        else:
            self.create_timer(self.period, self.tick)

    # ------------------------------------------------------------ parameters
    def on_params(self, params):
        """Validate gain changes against the table and the core; apply or refuse."""
        result = check_update(self.table, params)
        if not result.successful:
            return result
        new = dict(self.values)
        for prm in params:
            v = prm.value
            new[prm.name] = list(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
        try:
            cfg = cp.build(new).control
        except OmniPolarError as exc:
            result.successful, result.reason = False, str(exc)
            return result
        self.values, self.config = new, cfg
        if not self.excite:
            self.controller.config = cfg
        return result

    # --------------------------------------------------------------- inputs
    def on_pose(self, data):
        """Keep a valid ``PolarPose`` (its bytes or the message; sample-triggered: step on it).

        0 V for a refused one (invalid, or bytes that do not deserialize).
        """
        self.on_pose_sample(wire.pose_sample_of(data, PolarPose))

    def on_pose_sample(self, sample):
        """`on_pose` of a `conv.PoseSample` (and the direct call in one process)."""
        if sample is None:  # bytes that did not deserialize: refused like an invalid pose
            self._keep("pose", None)
            return
        got = conv.pose_from_sample(sample, self.frame)
        if self.sync is SyncMode.FREE_RUNNING or got is None:
            self._pose_reading = (sample.stamp, sample.cycle)
            self._keep("pose", got)
            return
        wheels = conv.wheels_of_pose(sample)
        if wheels is not None:  # it carries its wheel state: no pairing, no wait for it
            self._wheel_faults = sample.wheel_faults
            self._on_sample((got, sample), wheels)
            return
        pair = self.pairer.add_pose(sample.cycle, (got, sample))
        if pair is not None:
            self._on_sample(*pair)

    def on_wheels(self, msg):
        """Keep valid wheel speeds (sample-triggered: pair them with their pose)."""
        self.on_wheel_sample(conv.wheel_sample_from_msg(msg))

    def on_wheel_sample(self, sample):
        """`on_wheels` of a `conv.WheelSample` (None: unusable; the direct call in one process)."""
        item = None if sample is None else (sample.t, sample.velocity)
        if sample is not None:
            self._wheel_faults = sample.faults
        if self.sync is SyncMode.FREE_RUNNING or item is None:
            self._keep("wheels", item)
            return
        pair = self.pairer.add_wheels(sample.cycle, item)
        if pair is not None:
            self._on_sample(*pair)

    def on_reference(self, msg):
        """Keep the latest valid reference."""
        got = conv.reference_from_msg(msg, self.frame)
        self._keep("ref", None if got is None else (got[0], (got[1], got[2])))

    def _keep(self, slot, got):
        if got is None:
            # A refused input also invalidates the previous one: 0 V, not stale data.
            self.refused += 1
            setattr(self, slot, None)
            self.get_logger().warn(f"refused an invalid {slot} message",
                                   throttle_duration_sec=1.0)
            if self.sync is SyncMode.SAMPLE_TRIGGERED and slot != "ref":
                self.pairer.reset()  # nothing paired with an older input
                self._control(self._now(), self.period)  # 0 V now, not at the watchdog
            return
        setattr(self, slot, got)
        self._arrived[slot] = self._now()
        self._check_offset(slot, got[0])

    def _check_offset(self, slot, stamp):
        """Warn once per input when its stamps sit far from its arrival (a clock offset)."""
        gap = self._arrived[slot] - stamp
        if abs(gap) > self.values["input_timeout_s"] and slot not in self._offset_warned:
            self._offset_warned.add(slot)
            refused = abs(gap) > self.values["stamp_tolerance_s"]
            self.get_logger().warn(
                f"the {slot} arrives {gap:+.3f} s from its stamps (clock offset between "
                f"hosts?): ages count from arrival; "
                + ("beyond stamp_tolerance_s: refused, 0 V" if refused else "still taken"))

    def _now(self):
        return self._clock_now.seconds()

    # ----------------------------------------------------------------- loop
    def _stale(self, now):
        timeout = self.values["input_timeout_s"]
        tolerance = self.values["stamp_tolerance_s"]
        names = []
        for slot in ("pose", "wheels") if self.excite else ("pose", "wheels", "ref"):
            item, arrived = getattr(self, slot), self._arrived[slot]
            if item is None or arrived is None or not (now - arrived <= timeout
                                                       and abs(arrived - item[0]) <= tolerance):
                names.append(slot)
        return names

    def _hold_reason(self, stale):
        """Return the `HoldReason` of this cycle (NONE: the law may drive)."""
        f = self._wheel_faults
        if f & WheelState.FAULT_ESTOP:
            return HoldReason.ESTOP
        if f & (WheelState.FAULT_BACKEND | WheelState.FAULT_COUNTER_FROZEN):
            return HoldReason.BACKEND_FAULT
        if f & WheelState.FAULT_INACTIVE:
            return HoldReason.INACTIVE
        if "pose" in stale or "wheels" in stale:
            # Samples came before and stopped: the hardware or the link to it is gone.
            return HoldReason.LINK_LOST if self.clock.last is not None \
                else HoldReason.INPUT_STALE
        if f & WheelState.FAULT_COMMAND_TIMEOUT:
            return HoldReason.COMMAND_TIMEOUT
        return HoldReason.INPUT_STALE if stale else HoldReason.NONE

    def _resume_law(self):
        if getattr(self.controller, "frozen", False):
            self.controller.resume()

    def _on_sample(self, pose, wheels):
        """Sample-triggered: one law step on a reading (each reading once)."""
        got, sample = pose
        step = self.clock.accept(sample.cycle, got[0])
        if step is None:
            return  # seen already, or older than one seen
        self.pose, self.wheels = got, wheels
        now = self._now()
        self._sample_arrival = self._arrived["pose"] = self._arrived["wheels"] = now
        self._control(now, step.dt, (sample.stamp, sample.cycle), step.skipped)
        # Only warnings: after the command is out (`_stale` judges the same gaps for it).
        self._check_offset("pose", got[0])
        self._check_offset("wheels", wheels[0])
        if step.cycle % 500 == 1 and abs(self.clock.rate_error()) > 0.2:  # rate_hz: a check
            self.get_logger().warn(
                f"rate_hz is {1.0 / self.period:.1f} Hz but the hardware's readings come at "
                f"{1.0 / self.clock.period:.1f} Hz: the law runs at theirs",
                throttle_duration_sec=10.0)

    def watchdog(self):
        """Sample-triggered: 0 V, HOLD_ZERO while no sample came for ``input_timeout_s``."""
        now = self._now()
        last = self._sample_arrival  # by arrival: the readings' stamps are the robot's clock
        if last is None or now - last > self.values["input_timeout_s"]:
            self._control(now, self.period)

    def tick(self):
        """Free-running: one control cycle on the latest inputs."""
        now = self._now()
        dt = self.period
        if self._last_start is not None:
            interval = now - self._last_start
            if interval > 1.5 * self.period:
                self.overruns += 1
            dt = min(max(interval, 0.0), 3 * self.period)
        self._last_start = now
        self._control(now, dt, self._pose_reading if self.pose is not None else None)

    def _control(self, now, dt, reading=None, skipped=0):
        """Check the inputs, step the law (or 0 V), publish command and state.

        ``reading`` is ``(stamp, cycle)`` of the wheel state the command answers
        (None: none); ``skipped`` readings before this one count as an overrun.
        """
        t_start = time.perf_counter()
        self.cycle += 1
        stale = self._stale(now)
        hold = self._hold_reason(stale)
        out = None
        if hold is not HoldReason.NONE:
            status = ControllerState.STATUS_HOLD_ZERO if self.running or self.cycle > 1 \
                else ControllerState.STATUS_IDLE
            if self.running:
                what = ", ".join(stale) if stale else "the drives are off"
                self.get_logger().warn(f"hold ({hold.name.lower()}: {what}): 0 V",
                                       throttle_duration_sec=1.0)
                freeze = getattr(self.controller, "freeze", None)
                if freeze is not None:
                    freeze()  # nothing learns from a response to volts nobody applies
            self.running = False
            voltage = (0.0, 0.0, 0.0)
        else:
            voltage = self._step(now, dt)
        stamp, cycle = reading if reading is not None else (None, 0)
        out_t = now + self.values["stamp_offset_s"]  # 0 but in tests of clock offsets
        self._command(voltage, cycle, stamp, out_t)
        if hold is HoldReason.NONE:
            # The law's work that the voltage did not need (ControllerBase.finish_step).
            out, status = self._finish()
            if status == ControllerState.STATUS_ERROR and any(voltage):
                # It failed after the voltage went out: 0 V after all, as a stop (cycle 0:
                # the hardware takes it whatever it wrote for this reading).
                self._command((0.0, 0.0, 0.0), 0, None, out_t)
        if self.excite and out is not None:
            self.excite_pub.publish(conv.wheel_voltages_msg(
                out_t, self.controller.injected, self.base_frame, reading_stamp=stamp,
                reading_cycle=cycle))
        compute = time.perf_counter() - t_start
        if skipped > 0 or compute > self.clock.period:
            self.overruns += 1
        self.hold = hold
        # Its bytes packed here (wire): the same message, a fraction of the CPU.
        self.state_pub.publish(wire.controller_state_bytes(
            out_t, self.kind_name, self.preset.name.lower(), status, out, compute,
            self.overruns, self.cycle, self.frame, hold_reason=hold, pose=self.pose,
            flags=int(LimitFlags.INPUT_STALE) if stale else None))

    def _command(self, voltage, cycle, stamp, out_t):
        """Hand the hardware a voltage answering reading ``cycle`` (0: none), then publish it.

        In one process the sinks write it at once and the message follows.
        """
        if self.command_sinks:
            answer = conv.Answer(tuple(voltage), cycle, out_t)
            for sink in self.command_sinks:
                sink(answer)
        # Its bytes packed here (wire): the message object would cost more than the law.
        self.cmd_pub.publish(wire.command_bytes(out_t, voltage, self.base_frame, stamp, cycle))

    def _step(self, now, dt):
        """Step the law up to its voltage (`_finish` gets the output); return the voltage."""
        if self.excite:
            self._excited = self._step_excite(now, dt)
            return self._excited[0].voltage
        ref_stamp, (raw, name) = self.ref
        # Restart detection on the published time base, not the extrapolated one.
        key = (name, raw.t)
        restarted = self._ref_key is None or name != self._ref_key[0] \
            or raw.t < self._ref_key[1] - 1e-6
        self._ref_key = key
        d = self.pose[0] - ref_stamp  # both fresh (checked), so |d| < 2 input_timeout_s
        z_d, z_d_dot = carry(raw.z_d, raw.z_d_dot, raw.z_d_ddot, d)
        # Without the dataclasses' __init__ (fast_frozen): about 3 us each on a cold path.
        sample = fast_frozen(ReferenceSample, t=raw.t + d, z_d=z_d, z_d_dot=z_d_dot,
                             z_d_ddot=raw.z_d_ddot, kind=raw.kind,
                             path_parameter=raw.path_parameter, feasible=raw.feasible)
        meas = fast_frozen(Measurement, t=now, z=self.pose[1], omega=self.wheels[1])
        if not self.running or restarted:
            self.controller.reset(meas, keep_estimates=True)
            self._resume_law()
            self.running = True
            # dt since the last reading stepped on spans the hold: one period, not that
            # (its filters and estimates would take the whole hold as one step: 24 V).
            dt = min(dt, self.period)
        return self.controller.step_voltage(meas, sample, dt)

    def _finish(self):
        """Return ``(ControlOutput, status)`` of the step `_step` began."""
        if self.excite:
            done, self._excited = self._excited, None
            return done
        out = self.controller.finish_step()
        status = ControllerState.STATUS_RUNNING
        if self.controller.last_fault:
            status = ControllerState.STATUS_ERROR
            self.get_logger().error(f"law fault: {self.controller.last_fault}: 0 V",
                                    throttle_duration_sec=1.0)
        return out, status

    def _step_excite(self, now, dt):
        """Step the excitation: no reference; after a hold it goes on from the same start."""
        meas = Measurement(now, self.pose[1], self.wheels[1])
        if not self.running:
            self.controller.reset(meas, keep_estimates=True)
            self._resume_law()
            self.running = True
            dt = min(dt, self.period)
        out = self.controller.step(meas, None, dt)
        if self.controller.last_fault:
            self.get_logger().error(f"excitation fault: {self.controller.last_fault}: 0 V",
                                    throttle_duration_sec=1.0)
            return out, ControllerState.STATUS_ERROR
        return out, ControllerState.STATUS_RUNNING


def main(args=None):
    """Run the node until SIGINT, SIGTERM or shutdown."""
    stop = init(args)
    node = None
    code = 0
    try:
        node = ControllerNode()
        realtime.apply({n: node.get_parameter(n).value for n in realtime.NAMES})
        spin(node, stop, executor=node.get_parameter("executor").value)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except realtime.RealtimeError as exc:
        print(f"controller_node: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            # Last word is 0 V (the hardware node would time out anyway).
            if rclpy.ok():
                now = node.get_clock().now().nanoseconds * 1e-9
                node.cmd_pub.publish(conv.wheel_voltages_msg(now, (0.0, 0.0, 0.0),
                                                             node.base_frame))
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
