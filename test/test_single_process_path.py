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
    hw, odo, traj, ctl, ex = graph
    states, poses, commands, written = [], [], [], []
    hw.pub_state.publish = states.append
    odo.pose_pub.publish = poses.append
    ctl.cmd_pub.publish = commands.append
    write = hw._write

    def logged_write(cmd):
        write(cmd)
        written.append((hw._stats.counts["cycles"], tuple(cmd.volts.tolist())))

    hw._write = logged_write
    for _ in range(120):
        traj.tick()
        for _ in range(3):
            ex.spin_once(timeout_sec=0)  # the reference reaches the controller
        hw._cycle_inner()
        hw.run_later()
        time.sleep(0.01)
    assert ctl.running, "the law never drove"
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
        assert tuple(cmd_by_cycle[c].voltage) == pytest.approx(answers[c], abs=0.01), c
    # And it answered every reading at once (one write per cycle, for its own reading).
    assert [c for c, _ in written if c >= 20] == list(range(20, 121))
