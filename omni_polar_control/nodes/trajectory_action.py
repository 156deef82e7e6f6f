"""The trajectory node's action ``~/run`` (``omni_polar_msgs/action/RunTrajectory``).

One experiment: a reference (a scenario, a curve with its mode, or the node's
current one) for ``duration`` seconds of reference time, and the errors it
left. Held by `omni_polar_control.nodes.trajectory_node.TrajectoryNode`
(``self.run_server``), which hands it each reference sample it publishes and
each controller state; what a goal is
and what a run measured are `omni_polar_control.core.reference.run_metrics`'s.

- A goal while one runs is rejected: the reference is the node's, one run
  owns it. Otherwise it is accepted, checked (`RunGoal`) and made the node's
  parameters (``scenario``, ``curve``, ``mode``: the node's own check and
  switch, as ``ros2 param set`` would), and the reference runs from its time
  0 (a restart, then a start if it was idle or paused). A goal that does not
  check out ends ABORTED at once, the reason in the result's ``message``.
- The samples and states feed `RunMetrics` (errors against the published
  reference, as bag_report's); the first sample or state after the reference
  time reached ``duration`` ends the run: the reference pauses
  (the robot holds that z_d; ``~/start`` resumes it) and the goal SUCCEEDS.
  Holds do not count: the reference stands still while the controller holds.
- Feedback every `FEEDBACK_PERIOD_S`: progress, the latest position error,
  the hold reason and the reference's run state.
- A cancel is accepted: the reference pauses at once and the goal ends
  CANCELED (at the next sample, state or feedback tick) with the run so far.
- ``bag_path`` is ``record_bag_path`` (bringup ``--record DIR`` sets it to
  that bag) while a recorder node (``bag_recorder``, ``rosbag2_recorder``)
  runs in the node's namespace; else "". The action does not start a recorder.

Nothing waits in the executor: the node's ticks, controller states and the
feedback timer drive the goal, which stays ACCEPTED while it runs and ends in one step
(``execute``: EXECUTING, then its terminal state). An execute callback waiting
for the end would be a coroutine, which the EventsExecutor resumes by polling
(measured here: about 0.3 s of CPU per second of waiting).
"""

import math

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.parameter import Parameter

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.reference.run_metrics import RunMetrics
from omni_polar_control.core.reference.time_base import RunState
from omni_polar_control.core.types import HoldReason
from omni_polar_control.nodes import conversions_action as conv
from omni_polar_control.nodes.ros_params import Param
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_msgs.action import RunTrajectory

PARAMS = (
    Param("record_bag_path", "", "the bag a recorder of this graph writes (bringup --record "
          "sets it): RunTrajectory's result names it while that recorder runs", "-",
          read_only=True),
)
#: [s] period of the action's feedback (and of its cancel check without states).
FEEDBACK_PERIOD_S = 0.5
#: Node names of the recorders bringup starts (its own, ``ros2 bag record``'s).
RECORDERS = ("bag_recorder", "rosbag2_recorder")


class _Run:
    """The running goal: its handle, goal, metrics and holds at the start."""

    def __init__(self, handle, goal, holds0):
        self.handle, self.goal, self.holds0 = handle, goal, holds0
        self.metrics = RunMetrics(goal.settle_time_s)


class RunServer:
    """The action server ``~/run`` of ``node`` (see the module doc)."""

    def __init__(self, node):
        self.node = node
        self.run = None
        self._busy = False
        self._outcomes = {}  # goal id -> (terminal state, result) for its execute call
        self.server = ActionServer(node, RunTrajectory, "~/run", self._execute,
                                   goal_callback=self._on_goal,
                                   handle_accepted_callback=self._on_accepted,
                                   cancel_callback=self._on_cancel)
        node.create_timer(FEEDBACK_PERIOD_S, self._on_feedback_timer)
        # Said now, not first at a goal: rclpy's first log call of a process looks its
        # caller up through inspect (70-190 ms here), and the reference then went out
        # late enough for the controller to hold on it.
        node.get_logger().info("action ~/run (omni_polar_msgs/action/RunTrajectory) ready")

    # ----------------------------------------------------------------- goals
    def _on_goal(self, _request):
        if self._busy:
            self.node.get_logger().warning("RunTrajectory goal rejected: a run is going on "
                                           "(cancel it first)")
            return GoalResponse.REJECT
        self._busy = True
        return GoalResponse.ACCEPT

    def _on_accepted(self, handle):
        node = self.node
        try:
            goal = conv.goal_from_msg(handle.request, SCENARIOS)
            self._set_parameters(goal.parameters())
        except Exception as exc:  # noqa: BLE001 - refused (OmniPolarError) or not: it ends
            self._end(handle, "abort", RunTrajectory.Result(
                rms_position_error=math.nan, max_position_error=math.nan,
                peak_voltage=math.nan, message=f"goal refused: {exc}"))
            return
        base = node.base
        base.restart()
        node.travelled.clear()
        base.start()
        self.run = _Run(handle, goal, base.holds)
        node.get_logger().info(f"RunTrajectory: {base.name} for {goal.duration_s:g} s")

    def _set_parameters(self, values):
        """Set those of ``values`` that differ, at once; raise `OmniPolarError` if refused.

        Unchanged ones are left alone: a switch builds the reference anew, and
        meanwhile no sample goes out (measured here: 50 ms for a scenario, 0.7 s
        for a user curve; the controller held on the stale reference, a hold the
        result counts); the restart is enough.
        """
        params = [Parameter(k, value=v) for k, v in values.items()
                  if self.node.params[k] != v]
        if not params:
            return
        result = self.node.set_parameters_atomically(params)
        if not result.successful:
            raise OmniPolarError(result.reason)

    def _on_cancel(self, handle):
        if self.run is None or self.run.handle != handle:
            return CancelResponse.REJECT  # ending already
        self.node.base.pause()  # at once; the goal ends once it is CANCELING
        return CancelResponse.ACCEPT

    # ---------------------------------------------------------------- driving
    def on_reference(self, t, sample):
        """Take a published reference sample, stamped ``t`` [s]: its errors' z_d."""
        if self.run is not None:
            self.run.metrics.add_reference(t, sample.z_d, sample.z_d_dot, sample.z_d_ddot)
            self._check_end()

    def on_state(self, msg, pose):
        """Take a controller state (``pose``: `conversions.state_pose_from_msg`'s)."""
        if self.run is not None:
            self.run.metrics.add_state(*conv.metrics_state_from_msg(msg, pose))
            self._check_end()

    def _check_end(self):
        """End the run if it was canceled or its reference time is done; return whether."""
        run = self.run
        if run.handle.is_cancel_requested:
            self._finish("canceled", "canceled")
        elif self.node.base.ref_time >= run.goal.duration_s:
            self._finish("succeed", f"ran {run.goal.duration_s:g} s of reference time")
        return self.run is None

    def _on_feedback_timer(self):
        run = self.run
        if run is None or self._check_end():
            return
        base = self.node.base
        reason = int(self.node.hold_reason)
        if not reason and base.state is RunState.HELD and base.controller_holds:
            reason = HoldReason.LINK_LOST  # the time base's word for a silent controller
        run.handle.publish_feedback(conv.fill_feedback(
            RunTrajectory.Feedback(), run.goal.progress(base.ref_time), run.metrics.last_error,
            reason, base.state.name.lower()))

    def _finish(self, state, message):
        """End the running goal in ``state``: the reference pauses, the result goes out."""
        run, self.run = self.run, None
        base = self.node.base
        base.pause()
        self.node.get_logger().info(f"RunTrajectory: {message} at t = {base.ref_time:.3f} s")
        self._end(run.handle, state, conv.fill_result(
            RunTrajectory.Result(), run.metrics.summary(), base.holds - run.holds0,
            base.ref_time, self._bag_path(), message))

    def _end(self, handle, state, result):
        """Have ``handle`` executed into its terminal ``state`` with ``result``."""
        self._outcomes[bytes(handle.goal_id.uuid)] = (state, result)
        self._busy = False
        handle.execute()

    def _execute(self, handle):
        """Execute callback: set the terminal state `_end` chose; return its result."""
        state, result = self._outcomes.pop(bytes(handle.goal_id.uuid))
        getattr(handle, state)()
        return result

    def _bag_path(self):
        path = self.node.params["record_bag_path"]
        if not path:
            return ""
        ns = self.node.get_namespace()
        running = any(name in RECORDERS and space == ns
                      for name, space in self.node.get_node_names_and_namespaces())
        return path if running else ""

