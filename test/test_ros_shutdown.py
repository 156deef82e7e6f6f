"""Ctrl-C at any moment of a node's life ends it with code 0 (ros_shutdown.py)."""

import os
import signal
import sys
import time

import pytest

import omni_polar_control.nodes.ros_shutdown as rs
from rosproc import REPO, executable, start, stop, wait_for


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


SPIN_SCRIPT = """
import os, signal, sys, threading, time
import rclpy
from std_msgs.msg import Int32
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
stop = init(sys.argv[:1])
node = rclpy.create_node('spin_probe')
pub = node.create_publisher(Int32, 'probe', 10)
node.create_timer(0.001, lambda: pub.publish(Int32(data=1)))  # busy callbacks, as a loop
threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()
spin(node, stop)
up = rclpy.ok()
pub.publish(Int32(data=0))  # the last word needs a live context
node.destroy_node()
try_shutdown()
print('signum', stop.signum, 'context up after the signal', up, 'down at the end', not rclpy.ok())
"""


def test_a_signal_ends_spin_and_leaves_the_context_up_for_the_last_word(tmp_path):
    # rclpy's own handler would have shut the context down from its thread while a
    # callback published (what made hardware_node exit 1 on SIGTERM in CI); ours only
    # sets a flag, so spin returns between callbacks and the node can still publish 0 V.
    import subprocess
    import sys

    from rosproc import ros_env

    out = subprocess.run([sys.executable, "-c", SPIN_SCRIPT], env=ros_env(95), capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert f"signum {int(signal.SIGTERM)} context up after the signal True down at the end True" \
        in out.stdout, out.stdout + out.stderr


@pytest.mark.graph
def test_sigterm_while_the_hardware_loop_runs_exits_0(tmp_path):
    # Before ros_shutdown.init, 6 of 40 such stops exited 1 ("publisher's context is
    # invalid" inside the loop, logged as a fault); after it, 0 of 40. Six trials at
    # spread moments catch a regression with probability ~0.6 each run.
    from rosproc import REPO

    codes, logs = [], {}
    for i, delay in enumerate((0.0, 0.05, 0.13, 0.29, 0.61, 1.1)):
        log = tmp_path / f"hw{i}.log"
        proc = start([executable("hardware_node"), "--ros-args", "--params-file",
                      REPO / "config" / "sim.yaml"], 96, log_path=log)
        assert wait_for(lambda log=log: "active:" in log.read_text(), 20.0), log.read_text()
        time.sleep(delay)
        codes.append(stop(proc, sig=signal.SIGTERM))
        text = log.read_text()
        if codes[-1] or "fault" in text:
            logs[i] = text
    assert codes == [0] * len(codes) and not logs, (codes, logs)


def test_pause_self_stops_the_process_and_a_helper_continues_it(tmp_path):
    # The deafness remedy's stop (core.control.deafness): the process is stopped (not
    # sleeping: its threads too) for the time asked, then runs on by itself.
    script = tmp_path / "pause.py"
    script.write_text(
        "import time\n"
        "from omni_polar_control.nodes.ros_shutdown import pause_self\n"
        "t0 = time.monotonic()\n"
        "pause_self(0.5)\n"
        "print(time.monotonic() - t0, flush=True)\n")
    proc = start([sys.executable, str(script)], 95, log_path=tmp_path / "pause.log",
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    # Seen stopped from outside (state T in /proc) while it waits for its helper.
    seen = wait_for(lambda: _state(proc.pid) == "T", 5.0, interval=0.01)
    assert proc.wait(20) == 0, (tmp_path / "pause.log").read_text()
    assert seen
    assert float((tmp_path / "pause.log").read_text().split()[-1]) >= 0.45


def _state(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return None
