"""``omni_polar_msgs/action/RunTrajectory``'s goal, feedback and result ↔ the core's run.

The run is `omni_polar_control.core.reference.run_metrics`'s (`RunGoal`,
`RunSummary`); here its values only move into and out of the action's
messages. None of it is on the sample path.
"""

import math

from omni_polar_control.core.reference.run_metrics import RunGoal
from omni_polar_control.nodes.conversions_fields import (
    seconds_to_stamp,
    set_stamp,
    stamp_to_seconds,
)


def goal_from_msg(goal, scenarios):
    """Return the `RunGoal` of a ``RunTrajectory.Goal`` (raises `ParameterError` if bad)."""
    return RunGoal.from_fields(goal.scenario, goal.curve, goal.mode, goal.duration,
                               goal.settle_time, scenarios)


def fill_feedback(msg, progress, position_error, hold_reason, state):
    """Fill a ``RunTrajectory.Feedback``: progress [0, 1], error [m], HOLD_*, state name."""
    msg.progress = float(progress)
    msg.position_error = float(position_error)
    msg.hold_reason = int(hold_reason)
    msg.state = str(state)
    return msg


def fill_result(msg, summary, holds, reference_time, bag_path, message):
    """Fill a ``RunTrajectory.Result`` from a `RunSummary` and the run's other values.

    ``holds`` (count), ``reference_time`` [s], ``bag_path`` and ``message``
    (str) as the result's fields; an empty window leaves the stamps zero.
    """
    msg.rms_position_error = float(summary.rms_position_error)
    msg.max_position_error = float(summary.max_position_error)
    msg.peak_voltage = float(summary.peak_voltage)
    msg.holds = int(holds)
    msg.samples = int(summary.samples)
    for field, t in (("window_start", summary.window_start),
                     ("window_end", summary.window_end)):
        if math.isfinite(t):
            set_stamp(getattr(msg, field), seconds_to_stamp(t))
    msg.reference_time = float(reference_time)
    msg.bag_path = str(bag_path)
    msg.message = str(message)
    return msg


def metrics_state_from_msg(msg, pose):
    """Return `RunMetrics.add_state`'s arguments of a ``ControllerState``.

    ``pose`` is `conversions.state_pose_from_msg`'s of the same message
    (None: no usable pose). Returns ``(stamp [s], running, pose, voltage)``.
    """
    from omni_polar_msgs.msg import ControllerState

    return (stamp_to_seconds(msg.header.stamp), msg.status == ControllerState.STATUS_RUNNING,
            pose, tuple(float(v) for v in msg.voltage))
