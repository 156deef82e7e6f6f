"""The messages for looking at the graph, from the core's points and statuses (ROS types)."""

import math

import pytest

from omni_polar_control.core.control.health import Health, Level
from omni_polar_control.nodes import conversions_view as view
from omni_polar_control.nodes.conversions_fields import Stamp, quaternion_to_yaw


def test_a_path_carries_each_point_and_its_heading():
    points = [(0.1, 0.2, 0.3), (-0.4, 0.5, -2.5), (1.0, 0.0, math.pi)]
    msg = view.path_msg(12.25, points, "r1/odom")
    assert msg.header.frame_id == "r1/odom"
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 250_000_000)
    assert len(msg.poses) == 3
    for pose, (x, y, theta) in zip(msg.poses, points):
        assert pose.header == msg.header
        assert (pose.pose.position.x, pose.pose.position.y, pose.pose.position.z) == (x, y, 0.0)
        assert math.remainder(quaternion_to_yaw(pose.pose.orientation) - theta, 2 * math.pi) \
            == pytest.approx(0.0, abs=1e-12)
    one = view.pose_stamped_msg(1.0, points[1], "odom")
    assert one.pose == msg.poses[1].pose


def test_statuses_keep_level_message_and_values_in_order():
    health = Health(Level.WARN, "hold: estop: 0 V", {"b": "1", "a": "x"})
    arr = view.diagnostic_array(3.0, [("r1/controller_node: controller", "platform", health)])
    (st,) = arr.status
    assert st.level == b"\x01" and st.message == "hold: estop: 0 V"
    assert (st.name, st.hardware_id) == ("r1/controller_node: controller", "platform")
    assert [(kv.key, kv.value) for kv in st.values] == [("b", "1"), ("a", "x")]
    assert arr.header.stamp.sec == 3


def test_joint_states_are_the_reading_in_wheel_order():
    from sensor_msgs.msg import JointState

    msg = view.fill_joint_state(JointState(), Stamp(5, 7), "base_link", (1.0, 2.0, 3.0),
                                (-1.0, 0.5, 0.0), (24.0, -3.0, 0.0))
    assert list(msg.name) == ["wheel_1", "wheel_2", "wheel_3"]
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id) == \
        (5, 7, "base_link")
    assert list(msg.position) == [1.0, 2.0, 3.0] and list(msg.velocity) == [-1.0, 0.5, 0.0]
    assert list(msg.effort) == [24.0, -3.0, 0.0]
