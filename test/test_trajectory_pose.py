"""The trajectory node takes the robot's pose from ``controller_state``, not ``polar_pose``.

Where a held reference rejoins its path is the pose the controller's cycle
stepped on, carried by its state: a ``polar_pose`` subscriber would wake with
the controller at every sample. The node in this test's process, its clocks
replaced by one hand-set clock (`test_trajectory_phase.node_factory`); each
state is delivered by calling ``on_state``.
"""

import pytest
from test_trajectory_phase import T0, node_factory  # noqa: F401 (the fixture)

pytestmark = pytest.mark.ros


def _state(pose=None, frame="odom"):
    from omni_polar_control.nodes import conversions as conv
    from omni_polar_msgs.msg import ControllerState

    return conv.controller_state_msg(T0, "adaptive", "practical",
                                     ControllerState.STATUS_RUNNING, None, 1e-4, 0, 1, frame,
                                     pose=pose)


def test_no_polar_pose_subscription(node_factory):  # noqa: F811
    node, _, _ = node_factory()
    assert "/polar_pose" not in [s.topic_name for s in node.subscriptions]
    assert "/controller_state" in [s.topic_name for s in node.subscriptions]


def test_the_pose_comes_with_the_state_and_its_freshness_from_the_stamps(node_factory):  # noqa: F811
    node, clock, _ = node_factory()
    assert node.pose_z is None
    # Arrival 2 ms after its stamp: the quickest so far, so fresh.
    node.on_state(_state((T0 - 0.002, (0.3, 1.0, 0.5))))
    assert node.pose_z == (0.3, 1.0, 0.5) and node.pose_fresh
    # 10 ms later a pose stamped 62 ms before its arrival: 60 ms slower than the quickest
    # (more than FRESH_S, 50 ms): an old one from the socket, not fresh.
    clock[0] = T0 + 0.01
    node.on_state(_state((clock[0] - 0.062, (0.31, 1.01, 0.5))))
    assert node.pose_z == (0.31, 1.01, 0.5) and not node.pose_fresh
    # 40 ms slower than the quickest: fresh again.
    node.on_state(_state((clock[0] - 0.042, (0.32, 1.02, 0.5))))
    assert node.pose_fresh
    # No pose yet in the state (the controller saw none), or another frame: kept as it was.
    node.on_state(_state(None))
    node.on_state(_state((clock[0], (9.0, 9.0, 9.0)), frame="robot_2/odom"))
    assert node.pose_z == (0.32, 1.02, 0.5)
