"""The trajectory node takes the robot's pose from ``controller_state``, not ``polar_pose``.

Where a held reference rejoins its path is the pose the controller's cycle
stepped on, carried by its state: a ``polar_pose`` subscriber would wake with
the controller at every sample. The node in this test's process, its executor
never spun: each state is delivered by calling ``on_state``. Freshness and
the rest of the time base are tested without ROS (test_reference_time_base.py).
"""

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture
def node():
    import rclpy

    from omni_polar_control.nodes.trajectory_node import TrajectoryNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=64)
    made = TrajectoryNode(context=ctx)
    yield made
    made.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _state(node, pose=None, frame="odom", status=None, hold_reason=0):
    from omni_polar_control.nodes import conversions as conv
    from omni_polar_msgs.msg import ControllerState

    now = node.get_clock().now().nanoseconds * 1e-9
    pose = None if pose is None else (now - 0.002, pose)
    return conv.controller_state_msg(now, "adaptive", "practical",
                                     ControllerState.STATUS_RUNNING if status is None
                                     else status, None, 1e-4, 0, 1, frame, hold_reason,
                                     pose=pose)


def test_no_polar_pose_subscription(node):
    assert "/polar_pose" not in [s.topic_name for s in node.subscriptions]
    assert "/controller_state" in [s.topic_name for s in node.subscriptions]


def test_the_state_hands_its_pose_and_hold_to_the_time_base(node):
    from omni_polar_control.core.reference.time_base import RunState
    from omni_polar_msgs.msg import ControllerState

    base = node.base
    assert base.pose_z is None and base.state is RunState.RUNNING  # autostart
    node.on_state(_state(node, (0.3, 1.0, 0.5)))
    assert base.pose_z == (0.3, 1.0, 0.5) and base.pose_fresh
    # No pose in the state (the controller saw none), or another frame's: kept as it was.
    node.on_state(_state(node))
    node.on_state(_state(node, (9.0, 9.0, 9.0), frame="robot_2/odom"))
    assert base.pose_z == (0.3, 1.0, 0.5)
    # HOLD_ZERO with a reason: held; an e-stop under the default wait_for_start: paused.
    node.on_state(_state(node, status=ControllerState.STATUS_HOLD_ZERO,
                         hold_reason=ControllerState.HOLD_COMMAND_TIMEOUT))
    assert base.state is RunState.HELD and base.holds == 1
    node.on_state(_state(node, status=ControllerState.STATUS_HOLD_ZERO,
                         hold_reason=ControllerState.HOLD_ESTOP))
    assert base.state is RunState.PAUSED
