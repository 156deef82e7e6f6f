"""Ctrl-C at any moment of a node's life ends it with code 0 (ros_shutdown.py)."""

import signal
import time

import pytest

import omni_polar_control.ros_shutdown as rs
from rosproc import executable, start, stop, wait_for


def test_the_race_is_treated_as_done_and_real_failures_still_raise(monkeypatch):
    def racing(context=None):
        raise RuntimeError("failed to shutdown: rcl_shutdown already called")

    monkeypatch.setattr(rs.rclpy, "try_shutdown", racing)
    monkeypatch.setattr(rs.rclpy, "ok", lambda context=None: False)  # it is down: fine
    rs.try_shutdown()
    monkeypatch.setattr(rs.rclpy, "ok", lambda context=None: True)  # still up: a real error
    with pytest.raises(RuntimeError):
        rs.try_shutdown()


@pytest.mark.graph
def test_sigint_during_start_or_run_exits_0(tmp_path):
    # Before the fix, a SIGINT landing while the node was still starting (just after its
    # publish_tf warning) raced rclpy's own shutdown and the process left with code 1
    # (seen in CI). Each trial waits for that warning (rclpy is up; earlier, during the
    # imports, Python's own KeyboardInterrupt applies), then signals a little later.
    # The race is rare (it took a CI run to show it): the unit test above pins the
    # logic; this one guards the behaviour users see.
    codes = []
    for i, delay in enumerate((0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.3)):
        log = tmp_path / f"odom{i}.log"
        proc = start([executable("odometry_node")], 94, log_path=log)
        assert wait_for(lambda log=log: "publish_tf" in log.read_text(), 20.0)
        time.sleep(delay)
        codes.append(stop(proc, sig=signal.SIGINT))
    logs = {i: (tmp_path / f"odom{i}.log").read_text() for i, c in enumerate(codes) if c}
    assert codes == [0] * len(codes), logs
