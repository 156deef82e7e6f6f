"""bringup's hardware process in this process: hardware and odometry node, linked (no DDS needed).

`link_odometry` feeds the odometry each wheel state by a direct call inside
the hardware cycle, so ``polar_pose`` goes out first, carrying the wheel
state (the controller steps on it alone); the monitoring work (``wheel_states``,
``odom``, ``sim/true_pose``) waits until the command answering that reading
is written, or until the next cycle when none came. The cycles are called
by hand (no executor), so the order of events is exact.
"""

import contextlib

import pytest

pytestmark = pytest.mark.ros


@contextlib.contextmanager
def linked(*overrides):
    """Hardware (sim backend, ``overrides``) and odometry node, linked, with publishes logged.

    Yields ``(hw, odo, events)``: ``events`` gets ``(topic, cycle)`` for ``wheel_states``
    and ``polar_pose``, ``("odom", None)``, ``("true_pose", None)`` and ``("write", volts)``.
    """
    import rclpy
    from rclpy.parameter import Parameter

    from omni_polar_control.cli.hardware_process import link_odometry
    from omni_polar_control.nodes.odometry_node import OdometryNode
    from omni_polar_hw.hardware_node import OK, HardwareNode
    from omni_polar_msgs.msg import PolarPose, WheelState
    from rosproc import decoded

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=59)
    hw = HardwareNode(context=ctx, parameter_overrides=[Parameter("backend", value="sim"),
                                                        *overrides])
    odo = OdometryNode(context=ctx, parameter_overrides=[Parameter("publish_tf", value=False)])
    try:
        link_odometry(hw, odo)
        events = []
        hw.sent = {"wheel_states": [], "polar_pose": []}

        def sent(topic, msg_type):
            def publish(m):
                events.append((topic, m.cycle))
                hw.sent[topic].append(m)
            return decoded(msg_type, publish)

        hw.pub_state.publish = sent("wheel_states", WheelState)
        odo.pose_pub.publish = sent("polar_pose", PolarPose)
        odo.odom_pub.publish = lambda m: events.append(("odom", None))
        write = hw._write

        def logged_write(cmd):
            events.append(("write", list(cmd.volts)))
            write(cmd)

        hw._write = logged_write
        assert hw.trigger_configure() == OK and hw.trigger_activate() == OK
        hw.pub_pose.publish = lambda m: events.append(("true_pose", None))
        yield hw, odo, events
    finally:
        hw.trigger_deactivate()
        odo.destroy_node()
        hw.destroy_node()
        rclpy.try_shutdown(context=ctx)


@pytest.fixture
def pair():
    from rclpy.parameter import Parameter

    # No slew limit: the volts written are the command's (no dependence on the time between).
    with linked(Parameter("slew_rate_v_per_s", value=0.0)) as (hw, odo, events):
        # Reading 1 answered: a fresh command stands, so the next cycles write nothing
        # themselves (before any command each cycle writes a 0 V stop).
        hw._cycle()
        hw.on_command(command(1, [0.5, 0.5, 0.5]))
        events.clear()
        yield hw, odo, events


def command(cycle, volts):
    from omni_polar_msgs.msg import WheelVoltages

    return WheelVoltages(voltage=volts, reading_cycle=cycle)


def test_pose_then_wheel_states_and_monitoring_after_the_answer(pair):
    hw, odo, events = pair
    assert odo.sub_wheels is None  # no second integration from the topic
    hw._cycle()
    # The pose the controller steps on is out; nothing for monitoring yet (sample-
    # triggered, the wheel state is monitoring too: the pose carries it).
    assert events == [("polar_pose", 2)]
    hw.on_command(command(2, [1.0, -1.0, 0.5]))
    # The answer is written first, then what waited: the wheel state (reporting this
    # answer), the odometry's odom, the sim's true pose.
    assert [e[0] for e in events[1:]] == ["write", "wheel_states", "odom", "true_pose"]
    assert events[1][1] == pytest.approx([1.0, -1.0, 0.5], abs=0.01)  # this command
    assert events[2] == ("wheel_states", 2) and hw.sent["wheel_states"][-1].answered_cycle == 2


def test_without_an_answer_the_next_cycle_sends_the_monitoring_first(pair):
    hw, _, events = pair
    hw._cycle()
    hw._cycle()  # the controller never answered reading 2
    assert [e[0] for e in events] == ["polar_pose", "wheel_states", "odom", "true_pose",
                                      "polar_pose"]
    # A stale command (answering an older reading than the one before the newest) is not
    # written, and the monitoring still goes out.
    hw._cycle()
    del events[:]
    hw.on_command(command(2, [2.0, 2.0, 2.0]))
    assert [e[0] for e in events] == ["wheel_states", "odom", "true_pose"]


def test_the_pose_carries_its_wheel_state(pair):
    import time

    hw, _, _ = pair
    hw._cycle()
    hw.on_command(command(2, [2.0, -2.0, 1.0]))  # the wheels turn
    for _ in range(3):
        time.sleep(0.02)
        hw._cycle()
    hw.run_later()  # the last cycle's wheel state, kept back for an answer that never came
    pairs = list(zip(hw.sent["wheel_states"][-3:], hw.sent["polar_pose"][-3:], strict=True))
    assert any(abs(v) > 1e-3 for ws, _ in pairs for v in ws.velocity)  # something to carry
    for ws, pose in pairs:
        assert pose.cycle == ws.cycle and pose.header.stamp == ws.header.stamp
        assert pose.has_wheel_state and pose.wheel_faults == ws.faults
        assert list(pose.wheel_velocity) == list(ws.velocity)


def test_free_running_the_wheel_state_goes_out_at_once():
    # Free-running, the controller takes its wheel speeds from wheel_states on its own
    # timer: held back for an answer it would reach the controller a period late.
    from rclpy.parameter import Parameter

    with linked(Parameter("sync", value="free_running")) as (hw, _, events):
        hw._cycle()
        topics = [e[0] for e in events if e[0] in ("polar_pose", "wheel_states")]
        assert topics == ["polar_pose", "wheel_states"]
