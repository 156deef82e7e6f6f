"""controller_node: runs one of the core's controllers at a fixed rate.

Inputs: ``polar_pose`` (z), ``wheel_states`` (ω, sensor-data QoS) and
``reference``. Outputs: ``wheel_voltage_cmd`` and ``controller_state``.

Safety rule: if any input is missing, older than ``input_timeout_s``
(judged by its header stamp against this node's clock), or was refused
(NaN, inf, wrong frame, r < 0), the command is 0 V and the status
HOLD_ZERO, never a stale law step. When inputs come back the controller is
reset: its soft start blends from the pose it then measures. The same
happens when the reference restarts (``reference_time`` goes backwards) or
switches (its ``name`` changes). An adaptive law keeps its estimates over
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
refused with the reason. Geometry, controller kind, preset and rate are
read-only.
"""

import dataclasses
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.references import carry
from omni_polar_control.core.types import LimitFlags, Measurement, ReferenceSample
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes.ros_params import Param, check_update, declare_all
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_msgs.msg import (
    ControllerState,
    PolarPose,
    PolarReference,
    WheelState,
    WheelVoltages,
)

FIXED = (
    Param("controller", "adaptive", "control law", "-", read_only=True,
          choices=tuple(k.value for k in ControllerKind)),
    Param("preset", "practical", "paper (as printed) or practical (limits, guards)", "-",
          read_only=True, choices=tuple(p.name.lower() for p in Preset)),
    Param("rate_hz", 100.0, "control rate", "Hz", 1.0, 1000.0, True),
    Param("input_timeout_s", 0.1, "inputs older than this give 0 V", "s", 0.001, 10.0),
    Param("wheel_distance_l", 0.23, "centre-to-wheel distance L", "m", 0.01, 5.0, True),
    Param("wheel_radius_r", 0.0508, "wheel radius R", "m", 0.001, 1.0, True),
    Param("frame_id", "odom", "frame the pose and reference must be in", "-", read_only=True),
)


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
        fixed = declare_all(self, FIXED)
        self.kind = ControllerKind(fixed["controller"])
        self.preset = Preset[fixed["preset"].upper()]
        geometry = Geometry(L=fixed["wheel_distance_l"], R=fixed["wheel_radius_r"])
        base = ControllerConfig.preset(self.preset, geometry=geometry)
        self.gains = gain_table(base)
        self.table = FIXED + self.gains
        values = declare_all(self, self.gains)
        self.config = config_with(base, values)
        self.values = {**fixed, **values}
        self.controller = make_controller(self.kind, self.config)
        self.add_on_set_parameters_callback(self.on_params)

        self.period = 1.0 / fixed["rate_hz"]
        self.frame = fixed["frame_id"]
        self.pose = self.wheels = self.ref = None   # (stamp, payload)
        self.refused = 0
        self.overruns = 0
        self.cycle = 0
        self.running = False
        self._ref_key = None
        self._last_start = None
        self.cmd_pub = self.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
        self.state_pub = self.create_publisher(ControllerState, "controller_state", 10)
        self.create_subscription(PolarPose, "polar_pose", self.on_pose, 10)
        self.create_subscription(WheelState, "wheel_states", self.on_wheels,
                                 qos_profile_sensor_data)
        self.create_subscription(PolarReference, "reference", self.on_reference, 10)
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
            cfg = config_with(self.config, new)
        except OmniPolarError as exc:
            result.successful, result.reason = False, str(exc)
            return result
        self.values, self.config = new, cfg
        self.controller.config = cfg
        return result

    # --------------------------------------------------------------- inputs
    def on_pose(self, msg):
        """Keep the latest valid pose; count refused ones."""
        got = conv.polar_pose_from_msg(msg, self.frame)
        self._keep("pose", got)

    def on_wheels(self, msg):
        """Keep the latest valid wheel speeds."""
        got = conv.wheel_state_from_msg(msg)
        self._keep("wheels", None if got is None else (got[0], got[2]))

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
            return
        setattr(self, slot, got)

    # ----------------------------------------------------------------- loop
    def _stale(self, now):
        timeout = self.values["input_timeout_s"]
        names = []
        for slot in ("pose", "wheels", "ref"):
            item = getattr(self, slot)
            if item is None or not (-timeout < now - item[0] <= timeout):
                names.append(slot)
        return names

    def tick(self):
        """One control cycle: check inputs, step the law, publish."""
        t_start = time.perf_counter()
        now = self.get_clock().now().nanoseconds * 1e-9
        dt = self.period
        if self._last_start is not None:
            interval = now - self._last_start
            if interval > 1.5 * self.period:
                self.overruns += 1
            dt = min(max(interval, 0.0), 3 * self.period)
        self._last_start = now
        self.cycle += 1
        stale = self._stale(now)
        out = None
        if stale:
            status = ControllerState.STATUS_HOLD_ZERO if self.running or self.cycle > 1 \
                else ControllerState.STATUS_IDLE
            if self.running:
                self.get_logger().warn(f"inputs stale or missing: {', '.join(stale)}: 0 V",
                                       throttle_duration_sec=1.0)
            self.running = False
            voltage = (0.0, 0.0, 0.0)
        else:
            out, status = self._step(now, dt)
            voltage = out.voltage
        self.cmd_pub.publish(conv.wheel_voltages_msg(now, voltage))
        compute = time.perf_counter() - t_start
        if compute > self.period:
            self.overruns += 1
        state = conv.controller_state_msg(now, self.kind.value, self.preset.name.lower(),
                                          status, out, compute, self.overruns, self.cycle,
                                          self.frame)
        if stale:
            state.flags = int(LimitFlags.INPUT_STALE)
        self.state_pub.publish(state)

    def _step(self, now, dt):
        ref_stamp, (raw, name) = self.ref
        # Restart detection on the published time base, not the extrapolated one.
        key = (name, raw.t)
        restarted = self._ref_key is None or name != self._ref_key[0] \
            or raw.t < self._ref_key[1] - 1e-6
        self._ref_key = key
        d = self.pose[0] - ref_stamp  # both fresh (checked), so |d| < 2 input_timeout_s
        z_d, z_d_dot = carry(raw.z_d, raw.z_d_dot, raw.z_d_ddot, d)
        sample = ReferenceSample(raw.t + d, z_d, z_d_dot, raw.z_d_ddot, raw.kind,
                                 raw.path_parameter, raw.feasible)
        meas = Measurement(now, self.pose[1], self.wheels[1])
        if not self.running or restarted:
            self.controller.reset(meas, keep_estimates=True)
            self.running = True
        out = self.controller.step(meas, sample, dt)
        status = ControllerState.STATUS_RUNNING
        if self.controller.last_fault:
            status = ControllerState.STATUS_ERROR
            self.get_logger().error(f"law fault: {self.controller.last_fault}: 0 V",
                                    throttle_duration_sec=1.0)
        return out, status


def main(args=None):
    """Run the node until SIGINT, SIGTERM or shutdown."""
    stop = init(args)
    node = None
    try:
        node = ControllerNode()
        spin(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            # Last word is 0 V (the hardware node would time out anyway).
            if rclpy.ok():
                now = node.get_clock().now().nanoseconds * 1e-9
                node.cmd_pub.publish(conv.wheel_voltages_msg(now, (0.0, 0.0, 0.0)))
            node.destroy_node()
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
