"""The trajectory node's action ``~/run`` on the sim graph, recorded (bringup --sim --record).

One graph for the file, one sequence: a goal naming no scenario is aborted;
a goal runs ``ellipse-robot`` for `DURATION` s of reference time (a second
goal sent meanwhile is rejected); a goal on a user curve, path following, is
canceled a second of reference time in; then bringup stops, which closes its
bag. The run gives at least 10 feedback messages, SUCCEEDS, names the bag and
leaves the reference paused; its RMS position error agrees within 10 % with
bag_report's measured-pose RMS over the same controller states (the result's
window, read from the bag with `omni_polar_control.cli.report`); the cancel
returns CANCELED and pauses the reference (now the goal's curve) too. Judged
on the messages' own stamps and fields, never on this process's clock.
"""

import math

import pytest
from rclpy.action import ActionClient

from omni_polar_control.cli import report
from omni_polar_control.nodes.conversions_fields import stamp_to_seconds
from omni_polar_msgs.action import RunTrajectory
from omni_polar_msgs.msg import PolarReference, WheelState
from rosproc import Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph

DOMAIN = 164  # no other test uses it
DURATION, SETTLE = 7.0, 2.0  # [s] of reference time
CURVE = "0.2 + 0.05*cos(phi)"


def _goal(**fields):
    goal = RunTrajectory.Goal()
    for k, v in fields.items():
        setattr(goal, k, v)
    return goal


def _send(client, goal, feedback=None, timeout=10.0):
    future = client.send_goal_async(goal, feedback_callback=feedback)
    assert wait_for(future.done, timeout), "no answer to the goal"
    return future.result()


def _result(handle, timeout):
    future = handle.get_result_async()
    assert wait_for(future.done, timeout), "no result"
    return future.result()


@pytest.fixture(scope="module")
def sequence(tmp_path_factory):
    d = tmp_path_factory.mktemp("action")
    bag, log = d / "bag", d / "bringup.log"
    proc = start([executable("bringup"), "--sim", "--record", str(bag), "--status-period",
                  "0"], DOMAIN, log_path=log)
    lis = Listener(DOMAIN, {"wheel_states": WheelState, "reference": PolarReference})
    out = {"bag": bag, "log": log}
    try:
        def driving():
            recs = lis.get("wheel_states")[-5:]
            return len(recs) == 5 and any(abs(v) > 0.05 for _, m in recs
                                          for v in m.applied_voltage)

        assert wait_for(driving, 30.0), log.read_text()
        client = ActionClient(lis.node, RunTrajectory, "/trajectory_node/run")
        assert client.wait_for_server(timeout_sec=10.0), log.read_text()
        bad = _send(client, _goal(scenario="nowhere", duration=5.0))
        out["bad"] = (bad.accepted, _result(bad, 5.0))
        feedback = []
        handle = _send(client, _goal(scenario="ellipse-robot", duration=DURATION,
                                     settle_time=SETTLE), lambda m: feedback.append(m.feedback))
        assert handle.accepted, log.read_text()
        assert wait_for(lambda: feedback, 5.0)
        out["second"] = _send(client, _goal(duration=1.0))  # while the first runs
        out["run"] = _result(handle, DURATION + 10.0)
        out["feedback"] = list(feedback)
        n = len(lis.get("reference"))
        assert wait_for(lambda: len(lis.get("reference")) >= n + 20, 5.0)
        out["after_run"] = [m for _, m in lis.get("reference")[n + 5:]]
        # A cancel, of a run on a user curve (the goal switches the node's parameters).
        cancel_fb = []
        handle = _send(client, _goal(curve=CURVE, mode="path_following", duration=30.0),
                       lambda m: cancel_fb.append(m.feedback))
        assert handle.accepted
        # (The switch to a new curve stalls the node while it builds it: ~0.7 s here.)
        assert wait_for(lambda: cancel_fb and cancel_fb[-1].progress > 1.0 / 30.0, 8.0)
        cancel = handle.cancel_goal_async()
        assert wait_for(cancel.done, 5.0)
        out["cancel_response"] = cancel.result()
        out["canceled"] = _result(handle, 5.0)
        n = len(lis.get("reference"))
        assert wait_for(lambda: len(lis.get("reference")) >= n + 20, 5.0)
        out["after_cancel"] = [m for _, m in lis.get("reference")[n + 5:]]
    finally:
        lis.close()
        out["exit"] = stop(proc)
    yield out


def test_a_run_gives_feedback_succeeds_and_pauses_the_reference(sequence):
    s = sequence
    assert not s["second"].accepted  # one run at a time
    res = s["run"]
    assert res.status == 4, res.result.message  # GoalStatus.STATUS_SUCCEEDED
    r = res.result
    fb = s["feedback"]
    assert len(fb) >= 10, len(fb)
    progress = [f.progress for f in fb]
    assert progress == sorted(progress) and 0.0 <= progress[0] < 0.3 and progress[-1] > 0.8
    assert all(f.hold_reason == 0 and f.state == "running" for f in fb)
    assert all(0.0 <= f.position_error < 0.2 for f in fb[2:])
    assert DURATION <= r.reference_time < DURATION + 0.1
    assert r.holds == 0 and r.samples > 300
    assert 0.0 < r.max_position_error < 0.1 and r.rms_position_error <= r.max_position_error
    span = stamp_to_seconds(r.window_end) - stamp_to_seconds(r.window_start)
    assert DURATION - SETTLE - 0.5 < span < DURATION - SETTLE + 0.5
    assert r.bag_path == str(s["bag"].resolve())
    # Paused: the reference holds one z_d at the reference time reached.
    after = s["after_run"]
    assert after and all(m.kind == PolarReference.KIND_REGULATION for m in after)
    assert all(m.reference_time == after[0].reference_time for m in after)
    assert after[0].reference_time == pytest.approx(r.reference_time, abs=1e-9)
    assert all(list(m.z_d_dot) == [0.0, 0.0, 0.0] for m in after)


def test_a_goal_that_does_not_check_out_is_aborted_naming_the_field(sequence):
    accepted, res = sequence["bad"]
    assert accepted and res.status == 6  # GoalStatus.STATUS_ABORTED
    assert res.result.message.startswith("goal refused: scenario must be one of")
    assert "nowhere" in res.result.message and math.isnan(res.result.rms_position_error)


def test_a_cancel_returns_canceled_and_pauses_the_reference(sequence):
    s = sequence
    assert len(s["cancel_response"].goals_canceling) == 1
    res = s["canceled"]
    assert res.status == 5, res.result.message  # GoalStatus.STATUS_CANCELED
    assert 1.0 <= res.result.reference_time < 5.0
    after = s["after_cancel"]
    assert after and all(m.name == f"r = {CURVE}" for m in after)  # the goal's curve
    assert all(m.kind == PolarReference.KIND_REGULATION for m in after)
    assert all(m.reference_time == after[0].reference_time for m in after)
    assert after[0].reference_time == pytest.approx(res.result.reference_time, abs=1e-9)


def test_the_rms_agrees_with_bag_report_on_the_same_states(sequence):
    s = sequence
    assert s["exit"] == 0, s["log"].read_text()
    r = s["run"].result
    t0, t1 = stamp_to_seconds(r.window_start), stamp_to_seconds(r.window_end)
    data = report.read_bag(s["bag"])
    # bag_report on the controller states of the result's window, the rest of the bag
    # as it is (the poses and references the rows look up).
    data["controller_state"] = [(t, m) for t, m in data["controller_state"] if t0 <= t <= t1]
    run = report.run_from_bag(s["bag"], settle_time_s=0.0, data=data)
    rms_bag = run.metrics["rms_position_error_measured_m"]
    assert math.isfinite(rms_bag) and len(run.t) > 0.9 * r.samples
    # The peak |U| is the run's: at least the window's, at most the whole bag's.
    peak = [max(abs(u) for u in m.voltage) for _, m in data["controller_state"]]
    assert max(peak) <= r.peak_voltage <= max(max(abs(u) for u in m.voltage)
                                              for _, m in report.read_bag(s["bag"])[
                                                  "controller_state"])
    assert r.rms_position_error == pytest.approx(rms_bag, rel=0.10), (r.rms_position_error,
                                                                       rms_bag)
