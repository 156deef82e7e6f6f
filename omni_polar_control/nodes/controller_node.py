"""controller_node: runs one of the core's controllers, once per hardware sample.

Inputs: ``polar_pose`` (z, and the ω and fault bits of the wheel state it
came from; best effort, the newest only; ``pose_source: fused``: the
odometry node's ``fused/polar_pose``, the same with the motion-capture fused
z), ``wheel_states`` (ω and the fault bits again, for a pose that does not
carry them; sensor-data QoS) and ``reference``. Outputs: ``wheel_voltage_cmd``
and ``controller_state``; ``controller: excite`` also ``excitation`` (the
injected part) and the latched ``excitation/plan`` (std_msgs/String, JSON: the
break-away voltages and amplitudes of the staircase and probes, sent as each
phase ends, logged when they end and at shutdown, a bound that stopped a wheel
short of its target as a warning).

Policy is the core's: `omni_polar_control.core.control.supervisor` (when to
step, when to hold 0 V and why; ``sync``: ``sample_triggered`` steps once per
hardware reading, a watchdog every ``input_timeout_s`` / 4 holding 0 V while
none comes; ``free_running``, for comparison, steps on a timer at ``rate_hz``),
`omni_polar_control.core.reference.received` (the reference at each pose's
instant) and `omni_polar_control.core.identification.excite_mode`
(``controller: excite``). ``bringup --single-process`` calls ``on_wheel_sample``
and ``on_pose_sample`` directly and gets each command (a `conversions.Answer`)
through ``command_sinks``.

Gains may be changed while running (``ros2 param set``); each change is
validated twice (range table, then ``ControllerConfig.validate``) and
refused with the reason. The robot description (`robot.*`, shared by every
node: geometry, drives), controller kind, preset and rate are read-only;
``alpha_nominal`` and ``beta_nominal`` start at ``robot.drive.*``.
``controller: platform`` (`omni_polar_control.core.platform.law`) also has
the ``platform.*`` parameters (`omni_polar_control.core.params.platform_params`)
and takes its nominal body, wheels, drives and friction from ``robot.*``.

``/diagnostics``: `omni_polar_control.core.control.health.ControllerHealth`
(OK while the law drives, WARN naming the hold reason, ERROR on a law fault;
rate, overruns, compute-time quantiles, the estimates and whether one is at
its bound), every second and at once when the level or the hold changes.
"""

import math
import sys

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from std_msgs.msg import String

from omni_polar_control.core.control.deafness import AFTER_S, SELF_STOP, DeafWatch
from omni_polar_control.core.control.health import MIN_GAP_S, PERIOD_S, ControllerHealth
from omni_polar_control.core.control.supervisor import InputLimits, Supervisor
from omni_polar_control.core.controllers import make_controller
from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.identification import excitation, plan_report
from omni_polar_control.core.identification.excite_mode import ExciteSupervisor
from omni_polar_control.core.params import robot_description
from omni_polar_control.core.reference.received import ReceivedReference
from omni_polar_control.core.sampling import SyncMode
from omni_polar_control.nodes import controller_params as cp
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import conversions_view, realtime, wire
from omni_polar_control.nodes.ros_params import check_update, declare_all, given_values
from omni_polar_control.nodes.ros_shutdown import init, pause_self, spin, try_shutdown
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
        self.period = 1.0 / fixed["rate_hz"]
        self.frame, self.base_frame = fixed["frame_id"], fixed["base_frame"]
        self.pose_source = built.pose_source  # odom: polar_pose; fused: fused/polar_pose
        ports = dict(period=self.period, sync=self.sync,
                     limits=InputLimits.from_values(self.values), command=self._command,
                     report=self._report, clock=self._clock_now.seconds,
                     warn=self.get_logger().warn, error=self.get_logger().error)
        if self.excite:
            self.supervisor = ExciteSupervisor(excitation.ExcitationController(
                built.excite, robot_description.geometry(fixed)),
                injected=self._injected, **ports)
            # The injected part alone, answering the same reading: the fit's instrument.
            self.excite_pub = self.create_publisher(WheelVoltages, "excitation", 10)
            # What the staircase and the probes found; latched, so a late recorder gets it.
            self.plan_pub = self.create_publisher(String, plan_report.PLAN_TOPIC, QoSProfile(
                depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
            self._plan_phase = None
        else:
            self.supervisor = Supervisor(make_controller(self.kind, self.config),
                                         reference=ReceivedReference(), **ports)
        self.add_on_set_parameters_callback(self.on_params)
        self.command_sinks = []  # bringup --single-process: called with each conv.Answer
        self.cmd_pub = self.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
        self.state_pub = self.create_publisher(ControllerState, "controller_state", 10)
        self.health = ControllerHealth(fixed["rate_hz"])
        self._diag_t = -math.inf  # when /diagnostics went out last [s]
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(PERIOD_S, self.publish_diagnostics)
        # Best-effort, as wheel_states: a retransmitted pose would be an old sample. One deep:
        # a node that fell behind (a stall, a starved core) steps on the newest pose next, not
        # on old ones whose commands the hardware would refuse as stale.
        newest = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        # Raw: the pose's bytes are read by hand (wire), not through a message object.
        self.sub_pose = self.create_subscription(PolarPose, cp.POSE_TOPICS[self.pose_source],
                                                 self.on_pose, newest, raw=True)
        self.sub_wheels = self.create_subscription(WheelState, "wheel_states", self.on_wheels,
                                                   qos_profile_sensor_data)
        # The reference stays reliable and ten deep: best-effort and one deep, a CI run saw
        # 24 V on resuming after a 3 s SIGSTOP of this process, and commands for 1 s after the
        # trajectory node was killed (reliable, once in a dozen such stops: 0 V for good).
        self.sub_ref = self.create_subscription(PolarReference, "reference", self.on_reference,
                                                10)
        # Back from a stop deaf to a peer: stop once more (core.control.deafness). Judged on
        # the watchdog's ticks: one timer, not a second one waking the loop as often.
        self._deaf_stop_s = built.deaf_stop_s
        self._deaf_watch = DeafWatch(built.input_timeout_s, AFTER_S) \
            if built.deaf_stop_s > 0.0 else None
        self._subs = {"pose": self.sub_pose, "wheels": self.sub_wheels, "ref": self.sub_ref}
        tick = fixed["input_timeout_s"] / 4.0
        if self.sync is SyncMode.SAMPLE_TRIGGERED:
            self.create_timer(tick, self._watchdog)
        else:
            self.create_timer(self.period, self.supervisor.tick)
            if self._deaf_watch is not None:
                self.create_timer(tick, self._listen)

    def _watchdog(self):
        """Sample-triggered: the supervisor's watchdog, then the deafness check."""
        self.supervisor.watchdog()
        if self._deaf_watch is not None:
            self._listen()

    def _listen(self):
        """Stop this process once more when it came back deaf to an input (`DeafWatch`)."""
        subs = self._subs
        now = self._clock_now.seconds()
        deaf = self._deaf_watch.check(now, self.supervisor.arrived,
                                      lambda name: subs[name].get_publisher_count() > 0)
        if deaf:
            self.get_logger().error(
                f"nothing from {', '.join(subs[n].topic_name for n in deaf)} for {AFTER_S:g} s "
                f"since this process resumed, its publisher matched: it {SELF_STOP} "
                f"({self._deaf_stop_s:g} s, 0 V)")
            self._command((0.0, 0.0, 0.0), 0, None, now)
            pause_self(self._deaf_stop_s)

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
        self.supervisor.limits = InputLimits.from_values(new)
        if not self.excite:
            self.supervisor.controller.config = cfg
        return result

    def on_pose(self, data):
        """Take a ``PolarPose`` (its bytes or the message); 0 V for a refused one."""
        self.on_pose_sample(wire.pose_sample_of(data, PolarPose))

    def on_pose_sample(self, sample):
        """`on_pose` of a `conv.PoseSample` (and the direct call in one process)."""
        if sample is None:  # bytes that did not deserialize: refused like an invalid pose
            return self.supervisor.on_pose(None)
        got = conv.pose_from_sample(sample, self.frame)
        wheels = None if got is None else conv.wheels_of_pose(sample)
        self.supervisor.on_pose(got, (sample.stamp, sample.cycle), wheels, sample.wheel_faults)

    def on_wheels(self, msg):
        """Take a ``WheelState`` (sample-triggered: paired with its pose)."""
        self.on_wheel_sample(conv.wheel_sample_from_msg(msg))

    def on_wheel_sample(self, sample):
        """`on_wheels` of a `conv.WheelSample` (None: unusable; the direct call in one process)."""
        if sample is None:
            return self.supervisor.on_wheels(None)
        self.supervisor.on_wheels((sample.t, sample.velocity), sample.cycle, sample.faults)

    def on_reference(self, msg):
        """Take a ``PolarReference``."""
        got = conv.reference_from_msg(msg, self.frame)
        self.supervisor.on_reference(None if got is None else (got[0], (got[1], got[2])))

    def _command(self, voltage, cycle, stamp, out_t):
        """Hand the hardware a voltage answering reading ``cycle`` (0: none): sinks, then topic."""
        if self.command_sinks:
            answer = conv.Answer(tuple(voltage), cycle, out_t)
            for sink in self.command_sinks:
                sink(answer)
        # Its bytes packed here (wire): the message object would cost more than the law.
        self.cmd_pub.publish(wire.command_bytes(out_t, voltage, self.base_frame, stamp, cycle))

    def _report(self, rep):
        """Publish the cycle's ``controller_state`` (its bytes packed here: wire)."""
        self.state_pub.publish(wire.controller_state_bytes(
            rep.t, self.kind_name, self.preset.name.lower(), rep.status, rep.out, rep.compute_s,
            rep.overruns, rep.cycle, self.frame, hold_reason=rep.hold, pose=rep.pose,
            flags=rep.flags))
        if self.health.record(rep) and self._clock_now.seconds() - self._diag_t >= MIN_GAP_S:
            self.publish_diagnostics()  # a hold, a fault or the law back: say so now

    def publish_diagnostics(self):
        """Publish the controller's status on ``/diagnostics`` (`ControllerHealth`)."""
        self._diag_t = now = self._clock_now.seconds()
        fault = getattr(self.supervisor.controller, "last_fault", None) or ""
        # /diagnostics is shared by every robot of the domain: the name says whose.
        name = f"{self.get_fully_qualified_name().lstrip('/')}: controller"
        self.diag_pub.publish(conversions_view.diagnostic_array(
            now, [(name, self.kind_name, self.health.status(fault))]))

    def _injected(self, t, voltage, stamp, cycle):
        """Publish the excitation's injected part of the command answering ``cycle``."""
        self.excite_pub.publish(conv.wheel_voltages_msg(
            t, voltage, self.base_frame, reading_stamp=stamp, reading_cycle=cycle))
        search = self.supervisor.controller.search
        if search is not None and search.phase is not self._plan_phase:
            self._plan_phase = search.phase   # a phase ended: what it found goes out
            self.report_plan(log=search.done)

    def report_plan(self, log=True):
        """Publish the excitation's plan on ``excitation/plan``; log it (shortfalls: warn)."""
        plan = self.supervisor.controller.plan() if self.excite else None
        if plan is None:
            return
        self.plan_pub.publish(String(data=plan_report.plan_text(plan)))
        for line in plan_report.plan_lines(plan) if log else ():
            warn = line.startswith("WARNING")
            (self.get_logger().warn if warn else self.get_logger().info)(line)


def main(args=None):
    """Run the node until SIGINT, SIGTERM or shutdown."""
    stop = init(args)
    node, code = None, 0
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
                node._command((0.0, 0.0, 0.0), 0, None, node._clock_now.seconds())
                node.report_plan()   # the end of the run: what the excitation did, once more
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
