"""trajectory_node: publishes the polar reference (z_d, ż_d, z̈_d) at a fixed rate.

The reference is a named scenario (docs/theory.md), a user curve ``r = f(phi)``
in tracking or path-following mode, regulation to a fixed pose, or ``cmd_vel``
teleop (``mode: velocity``, which takes precedence over ``scenario``:
`trajectory_teleop`).

``~/start`` starts (or resumes after a pause), ``~/pause`` freezes and
``~/restart`` returns the reference to its time 0, as does a change of the
reference parameters; before the first start (``autostart`` false) nothing is
published. The time base, the wait while the controller holds 0 V (or is
silent for ``input_timeout_s``), the rejoin where the robot coasted to and
the tick's phase (``tick_between_samples``) are
`omni_polar_control.core.reference.time_base` and `tick_phase`; this node converts the
controller's states for it, drives its timer and publishes.

With ``start_ramp_s > 0`` the reference starts from rest at each start,
restart and resume after a pause (`omni_polar_control.core.reference.start_ramp`): its own
time accelerates over that many seconds, so the robot is never asked to
outrun it. Each ramp costs ``start_ramp_s / 2`` of reference time.

What it shows (``reference_path``, ``desired_pose``, ``travelled_path``,
``/diagnostics``) is `omni_polar_control.nodes.trajectory_view`'s; its action
``~/run`` (one experiment and its errors) `omni_polar_control.nodes.trajectory_action`'s.
"""

import math
import sys
import time

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from std_srvs.srv import Trigger

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.params import robot_description
from omni_polar_control.core.reference.curves import curve_from_text
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    RegulationReference,
    ThetaMode,
    TrackingReference,
)
from omni_polar_control.core.reference.start_ramp import StartRamp
from omni_polar_control.core.reference.tick_phase import PhaseAction, TickPhase
from omni_polar_control.core.reference.time_base import ReferenceTimeBase, RunState
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import (
    realtime,
    trajectory_action,
    trajectory_teleop,
    trajectory_view,
)
from omni_polar_control.nodes.ros_params import Param, check_update, declare_all
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_msgs.msg import ControllerState, PolarReference

MODES = ("tracking", "path_following", "regulation", "velocity")

PARAMS = (
    Param("rate_hz", 100.0, "publishing rate", "Hz", 1.0, 1000.0, True),
    Param("scenario", "ellipse-robot",
          "named reference (docs/theory.md); empty: use curve/mode below; ignored in mode "
          "velocity", "-",
          choices=("", *SCENARIOS)),
    Param("curve", "0.2 + 0.1*cos(phi)", "user curve r = f(phi), in metres", "m"),
    Param("mode", "tracking", "kind of reference for a user curve; velocity: cmd_vel teleop "
          "(takes precedence over scenario, no start ramp)", "-", choices=MODES),
    Param("phi0", 0.0, "initial phi_d", "rad", -1e3, 1e3),
    Param("phi_rate", 0.2, "phi_d' for tracking, or for path following when path_speed is 0",
          "rad/s", -10.0, 10.0),
    Param("path_speed", 0.0, "path speed v_d for path following (0: use phi_rate)", "m/s",
          -5.0, 5.0),
    Param("theta_mode", "fixed", "heading: fixed theta_d or tangent to the curve (Eq. 42)",
          "-", choices=("fixed", "tangent")),
    Param("theta_d", math.pi / 2, "held heading in fixed mode", "rad", -1e3, 1e3),
    Param("goal", [0.2, 0.0, math.pi / 2], "regulation goal (r, phi, theta)", "m, rad, rad",
          -1e3, 1e3, length=3),
    Param("autostart", True, "start publishing at launch", "-"),
    Param("follow_speed_scale", True, "path following slows with controller_state.speed_scale",
          "-"),
    Param("start_ramp_s", 0.0,
          "the reference starts from rest over this time at each (re)start and resume; "
          "0 = off", "s",
          0.0, 60.0),
    Param("frame_id", "odom", "frame of the reference", "-", read_only=True),
    Param("stamp_offset_s", 0.0, "for tests only: shifts this node's outgoing header stamps, "
          "as a clock that far ahead would", "s", -10.0, 10.0),
    Param("input_timeout_s", 0.2, "controller_state silent this long: the reference waits",
          "s", 0.01, 10.0),
    Param("tick_between_samples", True,
          "tick between two controller_states (at its rate on average; the timer "
          "ticks when none came for a period), so the reference's publish and its "
          "handling in the controller stay off the path from a reading to its command; "
          "false: at the timer's own phase", "-", read_only=True),
    Param("resume_after_estop", "wait_for_start",
          "after an e-stop: stay paused until ~/start, or resume by itself", "-",
          choices=("wait_for_start", "resume")),
    realtime.EXECUTOR,
) + trajectory_view.PARAMS + trajectory_teleop.PARAMS + trajectory_action.PARAMS \
    + robot_description.ROBOT  # ROBOT: as in every node (platform.yaml)


def build_reference(p, clock=None, base_of=None):
    """Return ``(reference, name)`` from the parameter values ``p`` (a dict).

    ``clock`` and ``base_of`` (the node's time [s], its time base) serve mode velocity.

    Raises
    ------
    OmniPolarError
        For a bad curve or parameter, naming it.
    """
    if p["mode"] == "velocity":
        return trajectory_teleop.velocity_reference(p, clock, base_of)
    ref, name = _build_unramped(p)
    if p.get("start_ramp_s", 0.0) > 0.0:
        ref = StartRamp(ref, p["start_ramp_s"])
    return ref, name


def _build_unramped(p):
    if p["scenario"]:
        return SCENARIOS[p["scenario"]].make_reference(), p["scenario"]
    mode = p["mode"]
    if mode == "regulation":
        return RegulationReference(p["goal"]), f"regulation to {list(p['goal'])}"
    curve = curve_from_text(p["curve"])
    theta_mode = ThetaMode.TANGENT if p["theta_mode"] == "tangent" else ThetaMode.FIXED
    if mode == "tracking":
        ref = TrackingReference(curve, p["phi0"], p["phi_rate"], theta_mode, p["theta_d"])
    elif p["path_speed"] != 0.0:
        ref = PathFollowingReference(curve, v_d=p["path_speed"], phi0=p["phi0"],
                                     theta_mode=theta_mode, theta_d=p["theta_d"])
    else:
        ref = PathFollowingReference(curve, phi_dot=p["phi_rate"], phi0=p["phi0"],
                                     theta_mode=theta_mode, theta_d=p["theta_d"])
    return ref, f"r = {p['curve']}"


class TrajectoryNode(trajectory_view.ReferenceView, trajectory_teleop.Teleop, Node):
    """Reference publisher (see module doc)."""

    def __init__(self, **kwargs):
        super().__init__("trajectory_node", **kwargs)
        self.params = declare_all(self, PARAMS)
        reference, name = build_reference(self.params, self._now, lambda: self.base)
        self.period = 1.0 / self.params["rate_hz"]
        self.base = ReferenceTimeBase(reference, name, self.period, self._now, time.monotonic,
                                      running=self.params["autostart"],
                                      log=self.get_logger(), **_settings(self.params))
        self.phase = TickPhase(self.period)
        self.pub = self.create_publisher(PolarReference, "reference", 10)
        self.create_subscription(ControllerState, "controller_state", self.on_state, 10)
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/pause", self.on_pause)
        self.create_service(Trigger, "~/restart", self.on_restart)
        self.add_on_set_parameters_callback(self.on_params)
        self.timer = self.create_timer(self.period, self._on_timer)
        self.create_view()
        self.create_teleop()
        self.run_server = trajectory_action.RunServer(self)  # ~/run

    def _now(self):
        """Node time [s]: the clock the timer and the stamps count on."""
        return self.get_clock().now().nanoseconds * 1e-9

    # --------------------------------------------------------------- services
    def start(self):
        """Start, or resume after a pause (`ReferenceTimeBase.start`)."""
        self.base.start()

    def on_start(self, _req, res):
        """Service ``~/start``: see `start`."""
        self.start()
        b = self.base
        res.success = True
        res.message = f"running {b.name} at t = {b.ref_time:.3f} s"
        if b.state is RunState.HELD:
            res.message = f"{b.name} at t = {b.ref_time:.3f} s goes on when the " \
                "controller drives (it holds 0 V now)"
        return res

    def on_pause(self, _req, res):
        """Freeze the time base; the robot holds the current z_d."""
        res.success = self.base.pause()
        res.message = f"paused at t = {self.base.ref_time:.3f} s" if res.success \
            else f"not running ({self.base.state.name.lower()})"
        return res

    def on_restart(self, _req, res):
        """Back to reference time 0 (the controller soft-starts from where it is)."""
        self.base.restart()
        self.travelled.clear()
        res.success, res.message = True, f"restarted {self.base.name}"
        return res

    def on_params(self, params):
        """Validate, then switch to the new reference (time base back to 0)."""
        result = check_update(PARAMS, params)
        if not result.successful:
            return result
        new = dict(self.params)
        for prm in params:
            if prm.name in new:
                v = prm.value
                new[prm.name] = list(v) if hasattr(v, "__len__") and not isinstance(v, str) \
                    else v
        try:
            ref, name = build_reference(new, self._now, lambda: self.base)
        except OmniPolarError as exc:
            result.successful, result.reason = False, str(exc)
            return result
        self.params = new
        for key, value in _settings(new).items():
            setattr(self.base, key, value)
        self.base.switch(ref, name)
        self.publish_reference_path()
        self.get_logger().info(f"reference switched to {name}")
        return result

    def on_state(self, msg):
        """Phase the next tick on this state; hand its pose, speed_scale and hold on."""
        if self.params["tick_between_samples"]:
            action, delay = self.phase.after_state(self._now())
            if action is PhaseAction.TICK:
                self.tick()
            elif action is PhaseAction.SHOT:
                self.timer.timer_period_ns = max(1, round(delay * 1e9))
            if action is not PhaseAction.NONE:
                self.timer.reset()
        pose = conv.state_pose_from_msg(msg, self.params["frame_id"])
        holds = msg.status == ControllerState.STATUS_HOLD_ZERO \
            and msg.hold_reason != ControllerState.HOLD_NONE
        self.base.on_state(pose, msg.speed_scale, holds, msg.hold_reason)
        self.view_state(pose, msg.hold_reason if holds else 0)
        self.run_server.on_state(msg, pose)

    # ------------------------------------------------------------------- loop
    def _on_timer(self):
        if self.phase.on_timer():  # back to the period: the fallback after this tick
            self.timer.timer_period_ns = round(self.period * 1e9)
            self.timer.reset()
        self.tick()

    def tick(self):
        """Advance the time base and publish one reference sample."""
        now = self._now()
        self.phase.ticked(now)
        sample = self.base.tick(now)
        if sample is not None:
            t = now + self.params["stamp_offset_s"]
            self.pub.publish(conv.reference_msg(t, sample, self.base.name,
                                                self.params["frame_id"]))
            self.publish_desired_pose(t, sample)
            self.run_server.on_reference(t, sample)


def _settings(p):
    """Return the time base's settings from the parameter values ``p``."""
    return {"input_timeout_s": p["input_timeout_s"],
            "follow_speed_scale": p["follow_speed_scale"],
            "wait_after_estop": p["resume_after_estop"] == "wait_for_start"}


def main(args=None):
    """Run the node until SIGINT, SIGTERM or shutdown."""
    stop = init(args)
    node = None
    try:
        node = TrajectoryNode()
        spin(node, stop, executor=node.get_parameter("executor").value)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
