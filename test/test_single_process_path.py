"""The single-process path: samples go on first, their messages after the DAC write.

The four nodes of ``bringup --single-process`` in this test's process, wired by
`link_direct`, on config/sim.yaml; the hardware cycle is called by hand every
10 ms (its own timer at 1 Hz stays idle) and an executor of the nodes' own
context delivers the reference. What the messages built after the write must
still say: the wheel state the voltage the DAC *held* over its reading (not
the answer just written to it), and the stamp and cycle of its reading; the
pose and the command name that reading too.
"""

import pathlib
import time

import pytest

pytestmark = pytest.mark.ros
REPO = pathlib.Path(__file__).resolve().parent.parent


@pytest.fixture
def graph():
    import rclpy

    from rosproc import linked_nodes

    ctx, ex, hw, odo, traj, ctl = linked_nodes(61, REPO / "config/sim.yaml")
    yield hw, odo, traj, ctl, ex
    hw.trigger_deactivate()
    for n in (ctl, traj, odo, hw):
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def test_messages_after_the_write_say_what_the_reading_saw(graph):
    from omni_polar_msgs.msg import PolarPose, WheelVoltages
    from rosproc import decoded

    hw, odo, traj, ctl, ex = graph
    states, poses, commands, written = [], [], [], []
    hw.pub_state.publish = states.append
    odo.pose_pub.publish = decoded(PolarPose, poses.append)
    ctl.cmd_pub.publish = decoded(WheelVoltages, commands.append)
    write = hw._write

    def logged_write(cmd):
        write(cmd)
        written.append((hw._stats.counts["cycles"], tuple(cmd.volts)))

    hw._write = logged_write
    handed = {}  # reading cycle -> the volts the controller handed the hardware (first)
    on_answer = hw.on_answer

    def logged_answer(answer):
        handed.setdefault(answer.reading_cycle, tuple(answer.voltage))
        on_answer(answer)

    ctl.command_sinks[:] = [logged_answer if f == on_answer else f for f in ctl.command_sinks]
    for _ in range(120):
        traj.tick()
        for _ in range(3):
            ex.spin_once(timeout_sec=0)  # the reference reaches the controller
        hw._cycle_inner()
        hw.run_later()
        time.sleep(0.01)
    assert ctl.supervisor.running, "the law never drove"
    by_cycle = {m.cycle: m for m in states}
    answers = {}  # cycle -> the volts written answering that reading
    for cycle, volts in written:
        answers.setdefault(cycle, volts)
    checked = 0
    for c in range(20, 120):
        held, answer = answers.get(c - 1), answers.get(c)
        if held is None or answer is None or max(abs(a - b) for a, b in zip(held, answer)) < 1e-6:
            continue  # only where the answer changed the voltage does it tell them apart
        # The wheel state of reading c: the voltage over that reading (the answer to c - 1).
        assert tuple(by_cycle[c].applied_voltage) == pytest.approx(held), c
        checked += 1
    assert checked > 50, checked
    # Each answer, its command message and the pose name their reading, stamp and cycle.
    cmd_by_cycle = {m.reading_cycle: m for m in commands}
    pose_by_cycle = {m.cycle: m for m in poses}
    for c in range(20, 120):
        st = by_cycle[c].header.stamp
        assert cmd_by_cycle[c].reading_stamp == st and pose_by_cycle[c].header.stamp == st
        # The command's voltage is the one handed over (the gate may slew-limit the
        # write: after a stall of this process the law soft-starts from a hold).
        assert tuple(cmd_by_cycle[c].voltage) == pytest.approx(handed[c], abs=1e-9), c
    # And it answered every reading at once (one write per cycle, for its own reading).
    assert [c for c, _ in written if c >= 20] == list(range(20, 121))


def test_the_law_finishes_after_the_write_and_a_failure_there_commands_0_v(graph):
    # The controller hands the hardware its voltage, then does the law's remaining work
    # (ControllerBase.finish_step). If that work fails, the voltage already written
    # is taken back: a 0 V stop follows at once (the gate's slew limit applies, as to
    # any command), its message after the answer's, and the state says ERROR.
    from omni_polar_msgs.msg import ControllerState, WheelVoltages
    from rosproc import decoded

    hw, odo, traj, ctl, ex = graph
    events, states, commands = [], [], []
    ctl.state_pub.publish = decoded(ControllerState, states.append)
    ctl.cmd_pub.publish = decoded(WheelVoltages, commands.append)
    write, complete = hw._write, ctl.supervisor.controller._complete
    fail_at = [None]

    def logged_write(cmd):
        write(cmd)
        events.append(("write", hw._stats.counts["cycles"], tuple(cmd.volts)))

    def logged_complete(*a):
        events.append(("complete", hw._stats.counts["cycles"], None))
        if hw._stats.counts["cycles"] == fail_at[0]:
            raise ValueError("math domain error (injected)")
        return complete(*a)

    hw._write, ctl.supervisor.controller._complete = logged_write, logged_complete
    for k in range(80):
        if k == 60:
            fail_at[0] = hw._stats.counts["cycles"] + 1
        traj.tick()
        for _ in range(3):
            ex.spin_once(timeout_sec=0)
        hw._cycle_inner()
        hw.run_later()
        time.sleep(0.01)
    assert ctl.supervisor.running, "the law never drove"
    by_cycle = {}
    for what, cycle, volts in events:
        by_cycle.setdefault(cycle, []).append((what, volts))
    for c in range(20, 60):  # each cycle: the answer's write, then the rest of the law
        assert [w for w, _ in by_cycle[c]] == ["write", "complete"], c
    f = fail_at[0]
    assert [w for w, _ in by_cycle[f]] == ["write", "complete", "write"]
    answer, stop = by_cycle[f][0][1], by_cycle[f][2][1]
    assert max(map(abs, answer)) > 0.5  # it was driving
    assert all(abs(s) < abs(a) for s, a in zip(stop, answer) if abs(a) > 0.01)  # toward 0 V
    i = next(k for k, m in enumerate(commands) if m.reading_cycle == f)
    assert tuple(commands[i].voltage) == pytest.approx(answer, abs=0.01)
    stop_msg = commands[i + 1]  # a stop answers no reading: the hardware takes it anyway
    assert stop_msg.reading_cycle == 0 and tuple(stop_msg.voltage) == (0.0, 0.0, 0.0)
    assert ControllerState.STATUS_ERROR in [m.status for m in states]
    assert [w for w, _ in by_cycle[f + 1]] == ["write", "complete"]  # and it goes on
