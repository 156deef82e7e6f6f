"""bringup on the sim backend: a recorded ellipse run, and a clean stop every way.

Graphs run one after another (2-core machines), each on its own domain.
"""

import contextlib
import json
import os
import signal
import subprocess
import time

import pytest

from omni_polar_msgs.msg import WheelState
from rosproc import (
    Listener,
    alive,
    children_of,
    executable,
    read_writes,
    start,
    stop,
    wait_for,
)

pytestmark = pytest.mark.graph

# Measured here: 0.12 mm RMS position error on the true pose (max 0.22 mm) over 10-20 s
# of the robot ellipse (adaptive, practical, 100 Hz, the rigid_body plant of
# config/sim.yaml, 24 V limit, odometry from the quantized encoders); 0.07 mm (3 runs:
# 0.067-0.072) on the Eq. 11 plant with Coulomb f = 0.3. On Eq. 11 it was 0.2 mm
# while the controller carried the reference to its cycle time instead of the pose's
# stamp, 1.2 mm with the earlier plain-gradient preset. Bound: 8x, for graph timing.
ELLIPSE_RMS_BOUND_M = 0.001


def test_recorded_ellipse_run_tracks_and_bag_opens_with_mcap(tmp_path):
    bag = tmp_path / "bag"
    out = subprocess.run([str(executable("bringup")), "--sim", "--record", str(bag),
                          "--duration", "20", "--status-period", "0"],
                         env={**os.environ, "ROS_DOMAIN_ID": "41",
                              "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert (bag / "metadata.yaml").is_file()
    # An independent reader (the mcap package, not rosbags which wrote it).
    from mcap.reader import make_reader

    files = list(bag.glob("*.mcap"))
    assert len(files) == 1
    counts = {}
    with open(files[0], "rb") as fh:
        reader = make_reader(fh)
        for schema, channel, _msg in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            assert schema.encoding == "ros2msg" and schema.data
    # 20 s at 100 Hz: about 2000 of each, whatever the startup took.
    for topic in ("/wheel_states", "/wheel_voltage_cmd", "/polar_pose", "/reference",
                  "/controller_state", "/sim/true_pose", "/odom"):
        assert counts.get(topic, 0) > 1500, (topic, counts)
    rep = subprocess.run([str(executable("bag_report")), str(bag), "--out",
                          str(tmp_path / "report")], capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert metrics["diverged"] is False
    assert metrics["rms_position_error_m"] < ELLIPSE_RMS_BOUND_M
    assert (tmp_path / "report" / "xy.png").stat().st_size > 10_000


def _start_bringup(tmp_path, domain):
    # The hardware node appends every DAC write to a file: its last line is
    # what the motors were left with.
    proc = start([executable("bringup"), "--sim", "--status-period", "0", "-p",
                  f"hardware_node:write_log_path:={tmp_path / 'writes.log'}"], domain,
                 log_path=tmp_path / "bringup.log")
    listener = Listener(domain, {"wheel_states": WheelState})

    def driving():
        recs = listener.get("wheel_states")[-5:]
        return len(recs) == 5 and any(abs(v) > 0.05 for _, m in recs for v in m.applied_voltage)

    assert wait_for(driving, 40.0), (tmp_path / "bringup.log").read_text()
    kids = children_of(proc.pid)
    # Three processes: the odometry runs in the hardware's (cli/hardware_process.py).
    assert len(kids) == 3, kids
    assert sum("hardware_odometry" in cmd for cmd in kids.values()) == 1, kids
    return proc, listener, kids


def assert_last_write_zero(tmp_path):
    lines = (tmp_path / "writes.log").read_text().splitlines()
    # Line: time, three DAC codes, three volts. The motors were driven before…
    assert any(abs(float(v)) > 0.05 for ln in lines for v in ln.split()[4:7])
    # …and the last write is 0 V on every channel.
    assert [float(v) for v in lines[-1].split()[4:7]] == [0.0, 0.0, 0.0], lines[-3:]


@pytest.mark.parametrize("sig,domain", [(signal.SIGINT, 42), (signal.SIGTERM, 43)])
def test_signal_stops_everything_motors_last_at_zero(tmp_path, sig, domain):
    proc, listener, kids = _start_bringup(tmp_path, domain)
    try:
        os.kill(proc.pid, sig)
        assert proc.wait(30) == 0, (tmp_path / "bringup.log").read_text()
        assert not [p for p in kids if alive(p)], "children left behind"
        assert_last_write_zero(tmp_path)
    finally:
        listener.close()
        stop(proc)


def test_child_death_is_reported_and_graph_stopped(tmp_path):
    proc, listener, kids = _start_bringup(tmp_path, 44)
    try:
        victim = next(p for p, cmd in kids.items() if "trajectory_node" in cmd)
        os.kill(victim, signal.SIGKILL)
        assert proc.wait(30) == 1
        log = (tmp_path / "bringup.log").read_text()
        assert "trajectory_node died" in log
        time.sleep(0.2)
        assert not [p for p in kids if alive(p)], "children left behind"
        assert_last_write_zero(tmp_path)
    finally:
        listener.close()
        stop(proc)


def test_hardware_process_death_takes_the_odometry_and_stops_the_graph(tmp_path):
    # One process hosts both nodes: killed, both go (no pose without counters), bringup
    # names both and stops the rest. Its last write is whatever it was driving: a killed
    # hardware process writes nothing more (the board's own watchdog is the guard there).
    proc, listener, kids = _start_bringup(tmp_path, 45)
    try:
        victim = next(p for p, cmd in kids.items() if "hardware_odometry" in cmd)
        os.kill(victim, signal.SIGKILL)
        assert proc.wait(30) == 1
        log = (tmp_path / "bringup.log").read_text()
        assert "hardware_odometry (hardware_node, odometry_node) died" in log, log
        time.sleep(0.2)
        assert not [p for p in kids if alive(p)], "children left behind"
    finally:
        listener.close()
        stop(proc)


# bringup killed with SIGKILL: its children get SIGTERM from the kernel (parent-death
# signal, cli/processes.py) and stop within this, the hardware writing 0 V on the way.
ORPHAN_DEADLINE_S = 1.0
# Stalls of these shared 2-core machines (several 5-15 ms ones can stack, and four
# processes shut down at once): added to the deadline where the test's own polling of
# the process table judges it. The 0 V is judged on the hardware node's write log.
STALL_MARGIN_S = 0.5
KILL_AFTER_S = 20.0  # [s] from bringup's start: the recording must survive the kill


def test_sigkilled_bringup_children_stop_within_a_second_motors_at_zero(tmp_path):
    log = tmp_path / "writes.log"
    bag = tmp_path / "bag"
    t_start = time.time()
    proc = start([executable("bringup"), "--sim", "--status-period", "0", "--record", str(bag),
                  "-p", f"hardware_node:write_log_path:={log}"], 158,
                 log_path=tmp_path / "bringup.log")
    kids = {}
    try:
        def driving():
            writes = read_writes(log)[-20:] if log.exists() else []
            return len(writes) == 20 and all(max(map(abs, u)) > 0.05 for _, u in writes)

        assert wait_for(driving, 40.0, interval=0.1), (tmp_path / "bringup.log").read_text()
        kids = children_of(proc.pid)
        assert len(kids) == 4, kids  # three node processes and the recorder
        for pid in kids:  # Fast DDS on UDP alone (cli/processes.child_env): none was chosen
            with open(f"/proc/{pid}/environ", "rb") as f:
                assert b"FASTDDS_BUILTIN_TRANSPORTS=UDPv4" in f.read().split(b"\0"), kids[pid]
        time.sleep(max(0.0, t_start + KILL_AFTER_S - time.time()))  # a run worth keeping
        t_kill = time.time()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        gone = {}
        deadline = time.monotonic() + ORPHAN_DEADLINE_S + 5.0
        while len(gone) < len(kids) and time.monotonic() < deadline:
            for pid in kids:
                if pid not in gone and not alive(pid):
                    gone[pid] = time.time() - t_kill
            time.sleep(0.01)
        left = [kids[p] for p in kids if p not in gone]
        assert not left, f"children still running after bringup's SIGKILL: {left}"
        assert max(gone.values()) < ORPHAN_DEADLINE_S + STALL_MARGIN_S, {
            kids[p]: round(t, 3) for p, t in gone.items()}
        # The hardware node's own record: it was driving up to the kill, and its last
        # write is 0 V on every wheel, within the deadline of the kill.
        writes = read_writes(log)
        assert any(max(map(abs, u)) > 0.05 for t, u in writes if t < t_kill)
        t_last, last = writes[-1]
        assert last == [0.0, 0.0, 0.0], writes[-3:]
        assert t_last - t_kill < ORPHAN_DEADLINE_S, t_last - t_kill
        # The recorder stopped on its SIGTERM too: the bag is closed (metadata written)
        # and holds the run up to the kill (the hardware's stamps, this machine's clock).
        assert (bag / "metadata.yaml").is_file()
        from omni_polar_control.cli.report import read_bag

        states = read_bag(bag)["wheel_states"]
        assert states and t_kill - states[-1][0] < 1.0, (t_kill, states[-1][0] if states else None)
        # Nothing lost on the way: best-effort readings, most of the last 5 s at 100 Hz.
        assert sum(t > t_kill - 5.0 for t, _ in states) > 0.8 * 500, len(states)
    finally:
        stop(proc)
        for pid in kids:  # each in its own session: not reached by stop(proc)
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(pid, signal.SIGKILL)


def test_bad_arguments_are_refused_with_the_name():
    out = subprocess.run([str(executable("bringup")), "--sim", "--duration", "-1"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--duration must be >= 0" in out.stderr
    out = subprocess.run([str(executable("bringup")), "--sim", "-p", "nobody:x:=1"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--param must be NODE:NAME:=VALUE" in out.stderr
    out = subprocess.run([str(executable("bringup")), "--sim", "--single-process",
                          "--separate-odometry"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "--separate-odometry" in out.stderr
