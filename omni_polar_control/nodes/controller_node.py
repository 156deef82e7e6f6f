"""controller_node: runs one of the core's controllers, once per hardware sample.

Inputs: ``polar_pose`` (z, and the ω and fault bits of the wheel state it
came from; best effort, the newest only), ``wheel_states`` (ω and the fault
bits again, for a pose that does not carry them; sensor-data QoS) and
``reference``. Outputs: ``wheel_voltage_cmd`` and ``controller_state``.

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
"""

import dataclasses
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data

from omni_polar_control.core.control.supervisor import InputLimits, Supervisor
from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.identification import excitation
from omni_polar_control.core.identification.excite_mode import ExciteSupervisor
from omni_polar_control.core.params import platform_params, robot_description
from omni_polar_control.core.platform.model import PlatformModel
from omni_polar_control.core.reference.received import ReceivedReference
from omni_polar_control.core.sampling import SYNC_CHOICES, SyncMode
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import realtime, wire
from omni_polar_control.nodes.ros_params import Param, check_update, declare_all
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_msgs.msg import (
    ControllerState,
    PolarPose,
    PolarReference,
    WheelState,
    WheelVoltages,
)

EXCITE = excitation.ExcitationController.kind_name
FIXED = (
    Param("controller", "adaptive", "control law; excite: the identification signal on a "
          "weak hold (excite.*, core.identification.excitation)", "-", read_only=True,
          choices=tuple(k.value for k in ControllerKind) + (EXCITE,)),
    Param("preset", "practical", "paper (as printed) or practical (limits, guards)", "-",
          read_only=True, choices=tuple(p.name.lower() for p in Preset)),
    Param("rate_hz", 100.0, "control rate; sample_triggered: the rate the hardware's stamps "
          "must show (a check)", "Hz", 1.0, 1000.0, True),
    Param("sync", "sample_triggered", "sample_triggered: step on each hardware sample; "
          "free_running: on a timer at rate_hz", "-", read_only=True, choices=SYNC_CHOICES),
    Param("input_timeout_s", 0.1, "inputs that arrived longer ago than this give 0 V", "s",
          0.001, 10.0),
    Param("stamp_tolerance_s", 0.75, "inputs stamped further than this from their arrival "
          "give 0 V; wider than clock offsets between hosts (0.5 s)", "s", 0.001, 60.0),
    Param("stamp_offset_s", 0.0, "for tests only: shifts this node's outgoing header stamps "
          "(commands, state), as a clock that far ahead would", "s", -10.0, 10.0),
    Param("frame_id", "odom", "frame the pose and reference must be in", "-", read_only=True),
    Param("base_frame", "base_link", "frame of the wheel voltage commands", "-", read_only=True),
) + robot_description.ROBOT + realtime.REALTIME


def gain_table(cfg):
    """Return the run-time adjustable parameters, defaults from the preset ``cfg``."""
    def lim(v):
        return 0.0 if v is None or v == float("inf") else float(v)

    return (
        Param("kp", [float(k) for k in cfg.kp], "diagonal of K_p (Eq. 14)", "1/s", 1e-3, 1e3,
              length=3),
        Param("k1", float(cfg.k1), "backstepping gain k1 (Eq. 20)", "1/s", 0.0, 1e3),
        Param("k2", float(cfg.k2), "robust gain k2 on sgn(eta) (Eq. 20)", "m/s^2", 0.0, 1e3),
        Param("lambda_alpha", float(cfg.lambda_alpha), "adaptation gain (Eq. 33)", "-", 0.0,
              1e3),
        Param("lambda_beta", float(cfg.lambda_beta), "adaptation gain (Eq. 34)", "-", 0.0, 1e3),
        Param("alpha_nominal", float(cfg.alpha_nominal), "drive input gain alpha (Eq. 11)",
              "rad/(s^2 V)", 1e-3, 100.0),
        Param("beta_nominal", float(cfg.beta_nominal), "drive damping beta (Eq. 11)", "1/s",
              0.0, 100.0),
        Param("boundary_layer", float(cfg.boundary_layer), "eps of sat(eta/eps); 0 = sgn",
              "m/s", 0.0, 10.0),
        Param("voltage_limit_v", lim(cfg.voltage_limit), "|U| limit; 0 = unlimited", "V", 0.0,
              48.0),
        Param("omega_star_limit", lim(cfg.omega_star_limit), "|omega*| limit; 0 = unlimited",
              "rad/s", 0.0, 1e3),
        Param("soft_start_time_s", float(cfg.soft_start_time_s),
              "blend from the measured pose to the reference over this time", "s", 0.0, 60.0),
        Param("r_min", float(cfg.r_min), "small-r guard: T evaluated at max(r, r_min)", "m",
              0.0, 10.0),
    )


def config_with(cfg, values):
    """Return ``cfg`` with the node parameter ``values`` applied (and validated)."""
    def lim(v):
        return None if v == 0.0 else float(v)

    mapping = dict(kp=tuple(values["kp"]), k1=values["k1"], k2=values["k2"],
                   lambda_alpha=values["lambda_alpha"], lambda_beta=values["lambda_beta"],
                   alpha_nominal=values["alpha_nominal"], beta_nominal=values["beta_nominal"],
                   boundary_layer=values["boundary_layer"],
                   voltage_limit=lim(values["voltage_limit_v"]),
                   omega_star_limit=lim(values["omega_star_limit"]),
                   soft_start_time_s=values["soft_start_time_s"], r_min=values["r_min"])
    return dataclasses.replace(cfg, **mapping).validate()


class ControllerNode(Node):
    """Fixed-rate controller (see module doc)."""

    def __init__(self, **kwargs):
        super().__init__("controller_node", **kwargs)
        self._clock_now = conv.NodeClock(self)  # the arrival times' clock
        fixed = declare_all(self, FIXED)
        # excite: not a law of the paper, so not a ControllerKind (sim, tables iterate those).
        self.kind_name = fixed["controller"]
        self.excite = self.kind_name == EXCITE
        self.kind = None if self.excite else ControllerKind(self.kind_name)
        self.preset = Preset[fixed["preset"].upper()]
        self.sync = SyncMode.parse(fixed["sync"])  # before the law: it sets its delay
        # The description's drive parameters are where alpha_nominal / beta_nominal start.
        base = ControllerConfig.preset(
            self.preset, geometry=robot_description.geometry(fixed),
            alpha_nominal=fixed["robot.drive.alpha_nominal"],
            beta_nominal=fixed["robot.drive.beta_nominal"])
        self.gains = gain_table(base)
        if self.kind is ControllerKind.PLATFORM:
            # Its own gains (platform.*); its nominal platform is the robot description.
            self.gains += platform_params.PARAMS
            self.model = PlatformModel.from_fields(**robot_description.platform_fields(fixed))
        self.table = FIXED + self.gains
        values = declare_all(self, self.gains)
        self.config = self._config_from(base, values)
        self.values = {**fixed, **values}
        self.period = 1.0 / fixed["rate_hz"]
        self.frame, self.base_frame = fixed["frame_id"], fixed["base_frame"]
        ports = dict(period=self.period, sync=self.sync,
                     limits=InputLimits.from_values(self.values), command=self._command,
                     report=self._report, clock=self._clock_now.seconds,
                     warn=self.get_logger().warn, error=self.get_logger().error)
        if self.excite:
            ex = declare_all(self, excitation.PARAMS)
            self.values.update(ex)
            self.supervisor = ExciteSupervisor(excitation.ExcitationController(
                excitation.config_from_values(ex), robot_description.geometry(fixed)),
                injected=self._injected, **ports)
            # The injected part alone, answering the same reading: the fit's instrument.
            self.excite_pub = self.create_publisher(WheelVoltages, "excitation", 10)
        else:
            self.supervisor = Supervisor(make_controller(self.kind, self.config),
                                         reference=ReceivedReference(), **ports)
        self.add_on_set_parameters_callback(self.on_params)
        self.command_sinks = []  # bringup --single-process: called with each conv.Answer
        self.cmd_pub = self.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
        self.state_pub = self.create_publisher(ControllerState, "controller_state", 10)
        # Best-effort, as wheel_states: a retransmitted pose would be an old sample. One deep:
        # a node that fell behind (a stall, a starved core) steps on the newest pose next, not
        # on old ones whose commands the hardware would refuse as stale.
        newest = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        # Raw: the pose's bytes are read by hand (wire), not through a message object.
        self.sub_pose = self.create_subscription(PolarPose, "polar_pose", self.on_pose, newest,
                                                 raw=True)
        self.sub_wheels = self.create_subscription(WheelState, "wheel_states", self.on_wheels,
                                                   qos_profile_sensor_data)
        # The reference stays reliable and ten deep: best-effort and one deep, a CI run saw
        # 24 V on resuming after a 3 s SIGSTOP of this process, and commands for 1 s after the
        # trajectory node was killed (reliable, once in a dozen such stops: 0 V for good).
        self.create_subscription(PolarReference, "reference", self.on_reference, 10)
        if self.sync is SyncMode.SAMPLE_TRIGGERED:
            self.create_timer(fixed["input_timeout_s"] / 4.0, self.supervisor.watchdog)
        else:
            self.create_timer(self.period, self.supervisor.tick)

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
            cfg = self._config_from(self.config, new)
        except OmniPolarError as exc:
            result.successful, result.reason = False, str(exc)
            return result
        self.values, self.config = new, cfg
        self.supervisor.limits = InputLimits.from_values(new)
        if not self.excite:
            self.supervisor.controller.config = cfg
        return result

    def _config_from(self, cfg, values):
        """Return ``cfg`` with the gains of ``values`` (and ``platform.*`` for that law)."""
        cfg = config_with(cfg, values)
        if self.kind is ControllerKind.PLATFORM:
            pc = platform_params.config_from_values(values, self.model, self.sync)
            cfg = dataclasses.replace(cfg, platform=pc).validate()
        return cfg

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

    def _injected(self, t, voltage, stamp, cycle):
        """Publish the excitation's injected part of the command answering ``cycle``."""
        self.excite_pub.publish(conv.wheel_voltages_msg(
            t, voltage, self.base_frame, reading_stamp=stamp, reading_cycle=cycle))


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
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
