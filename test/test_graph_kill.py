"""The four nodes as separate processes on the sim backend; SIGKILL one of them.

Each node started alone, as ``ros2 run`` (or ``bringup --separate-odometry``)
does: so the odometry can die by itself here. Under bringup's default the
odometry lives in the hardware's process and dies only with it
(test_graph_bringup.py: bringup names both and stops the graph).

Judged on the product's own records and the kill instant, never on when this
process heard a message (a starved listener hears late, or loses best-effort
messages, and would move the deadline):
- controller killed → the hardware node's write log: sample-triggered, it writes
  each command it takes on arrival, so its last non-zero row is the last command
  the gate took (a stale one does not refresh the age); its first 0 V row after
  that comes within command_timeout_s (0.2 s) + one cycle (10 ms);
- odometry or trajectory killed → the controller's stamps (each command carries
  the time its cycle judged the inputs): no command stamped later than
  input_timeout_s (0.1 s) + one cycle after the kill instant is non-zero. The
  victim stamps what it publishes before publishing, so its last stamp is before
  the instant the kill returned.
A 60 ms margin covers the 5–15 ms stalls of these machines (several can
stack) where the judgement needs one (the hardware's write times). Before
each kill the robot must be really driven (non-zero volts), so the zero
checks can fail.
"""

import os
import signal
import time

import pytest

from omni_polar_msgs.msg import PolarPose, PolarReference, WheelState, WheelVoltages
from rosproc import REPO, Listener, executable, read_writes, start, stop, wait_for

pytestmark = pytest.mark.graph
PARAMS = REPO / "config" / "sim.yaml"
PERIOD = 0.01
MARGIN = 0.06
NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture
def graph(tmp_path, request):
    domain = request.param
    procs = {}
    for name in NODES:
        extra = ["-p", "auto_activate:=true", "-p",
                 f"write_log_path:={tmp_path / 'hw.writes'}"] if name == "hardware_node" else []
        procs[name] = start([executable(name), "--ros-args", "--params-file", PARAMS, *extra],
                            domain, log_path=tmp_path / f"{name}.log")
    listener = Listener(domain, {"wheel_states": WheelState, "wheel_voltage_cmd": WheelVoltages,
                                 "polar_pose": PolarPose, "reference": PolarReference})
    try:
        def driving():
            recs = listener.get("wheel_states")[-10:]
            return len(recs) == 10 and all(
                max(abs(v) for v in m.applied_voltage) > 0.05 for _, m in recs)

        assert wait_for(driving, 30.0), "the graph never drove the wheels"
        assert listener.wait_all(15.0, count=50), {
            t: len(r) for t, r in listener.get_all().items()}
        time.sleep(0.5)
        yield procs, listener, tmp_path / "hw.writes"
    finally:
        listener.close()
        for p in procs.values():
            stop(p)


def settled(listener, topic, quiet=0.5, timeout=10.0):
    """Wait until ``topic`` (whose publisher is dead) has had no message for ``quiet`` s."""
    def still():
        recs = listener.get(topic)
        return bool(recs) and time.monotonic() - recs[-1][0] > quiet
    return wait_for(still, timeout)


def first_zero_after(records, t_from, field):
    for _, m in records:
        if stamp(m) > t_from and all(v == 0.0 for v in getattr(m, field)):
            return stamp(m)
    return None




def kill(proc):
    """SIGKILL ``proc``; return the wall time [s] after the kill returned.

    Nothing the process sends is stamped later (a stall of this process between the
    two calls only moves the instant later: a judgement from it gets looser, not wrong).
    """
    os.kill(proc.pid, signal.SIGKILL)
    return time.time()


@pytest.mark.parametrize("graph", [31], indirect=True)
def test_sigkill_controller_hardware_zero_within_timeout(graph):
    # Judged on the hardware node's own write log (the system clock the stamps use):
    # sample-triggered, every command the gate takes is written on arrival, so the
    # last non-zero row is the last command taken, and the deadline runs from it.
    procs, listener, writes_path = graph
    t_kill = kill(procs["controller_node"])

    def zero_and_after():
        rows = read_writes(writes_path)
        zeros = [t for t, v in rows if t > t_kill and v == [0.0, 0.0, 0.0]]
        return zeros and sum(t > zeros[0] for t, _ in rows) >= 20

    wait_for(zero_and_after, 5.0)
    rows = read_writes(writes_path)
    driven = [t for t, v in rows if v != [0.0, 0.0, 0.0]]
    assert driven, f"the hardware never wrote a non-zero command: {rows[-3:]}"
    t_last = driven[-1]
    around = [(round(t - t_kill, 4), v) for t, v in rows if -0.1 < t - t_kill < 0.5]
    # The robot was driven up to the kill: the last command taken came from the
    # controller around it (in flight at the kill at most), not long before.
    assert -0.5 < t_last - t_kill < 0.5, (t_last - t_kill, around)
    zeros = [t for t, v in rows if t > t_last and v == [0.0, 0.0, 0.0]]
    assert zeros, f"applied voltage never went to 0: {around}"
    t_zero = zeros[0]
    print(f"0 V {t_zero - t_last:.3f} s after the last command taken, "
          f"{t_zero - t_kill:.3f} s after the kill")
    assert t_zero - t_last <= 0.2 + PERIOD + MARGIN, (t_zero - t_last, around)
    # It stays at 0 V.
    later = [v for t, v in rows if t > t_zero]
    assert later and all(v == [0.0, 0.0, 0.0] for v in later)


@pytest.mark.parametrize("graph,victim,topic", [(32, "odometry_node", "polar_pose"),
                                                (33, "trajectory_node", "reference")],
                         indirect=["graph"])
def test_sigkill_input_node_controller_commands_zero(graph, victim, topic):
    procs, listener, _ = graph
    t_kill = kill(procs[victim])
    assert settled(listener, topic)  # the victim is silent
    # Its stamps, as far as this process heard them, all precede the kill instant.
    assert max(stamp(m) for _, m in listener.get(topic)) <= t_kill

    def zero_and_after():
        cmds = listener.get("wheel_voltage_cmd")
        t = first_zero_after(cmds, t_kill, "voltage")
        return t is not None and sum(stamp(m) > t for _, m in cmds) >= 20

    wait_for(zero_and_after, 5.0)
    cmds = listener.get("wheel_voltage_cmd")
    # What the listener saw around the kill, for the message of any failure below.
    seen = [(round(stamp(m) - t_kill, 4), list(m.voltage)) for _, m in cmds
            if -0.1 < stamp(m) - t_kill < 0.3]
    before = [m for _, m in cmds if stamp(m) <= t_kill]
    assert before and any(v != 0.0 for v in before[-1].voltage), seen
    t_zero = first_zero_after(cmds, t_kill, "voltage")
    assert t_zero is not None, ("controller never commanded 0 V", seen)
    # The rule, by the controller's own stamps (each command is stamped with the time its
    # cycle judged the inputs): no command stamped later than the input timeout plus one
    # cycle after the kill (after the victim's last input) is non-zero. A stalled process
    # delays its cycles but cannot break this, so no stall margin is needed for it.
    late = [list(m.voltage) for _, m in cmds if stamp(m) > t_kill + 0.1 + PERIOD]
    assert late and all(v == [0.0, 0.0, 0.0] for v in late), seen
    # And the controller kept cycling (liveness, with room for a long stall).
    assert t_zero - t_kill <= 0.1 + PERIOD + 0.5, seen
    later = [m for _, m in cmds if stamp(m) > t_zero]
    assert later and all(all(v == 0.0 for v in m.voltage) for m in later)
