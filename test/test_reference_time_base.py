"""The reference's time base without ROS (core/reference/time_base.py), its clock injected.

One hand-set clock stands for both of the node's (node time and the arrival
clock). The reference tracks the robot ellipse at phi_d' = 0.2 rad/s, ticked
every P = 10 ms; ``controller_state``s are handed over by `ReferenceTimeBase.on_state`.
"""

import numpy as np
import pytest

from omni_polar_control.core.reference.curves import ellipse
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    TrackingReference,
)
from omni_polar_control.core.reference.time_base import (
    AHEAD_S,
    FRESH_S,
    ReferenceTimeBase,
    RunState,
)
from omni_polar_control.core.types import HoldReason, ReferenceKind

P = 0.01
T0 = 100.0  # [s] the clock at the test's time 0


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text):
        self.lines.append(("info", text))

    def warning(self, text):
        self.lines.append(("warning", text))


def _base(**kwargs):
    clock = [T0]
    ref = TrackingReference(ellipse(0.2, 0.3), 0.0, 0.2)
    log = Log()
    base = ReferenceTimeBase(ref, "ellipse", P, lambda: clock[0], lambda: clock[0], log=log,
                             **kwargs)
    base.tick(clock[0])  # the first tick: the time base's clock from now
    return base, clock, log


def _run(base, clock, seconds, drive=True, pose=None, scale=1.0):
    """Tick for ``seconds``, a controller state before each tick (``drive``: not holding)."""
    last = None
    for _ in range(round(seconds / P)):
        clock[0] += P
        base.on_state(pose, scale, not drive,
                      HoldReason.NONE if drive else HoldReason.LINK_LOST)
        last = base.tick(clock[0])
    return last


def test_idle_until_started_then_time_runs_with_the_clock():
    base, clock, _ = _base(running=False)
    assert base.tick(clock[0]) is None and base.state is RunState.IDLE
    base.pause()
    assert base.state is RunState.IDLE
    clock[0] += 1.0
    base.start()
    _run(base, clock, 0.5)
    assert base.ref_time == pytest.approx(0.5) and base.state is RunState.RUNNING
    base.start()  # idempotent
    assert base.state is RunState.RUNNING and base.ref_time == pytest.approx(0.5)


def test_pause_holds_z_d_with_zero_rates_and_restart_goes_back_to_zero():
    base, clock, _ = _base()
    _run(base, clock, 0.5)
    assert base.pause() and not base.pause()  # paused once; then not running
    held = _run(base, clock, 0.3)
    assert base.ref_time == pytest.approx(0.5)
    assert held.kind is ReferenceKind.REGULATION and not np.any(held.z_d_dot)
    assert np.allclose(held.z_d, base.reference.sample(0.5).z_d)
    base.restart()
    assert base.ref_time == 0.0 and base.state is RunState.RUNNING


def test_a_hold_stops_the_time_and_driving_again_resumes_it():
    base, clock, log = _base()
    _run(base, clock, 0.5)
    _run(base, clock, 0.4, drive=False)
    assert base.state is RunState.HELD and base.holds == 1
    assert base.ref_time == pytest.approx(0.5)
    assert log.lines[0][0] == "warning" and "hold reason 6" in log.lines[0][1]
    _run(base, clock, 0.2)
    # Resumed by the first driving state, the time base runs from its tick: 19 periods.
    assert base.state is RunState.RUNNING and base.ref_time == pytest.approx(0.69, abs=1e-9)


@pytest.mark.parametrize("wait", [True, False])
def test_after_an_estop_it_waits_for_start_or_goes_on(wait):
    base, clock, _ = _base(wait_after_estop=wait)
    _run(base, clock, 0.2)
    base.on_state(None, 1.0, True, HoldReason.ESTOP)
    assert base.state is (RunState.PAUSED if wait else RunState.HELD)
    base.on_state(None, 1.0, False, HoldReason.NONE)
    assert base.state is (RunState.PAUSED if wait else RunState.RUNNING)
    base.start()
    assert base.state is RunState.RUNNING


def test_a_silent_controller_holds_it_and_a_late_tick_counts_no_time():
    base, clock, _ = _base(input_timeout_s=0.2)
    _run(base, clock, 0.5)
    # Silent, ticking on: after input_timeout_s the reference is held (a lost link).
    for _ in range(30):
        clock[0] += P
        base.tick(clock[0])
    assert base.state is RunState.HELD and base.ref_time < 0.5 + 0.21
    # Driving again, then a tick 1 s late (this process stalled): no time for the gap.
    _run(base, clock, 0.1)
    t = base.ref_time
    clock[0] += 1.0
    base.tick(clock[0])
    assert base.ref_time == t and base.state is RunState.RUNNING


def test_the_pose_is_fresh_when_it_arrives_as_quickly_as_the_quickest():
    base, clock, _ = _base()
    assert base.pose_z is None
    base.on_state((T0 - 0.002, (0.3, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.pose_z == (0.3, 1.0, 0.5) and base.pose_fresh
    clock[0] = T0 + 0.01
    # Slower than the quickest by more than FRESH_S: an old one from the socket.
    base.on_state((clock[0] - 0.012 - FRESH_S, (0.31, 1.01, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.pose_z == (0.31, 1.01, 0.5) and not base.pose_fresh
    base.on_state((clock[0] - 0.042, (0.32, 1.02, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.pose_fresh
    base.on_state(None, 1.0, False, HoldReason.NONE)  # no pose: kept as it was
    assert base.pose_z == (0.32, 1.02, 0.5)


def test_a_pose_stamped_far_ahead_is_refused_and_a_hold_still_resumes():
    base, clock, _ = _base()
    _run(base, clock, 0.1, pose=None)
    # Stamped 10^6 s ahead (a bad state): taken, no later pose would look fresh (their
    # arrival - stamp all 10^6 s above its), and the hold below would never end.
    base.on_state((clock[0] + 1e6, (0.3, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    base.on_state((clock[0] + AHEAD_S + 0.01, (0.3, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    base.on_state((float("nan"), (0.3, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.refused_poses == 3 and base.pose_z is None
    _run(base, clock, 0.5, drive=False)
    assert base.state is RunState.HELD
    # Driving again, with poses 2 ms old: the first is fresh and the reference resumes.
    clock[0] += P
    base.on_state((clock[0] - 0.002, (0.3, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.pose_fresh and base.state is RunState.RUNNING
    # Within AHEAD_S ahead (another host's clock a little ahead): taken.
    base.on_state((clock[0] + 0.5, (0.31, 1.0, 0.5)), 1.0, False, HoldReason.NONE)
    assert base.pose_z == (0.31, 1.0, 0.5) and base.refused_poses == 3


def test_resumed_it_rejoins_the_path_where_the_robot_coasted_to():
    base, clock, log = _base()
    _run(base, clock, 2.0)
    _run(base, clock, 3.0, drive=False)  # held at 2 s for 3 s
    coasted = base.reference.sample(3.0).z_d  # the robot coasted 1 s of path on
    _run(base, clock, P, pose=(clock[0], tuple(coasted)))
    assert base.state is RunState.RUNNING
    # Rejoined at the point nearest the robot (3 s), then started from now (no time yet).
    assert base.ref_time == pytest.approx(3.0, abs=2e-3)
    assert any("rejoins its path" in text for _, text in log.lines)
    # A stale pose (the socket's old one) waits: the resume comes with the next fresh one.
    _run(base, clock, 0.5, drive=False)
    clock[0] += P
    base.on_state((clock[0] - 1.0, (0.0, 0.0, 0.0)), 1.0, False, HoldReason.NONE)
    assert base.state is RunState.HELD
    base.on_state((clock[0], tuple(base.reference.sample(base.ref_time).z_d)), 1.0, False,
                  HoldReason.NONE)
    assert base.state is RunState.RUNNING


def test_speed_scale_slows_a_path_only_when_followed():
    for follow, expect in ((True, 0.25), (False, 0.5)):
        base, clock, _ = _base(follow_speed_scale=follow)
        base.switch(PathFollowingReference(ellipse(0.2, 0.3), phi_dot=0.2), "path")
        assert base.name == "path" and base.ref_time == 0.0
        _run(base, clock, 2.5, scale=0.5)  # phi_d' 0.2 rad/s for 2.5 s, at half speed or not
        phi = base.reference.sample(base.ref_time).z_d[1]
        assert base.ref_time == pytest.approx(2.5)
        assert phi == pytest.approx(expect, rel=1e-6), follow
