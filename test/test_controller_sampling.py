"""controller_node in this process, sample-triggered, fed by direct calls (no DDS needed).

The law is replaced by a recorder, so what it sees is known exactly: each
hardware reading once, with ``dt`` the difference of the readings' stamps,
and each command names the reading it answers. With no sample for
``input_timeout_s`` the watchdog commands 0 V (HOLD_ZERO), answering no reading.
"""

import time

import numpy as np
import pytest

pytestmark = pytest.mark.ros
T = 0.01


class RecordingLaw:
    """Stands in for the controller: records (pose r, dt) of every step, answers 1 V."""

    def __init__(self):
        self.steps = []
        self.last_fault = None
        self.config = None

    def reset(self, meas, keep_estimates=True):
        pass

    def step(self, meas, ref, dt):
        from omni_polar_control.core.types import ControlOutput

        self.steps.append((float(meas.z[0]), dt))
        z = np.zeros(3)
        return ControlOutput(np.ones(3), z, z, z, {}, 0, 1.0)

    def step_voltage(self, meas, ref, dt):  # the node's way: voltage first, then the rest
        self._out = self.step(meas, ref, dt)
        return tuple(self._out.voltage)

    def finish_step(self):
        return self._out


@pytest.fixture
def node():
    import rclpy

    from omni_polar_control.nodes.controller_node import ControllerNode
    from omni_polar_msgs.msg import WheelVoltages
    from rosproc import decoded

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=58)
    n = ControllerNode(context=ctx)
    n.supervisor.controller = RecordingLaw()
    n.commands, n.messages = [], []  # as the hardware gets them in one process / by topic
    n.command_sinks.append(n.commands.append)
    n.cmd_pub.publish = decoded(WheelVoltages, n.messages.append)
    yield n
    n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def stamp(t):
    from omni_polar_control.nodes.conversions_fields import seconds_to_stamp

    return seconds_to_stamp(t)


def feed(node, cycle, t, r):
    """One hardware reading ``cycle`` read at ``t``: its wheel state, then its pose."""
    from omni_polar_msgs.msg import PolarPose, WheelState

    ws = WheelState(cycle=cycle, angle=[0.0] * 3, velocity=[0.0] * 3)
    ws.header.stamp = stamp(t)
    pose = PolarPose(r=r, cycle=cycle, x=r)
    pose.header.stamp, pose.header.frame_id = stamp(t), "odom"
    node.on_wheels(ws)
    node.on_pose(pose)
    return pose


def reference(node, t):
    from omni_polar_msgs.msg import PolarReference

    ref = PolarReference(kind=PolarReference.KIND_REGULATION, z_d=[0.3, 0.0, 0.0],
                         z_d_dot=[0.0] * 3, z_d_ddot=[0.0] * 3, feasible=True, name="goal")
    ref.header.stamp, ref.header.frame_id = stamp(t), "odom"
    node.on_reference(ref)


def test_the_law_sees_each_sample_once_with_dt_from_the_stamps(node):
    now = time.time()
    reference(node, now)
    t0 = now - 0.05  # fresh: well inside input_timeout_s (0.1 s)
    # Readings 1, 2, 3 at 0, 12, 20 ms, reading 2's pose twice (a duplicate); reading 4
    # is lost, 5 comes at 41 ms: dt = 21 ms, one skipped reading (an overrun).
    poses = [feed(node, 1, t0, 0.21), feed(node, 2, t0 + 0.012, 0.22)]
    node.on_pose(poses[1])
    poses += [feed(node, 3, t0 + 0.020, 0.23), feed(node, 5, t0 + 0.041, 0.25)]
    law = node.supervisor.controller.steps
    assert [r for r, _ in law] == [0.21, 0.22, 0.23, 0.25]           # each reading once
    assert [dt for _, dt in law] == pytest.approx([T, 0.012, 0.008, 0.021], abs=1e-6)
    # Each command answers its reading: the pose's stamp as it is, and the cycle.
    assert [c.reading_cycle for c in node.commands] == [1, 2, 3, 5]
    assert [c.reading_stamp for c in node.messages] == [p.header.stamp for p in poses]
    assert [c.reading_cycle for c in node.messages] == [1, 2, 3, 5]
    assert all(list(c.voltage) == [1.0, 1.0, 1.0] for c in node.commands)
    assert node.supervisor.overruns == 1  # the skipped reading 4


def test_no_sample_for_the_input_timeout_gives_zero_volts(node):
    from omni_polar_msgs.msg import ControllerState
    from rosproc import decoded

    states = []
    node.state_pub.publish = decoded(ControllerState, states.append)  # as heard
    now = time.time()
    reference(node, now)
    feed(node, 1, now, 0.2)
    node.supervisor.watchdog()  # a sample just came: the watchdog stays quiet
    assert len(node.commands) == 1 and node.commands[0].reading_cycle == 1
    time.sleep(0.12)  # input_timeout_s (0.1 s) without a sample
    node.supervisor.watchdog()
    zero = node.commands[-1]
    assert len(node.commands) == 2
    assert list(zero.voltage) == [0.0, 0.0, 0.0] and zero.reading_cycle == 0
    assert states[-1].status == ControllerState.STATUS_HOLD_ZERO
    assert len(node.supervisor.controller.steps) == 1  # the law did not run for it


def carrying(cycle, t, r, faults=0, velocity=(0.0, 0.0, 0.0)):
    """Return the pose of reading ``cycle``, carrying that reading's wheel state."""
    from omni_polar_msgs.msg import PolarPose

    pose = PolarPose(r=r, cycle=cycle, x=r, has_wheel_state=True,
                     wheel_velocity=list(velocity), wheel_faults=faults)
    pose.header.stamp, pose.header.frame_id = stamp(t), "odom"
    return pose


def test_a_pose_carrying_its_wheel_state_steps_alone(node):
    from omni_polar_msgs.msg import ControllerState, WheelState
    from rosproc import decoded

    states = []
    node.state_pub.publish = decoded(ControllerState, states.append)
    now = time.time()
    reference(node, now)
    t0 = now - 0.05
    # No wheel_states message at all: each pose steps the law on its own, once.
    for k, r in ((1, 0.21), (2, 0.22)):
        node.on_pose(carrying(k, t0 + 0.01 * k, r))
    node.on_pose(carrying(2, t0 + 0.02, 0.22))  # a duplicate
    assert [r for r, _ in node.supervisor.controller.steps] == [0.21, 0.22]
    assert [c.reading_cycle for c in node.commands] == [1, 2]
    # The wheel state's fault bits act as the topic's would: an e-stop holds 0 V, no step.
    node.on_pose(carrying(3, t0 + 0.03, 0.23, faults=WheelState.FAULT_ESTOP))
    assert len(node.supervisor.controller.steps) == 2
    assert list(node.commands[-1].voltage) == [0.0, 0.0, 0.0]
    assert states[-1].hold_reason == ControllerState.HOLD_ESTOP
    # A carried wheel state that is unusable is not stepped on: the pose waits for the
    # topic's wheel state of its cycle, here refused as well (0 V at once, no step).
    node.on_pose(carrying(4, t0 + 0.04, 0.24, velocity=(float("nan"), 0.0, 0.0)))
    assert len(node.supervisor.controller.steps) == 2 and node.commands[-1].reading_cycle == 3
    ws = WheelState(cycle=4, angle=[0.0] * 3, velocity=[float("nan"), 0.0, 0.0])
    ws.header.stamp = stamp(t0 + 0.04)
    node.on_wheels(ws)
    assert len(node.supervisor.controller.steps) == 2
    assert list(node.commands[-1].voltage) == [0.0, 0.0, 0.0] and node.supervisor.refused == 1
