"""The hardware node's bookkeeping and messages, in-process: CycleStats, true pose, diagnostics."""

import math
from types import SimpleNamespace

import pytest

from omni_polar_hw.backends.base import BackendHealth, BackendStatus
from omni_polar_hw.hw_messages import CycleStats, diagnostic_status, fill_true_pose
from omni_polar_hw.safety import Fault

pytestmark = pytest.mark.ros


def Stamp():  # noqa: N802 (a message constructor's name)
    from builtin_interfaces.msg import Time

    return Time(sec=3, nanosec=5)


def test_cycle_stats_first_cycle_nominal_then_overrun_past_two_periods():
    s = CycleStats()
    assert s.tick(10.0, 0.01) == (0.01, Fault.NONE)  # no previous cycle: the period
    dt, f = s.tick(10.02, 0.01)  # exactly 2 periods late is not an overrun
    assert dt == pytest.approx(0.02) and f is Fault.NONE
    dt, f = s.tick(10.05, 0.01)  # 3 periods: one whole period missed
    assert dt == pytest.approx(0.03) and f is Fault.OVERRUN
    assert s.counts["overruns"] == 1
    s.restart()
    assert s.tick(20.0, 0.01) == (0.01, Fault.NONE)  # restart forgets the last time


def test_cycle_stats_rate_is_cycles_over_the_window():
    s = CycleStats()
    s.measure_rate(100.0)
    s.counts["cycles"] = 50
    assert s.measure_rate(100.5) == pytest.approx(100.0)  # 50 cycles / 0.5 s
    s.counts["cycles"] = 0  # a new activation: no negative rate, the old one kept
    assert s.measure_rate(101.0) == pytest.approx(100.0)


def test_true_pose_twist_is_in_base_link():
    from nav_msgs.msg import Odometry

    # theta = 90 deg: world +x is base_link -y; world +y is base_link +x.
    m = fill_true_pose(Odometry(), Stamp(), (1.0, 2.0, math.pi / 2), (0.3, 0.4, 0.5))
    assert (m.header.frame_id, m.child_frame_id) == ("odom", "base_link")
    assert m.header.stamp.sec == 3
    assert m.pose.pose.orientation.z == pytest.approx(math.sqrt(0.5))
    assert m.twist.twist.linear.x == pytest.approx(0.4)
    assert m.twist.twist.linear.y == pytest.approx(-0.3)
    assert m.twist.twist.angular.z == pytest.approx(0.5)
    still = fill_true_pose(Odometry(), Stamp(), (0.0, 0.0, 0.0))
    assert still.twist.twist.linear.x == 0.0


def test_diagnostic_levels():
    from diagnostic_msgs.msg import DiagnosticStatus

    stats = CycleStats()
    ok = diagnostic_status("active", None, stats, False, None, "", None)
    assert ok.level == DiagnosticStatus.OK and ok.hardware_id == "none"
    assert {kv.key for kv in ok.values} >= {"state", "cycles", "rate_hz_achieved"}
    estop = diagnostic_status("active", None, stats, True, None, "", None)
    assert estop.level == DiagnosticStatus.WARN
    gate = SimpleNamespace(counts={"timeouts": 2}, latched=Fault.BACKEND)
    backend = SimpleNamespace(health=lambda: BackendHealth(BackendStatus.OK, "fine", 0))
    bad = diagnostic_status("active", None, stats, True, gate, "", backend)
    assert bad.level == DiagnosticStatus.ERROR and bad.message == "fault latched"
    values = {kv.key: kv.value for kv in bad.values}
    assert values["timeouts"] == "2" and values["backend_message"] == "fine"
    after = diagnostic_status("unconfigured", None, stats, False, None, "frozen", None)
    assert after.level == DiagnosticStatus.ERROR and after.message == "frozen"
