"""The four nodes as separate processes on the sim backend; SIGKILL one of them.

Judged by message stamps (every node stamps with the same system clock):
- controller killed → the hardware applies 0 V within command_timeout_s
  (0.2 s) + one cycle (10 ms) of the last command's stamp;
- odometry or trajectory killed → the controller commands 0 V within
  input_timeout_s (0.1 s) + one cycle of the last pose / reference stamp.
A 60 ms margin covers the 5–15 ms stalls of these machines (several can
stack). Before each kill the robot must be really driven (non-zero volts),
so the zero checks can fail.
"""

import os
import signal
import time

import pytest

from omni_polar_msgs.msg import PolarPose, PolarReference, WheelState, WheelVoltages
from rosproc import REPO, Listener, executable, start, stop, wait_for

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
        extra = ["-p", "auto_activate:=true"] if name == "hardware_node" else []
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
        yield procs, listener
    finally:
        listener.close()
        for p in procs.values():
            stop(p)


def first_zero_after(records, t_from, field):
    for _, m in records:
        if stamp(m) > t_from and all(v == 0.0 for v in getattr(m, field)):
            return stamp(m)
    return None


@pytest.mark.parametrize("graph", [31], indirect=True)
def test_sigkill_controller_hardware_zero_within_timeout(graph):
    procs, listener = graph
    os.kill(procs["controller_node"].pid, signal.SIGKILL)
    time.sleep(0.3)
    cmds = listener.get("wheel_voltage_cmd")
    last_cmd = max(stamp(m) for _, m in cmds)
    # The last commands before the kill were non-zero: the robot was driven.
    assert any(v != 0.0 for v in cmds[-1][1].voltage)
    # Waiting here only absorbs a lagging listener; the deadline is judged by stamps.
    def zero_and_after():
        states = listener.get("wheel_states")
        t = first_zero_after(states, last_cmd, "applied_voltage")
        return t is not None and sum(stamp(m) > t for _, m in states) >= 20

    wait_for(zero_and_after, 5.0)
    states = listener.get("wheel_states")
    t_zero = first_zero_after(states, last_cmd, "applied_voltage")
    assert t_zero is not None, (
        f"applied voltage never went to 0: {len(states)} states, last "
        f"{states[-1][1].applied_voltage if states else None}, counts "
        f"{ {t: len(r) for t, r in listener.get_all().items()} }")
    assert t_zero - last_cmd <= 0.2 + PERIOD + MARGIN
    # It stays at 0 V.
    later = [m for _, m in listener.get("wheel_states") if stamp(m) > t_zero]
    assert later and all(all(v == 0.0 for v in m.applied_voltage) for m in later)


@pytest.mark.parametrize("graph,victim,topic", [(32, "odometry_node", "polar_pose"),
                                                (33, "trajectory_node", "reference")],
                         indirect=["graph"])
def test_sigkill_input_node_controller_commands_zero(graph, victim, topic):
    procs, listener = graph
    os.kill(procs[victim].pid, signal.SIGKILL)
    time.sleep(0.3)
    last_input = max(stamp(m) for _, m in listener.get(topic))

    def zero_and_after():
        cmds = listener.get("wheel_voltage_cmd")
        t = first_zero_after(cmds, last_input, "voltage")
        return t is not None and sum(stamp(m) > t for _, m in cmds) >= 20

    wait_for(zero_and_after, 5.0)
    cmds = listener.get("wheel_voltage_cmd")
    before = [m for _, m in cmds if stamp(m) <= last_input]
    assert before and any(v != 0.0 for v in before[-1].voltage)
    t_zero = first_zero_after(cmds, last_input, "voltage")
    assert t_zero is not None, "controller never commanded 0 V"
    assert t_zero - last_input <= 0.1 + PERIOD + MARGIN
    later = [m for _, m in cmds if stamp(m) > t_zero]
    assert later and all(all(v == 0.0 for v in m.voltage) for m in later)
