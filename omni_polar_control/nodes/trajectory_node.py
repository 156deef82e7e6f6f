"""trajectory_node: publishes the polar reference (z_d, ż_d, z̈_d) at a fixed rate.

The reference is a named scenario (docs/theory.md), a user curve ``r = f(phi)``
in tracking or path-following mode, or regulation to a fixed pose.

Time base: ``reference_time`` starts at 0 on ``~/start`` (or at launch with
``autostart``), advances with the node's clock while running, stands still
while paused (the message then holds z_d with zero rates, kind REGULATION),
and returns to 0 on ``~/restart`` or when the reference parameters change.
The controller re-arms its soft start whenever ``reference_time`` goes
backwards or the reference's ``name`` changes, so a restart blends from the
robot's actual pose instead of jumping. Before the first start nothing is
published (the controller then holds 0 V).

The reference waits for the robot: while the controller holds 0 V
(``controller_state`` status HOLD_ZERO: e-stop, command timeout, a fault, a
lost link, a stale input) or ``controller_state`` is silent for
``input_timeout_s`` (judged by this node's arrival times: a stopped process, a
cut link), the time base stands still (state HELD: tracking's time offset
grows by the hold time, a path's parameter waits). When the controller drives
again the reference resumes by itself, from rest (``start_ramp_s``), while the
controller soft-starts from the pose the robot then has. With the drives off the
robot coasts on past the held point (30-60 mm on the robot ellipse), so the
reference first rejoins its path at the point nearest the robot's pose (the
pose each ``controller_state`` carries; `omni_polar_control.core.reference.rejoin`), no
further on than it would have gone without the hold: resumed behind the robot,
the soft start pulled it back and the reversal asked for 10-13.6 V. After an e-stop,
``resume_after_estop: wait_for_start`` (default) leaves it PAUSED until
``~/start``, as a person releasing an e-stop expects; ``resume`` goes on by
itself. A tick far later than planned (this node was stopped or starved) counts
no time; whether it was a hold is the controller's word (its queued states).

Phase (``tick_between_samples``): each tick is timed from the controller_state
before it, 0.4 of the gap to the next one on, so that its publish and the
controller's handling of it come between two samples, not on the path from a
reading to the command answering it; the timer ticks by itself only when no
controller_state came for a period.

Path following reads ``speed_scale`` from ``controller_state``: the path
parameter advances only as fast as the wheels allow.

With ``start_ramp_s > 0`` the reference starts from rest at each start,
restart and resume after a pause (`omni_polar_control.core.reference.start_ramp`): its own
time accelerates over that many seconds, so the robot is never asked to
outrun it. Each ramp costs ``start_ramp_s / 2`` of reference time.
"""

import enum
import math
import sys
import time

import numpy as np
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
from omni_polar_control.core.reference.rejoin import rejoin
from omni_polar_control.core.reference.start_ramp import StartRamp
from omni_polar_control.core.types import ReferenceKind, ReferenceSample
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import realtime
from omni_polar_control.nodes.ros_params import Param, check_update, declare_all
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_msgs.msg import ControllerState, PolarReference

MODES = ("tracking", "path_following", "regulation")
FRESH_S = 0.05  # [s] a pose later than the quickest by more than this is an old one

PARAMS = (
    Param("rate_hz", 100.0, "publishing rate", "Hz", 1.0, 1000.0, True),
    Param("scenario", "ellipse-robot",
          "named reference (docs/theory.md); empty: use curve/mode below", "-",
          choices=("", *SCENARIOS)),
    Param("curve", "0.2 + 0.1*cos(phi)", "user curve r = f(phi), in metres", "m"),
    Param("mode", "tracking", "kind of reference for a user curve", "-", choices=MODES),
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
) + robot_description.ROBOT  # declared as in every node (config/platform.yaml is for all)


class RunState(enum.Enum):
    """Where the reference's time base is."""

    IDLE = 0
    RUNNING = 1
    PAUSED = 2
    HELD = 3  # the controller holds (or is silent): resumes by itself when it drives


def build_reference(p):
    """Return ``(reference, name)`` from the parameter values ``p`` (a dict).

    Raises
    ------
    OmniPolarError
        For a bad curve or parameter, naming it.
    """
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


class TrajectoryNode(Node):
    """Reference publisher (see module doc)."""

    def __init__(self, **kwargs):
        super().__init__("trajectory_node", **kwargs)
        self.params = declare_all(self, PARAMS)
        self.reference, self.name = build_reference(self.params)
        self.state = RunState.RUNNING if self.params["autostart"] else RunState.IDLE
        self.ref_time = 0.0
        self.speed_scale = 1.0
        self._last_tick = None
        self._held = None
        self.controller_holds = False  # the last controller_state: a hold (or silence)
        self._state_arrival = None     # monotonic arrival of the last controller_state
        self.holds = 0                 # holds the reference waited through
        self.pose_z = None             # the robot's latest pose (r, phi, theta)
        self.pose_fresh = False        # it arrived as quickly as poses can
        self._min_gap = math.inf       # least arrival - stamp of a pose [s]
        self._resume_pending = False   # the controller drives; waiting for a fresh pose
        self._hold_since = None        # node time the time base stopped (held or paused)
        self._stalled = None           # (last tick, wake-up) of this node's latest stall
        self.period = 1.0 / self.params["rate_hz"]
        self.pub = self.create_publisher(PolarReference, "reference", 10)
        self.create_subscription(ControllerState, "controller_state", self.on_state, 10)
        self.create_service(Trigger, "~/start", self.on_start)
        self.create_service(Trigger, "~/pause", self.on_pause)
        self.create_service(Trigger, "~/restart", self.on_restart)
        self.add_on_set_parameters_callback(self.on_params)
        self._due = None  # node time [s] of the next tick on the rate_hz schedule
        self._last_state_t = None  # node time [s] the last controller_state arrived
        self._shot = False  # the timer is armed for one tick between two states
        self.timer = self.create_timer(self.period, self._on_timer)

    # --------------------------------------------------------------- services
    def start(self):
        """Start, or resume after a pause (the time base continues).

        While the controller holds, the reference is HELD: it goes on when the
        controller drives again. Idempotent: a second start while running
        changes nothing (bringup retries ``~/start`` when a reply goes missing).
        """
        if self.state in (RunState.HELD, RunState.RUNNING):
            return
        if self.controller_holds and self.state is not RunState.IDLE:
            self.state = RunState.HELD
            return
        if self.state is RunState.PAUSED:
            self._rejoin()
            if hasattr(self.reference, "resume"):
                # The robot stands at the held z_d: leave it from rest, as at the start.
                self.reference.resume(self.ref_time)
        self.state = RunState.RUNNING
        self._held = None
        # The time base runs from now: no idle or paused time gets counted.
        self._last_tick = self.get_clock().now().nanoseconds * 1e-9

    def on_start(self, _req, res):
        """Service ``~/start``: see `start`."""
        self.start()
        res.success = True
        res.message = f"running {self.name} at t = {self.ref_time:.3f} s"
        if self.state is RunState.HELD:
            res.message = f"{self.name} at t = {self.ref_time:.3f} s goes on when the " \
                "controller drives (it holds 0 V now)"
        return res

    def on_pause(self, _req, res):
        """Freeze the time base; the robot holds the current z_d."""
        if self.state is RunState.HELD:  # stays paused after the hold
            self.state = RunState.PAUSED
            res.success, res.message = True, f"paused at t = {self.ref_time:.3f} s"
            return res
        if self.state is not RunState.RUNNING:
            res.success, res.message = False, f"not running ({self.state.name.lower()})"
            return res
        self.state = RunState.PAUSED
        res.success, res.message = True, f"paused at t = {self.ref_time:.3f} s"
        return res

    def on_restart(self, _req, res):
        """Back to reference time 0 (the controller soft-starts from where it is)."""
        self.restart()
        res.success, res.message = True, f"restarted {self.name}"
        return res

    def restart(self):
        """Reset the time base and the path parameter; keep the run state."""
        self.ref_time = 0.0
        self._held = None
        self._hold_since = None  # a restart's reference does not rejoin an older hold
        # Time 0 is now: the next tick adds only what elapsed since, not the
        # time of a slow switch (parsing a curve) before it.
        self._last_tick = self.get_clock().now().nanoseconds * 1e-9
        if hasattr(self.reference, "reset"):
            self.reference.reset()
        if self.state is RunState.PAUSED:
            self.state = RunState.HELD if self.controller_holds else RunState.RUNNING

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
            ref, name = build_reference(new)
        except OmniPolarError as exc:
            result.successful, result.reason = False, str(exc)
            return result
        self.params, self.reference, self.name = new, ref, name
        self.restart()
        self.get_logger().info(f"reference switched to {name}")
        return result

    def _keep_pose(self, got):
        """Keep the robot's pose ``(stamp [s], z)``: where a held reference rejoins its path.

        It comes with each ``controller_state`` (the pose that cycle stepped on), not
        from ``polar_pose``: a subscriber there woke with the controller at each
        sample and delayed its command (p99 2.6 against 2.0 ms, docs/results.md).
        """
        self.pose_z = got[1]
        # Fresh: arrived as soon as the quickest pose did (arrival minus stamp, the clock
        # offset between hosts cancelling). After a stall here the socket still holds
        # poses from the hold's start, read first: rejoined on one, the reference stayed
        # behind the robot (12.9 V).
        gap = self.get_clock().now().nanoseconds * 1e-9 - got[0]
        self._min_gap = min(self._min_gap, gap)
        self.pose_fresh = gap - self._min_gap <= FRESH_S
        if self.pose_fresh and self._resume_pending:
            self._resume_pending = False
            self._resume()

    def _mark_hold(self, now):
        """Note when the time base stopped (after a stall here: at the tick before it)."""
        if self._hold_since is None:
            stalled = self._stalled[0] if self._stalled is not None else None
            self._hold_since = now if stalled is None else stalled

    def _rejoin(self):
        """Move the held reference on to the path point nearest the robot (it coasted)."""
        if self.pose_z is None or self._hold_since is None:
            return
        now = self.get_clock().now().nanoseconds * 1e-9
        horizon = max(0.0, now - self._hold_since)
        t_new = rejoin(self.reference, self.ref_time, self.pose_z, horizon, self.period)
        if t_new != self.ref_time:
            self.get_logger().info(f"the robot coasted on: the reference rejoins its path "
                                   f"{t_new - self.ref_time:.3f} s further on")
            self._hold_since += t_new - self.ref_time  # what is left of the horizon
            self.ref_time = t_new
        self._held = None  # the held sample is now the rejoined point

    def on_state(self, msg):
        """Keep the controller's speed_scale; wait while it holds, resume when it drives."""
        if self.params["tick_between_samples"]:
            self._phase_after_state()
        self._state_arrival = time.monotonic()
        pose = conv.state_pose_from_msg(msg, self.params["frame_id"])
        if pose is not None:
            self._keep_pose(pose)
        if math.isfinite(msg.speed_scale):
            self.speed_scale = min(1.0, max(0.0, msg.speed_scale))
        holds = msg.status == ControllerState.STATUS_HOLD_ZERO \
            and msg.hold_reason != ControllerState.HOLD_NONE
        self._controller_holds(holds, msg.hold_reason)

    def _controller_holds(self, holds, reason):
        """Follow the controller's hold: RUNNING -> HELD (or PAUSED) -> RUNNING."""
        if holds and not self.controller_holds:
            self.controller_holds = True
            if self.state is RunState.RUNNING:
                self.holds += 1
                wait = reason == ControllerState.HOLD_ESTOP \
                    and self.params["resume_after_estop"] == "wait_for_start"
                self.state = RunState.PAUSED if wait else RunState.HELD
                self._mark_hold(self.get_clock().now().nanoseconds * 1e-9)
                self.get_logger().warn(
                    f"the controller holds 0 V (hold reason {reason}): the reference waits"
                    + (" for ~/start" if wait else ""))
        elif holds and self.state is RunState.HELD and reason == ControllerState.HOLD_ESTOP \
                and self.params["resume_after_estop"] == "wait_for_start":
            self.state = RunState.PAUSED  # a hold that turned into an e-stop
        elif not holds and self.controller_holds:
            self.controller_holds = False
            if self.pose_fresh or self.pose_z is None:
                self._resume()
            else:
                self._resume_pending = True  # on the next fresh pose

    def _resume(self):
        """Rejoin the path where the robot is and go on if HELD: the controller drives."""
        if self.controller_holds:
            return  # it held again meanwhile
        # The controller soft-starts from the robot's pose now: toward the path
        # point the robot coasted to, not back to the held one.
        if self.state in (RunState.HELD, RunState.PAUSED):
            self._rejoin()
        if self.state is RunState.HELD:
            self.state = RunState.PAUSED
            self.start()  # from rest (start_ramp_s), the time base from now
            self.get_logger().info(f"the controller drives: resuming at "
                                   f"t = {self.ref_time:.3f} s")

    # ------------------------------------------------------------------- loop
    def _phase_after_state(self):
        """Arm the timer for a tick between this controller_state and the next, if one is due.

        A controller_state goes out just after the controller's step, and the next
        one a controller period later: half-way between them the path from a
        reading to its command is furthest off. At the timer's own phase a tick fell
        on that path in a quarter of the runs, and the reference's publish and its
        handling in the controller delayed those commands by ~0.8 ms. Each planned
        tick may come a quarter period early, so rate_hz holds on average whatever
        the controller's rate. Without a due tick the timer is restarted: it ticks by
        itself only when no controller_state came for a period.
        """
        # Node time, the clock the timer counts the delay on.
        now = self.get_clock().now().nanoseconds * 1e-9
        gap = None if self._last_state_t is None else now - self._last_state_t
        self._last_state_t = now
        if self._shot:
            return  # a tick is armed already
        # 0.4, not half: the shot's timer wakes ~1 ms late on these machines.
        delay = 0.0 if gap is None else min(0.4 * gap, 0.5 * self.period)
        if self._due is None or now + delay >= self._due - 0.25 * self.period:
            if delay <= 0.0:
                self.tick()
            else:
                self._shot = True
                self.timer.timer_period_ns = max(1, round(delay * 1e9))
        self.timer.reset()

    def _on_timer(self):
        if self._shot:  # back to the period: the fallback after this tick
            self._shot = False
            self.timer.timer_period_ns = round(self.period * 1e9)
            self.timer.reset()
        self.tick()

    def tick(self):
        """Advance the time base and publish one reference sample."""
        now = self.get_clock().now().nanoseconds * 1e-9
        # The next tick on the schedule: one period on, never closer than half a period.
        self._due = now + self.period if self._due is None \
            else max(self._due + self.period, now + 0.5 * self.period)
        late = self._last_tick is not None and now - self._last_tick > \
            self.params["input_timeout_s"]
        dt = 0.0 if self._last_tick is None else min(now - self._last_tick, 5 * self.period)
        prev_tick = self._last_tick
        self._last_tick = now
        if self.state is RunState.IDLE:
            return
        arrival = self._state_arrival
        timeout = self.params["input_timeout_s"]
        if late:
            # This node was stopped or starved: no time counted for the gap. Whether the
            # robot waited is the controller's word (it holds once the reference is stale;
            # its held states are queued for this node), and silence counts from now. Taken
            # as a hold by itself, a 0.2 s stall of the machine with the controller driving
            # restarted the reference from rest under a moving robot: 24 V of braking.
            dt = 0.0
            self._stalled = (prev_tick, now)
            if self._hold_since is not None:  # a hold its queued states began on waking
                self._hold_since = min(self._hold_since, prev_tick)
            self._state_arrival = time.monotonic()
        elif arrival is not None and time.monotonic() - arrival > timeout:
            # The controller silent: the robot is not following.
            self._controller_holds(True, ControllerState.HOLD_LINK_LOST)
        if self.state is RunState.RUNNING:
            self._hold_since = None
            if self._stalled is not None and now - self._stalled[1] > 2.0 * timeout:
                self._stalled = None  # its queued states are read by now
            scale = self.speed_scale if self.params["follow_speed_scale"] else 1.0
            self.reference.advance(dt, scale)
            self.ref_time += dt
            sample = self.reference.sample(self.ref_time)
        else:
            self._mark_hold(now)
            if self._held is None:
                s = self.reference.sample(self.ref_time)
                z3 = np.zeros(3)
                self._held = ReferenceSample(self.ref_time, s.z_d, z3, z3.copy(),
                                             ReferenceKind.REGULATION, s.path_parameter)
            sample = self._held
        self.pub.publish(conv.reference_msg(now + self.params["stamp_offset_s"], sample,
                                            self.name,
                                            self.params["frame_id"]))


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
