"""odometry_node's TF broadcast, through its seam (tf2_ros is not among the PyPI wheels).

The node takes ``tf2_ros.TransformBroadcaster`` from whatever ``tf2_ros`` it
imports. Here a test double on PYTHONPATH stands in for it: it republishes
every transform it is given on ``tf_test`` (geometry_msgs/TransformStamped),
so the test sees exactly what the node would broadcast on /tf. Without the
double (the wheels' environment) the node must say there is no /tf and still
run. On the robot PC the real tf2_ros is imported.
"""

import os

import pytest
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from test_graph_nodes import WheelFeeder

from omni_polar_control.nodes.conversions_fields import quaternion_to_yaw
from rosproc import Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph

FAKE_TF2 = '''
from geometry_msgs.msg import TransformStamped


class TransformBroadcaster:
    def __init__(self, node):
        self._pub = node.create_publisher(TransformStamped, "tf_test", 10)

    def sendTransform(self, transform):  # noqa: N802 - tf2_ros's name
        for t in transform if isinstance(transform, list) else [transform]:
            self._pub.publish(t)
'''


def stamp(m):
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def test_tf_matches_odom_through_the_broadcaster(tmp_path):
    fake = tmp_path / "fake" / "tf2_ros"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(FAKE_TF2)
    path = f"{fake.parent}:{os.environ.get('PYTHONPATH', '')}"
    proc = start([executable("odometry_node"), "--ros-args", "-p", "initial_pose:=[0.2,0.1,0.3]"],
                 91, log_path=tmp_path / "odometry.log", PYTHONPATH=path)
    lis = Listener(91, {"odom": Odometry, "tf_test": TransformStamped})
    feeder = WheelFeeder(lis)
    try:
        assert wait_for(lambda: len(lis.get("tf_test")) > 5 and len(lis.get("odom")) > 5, 20.0), \
            (tmp_path / "odometry.log").read_text()
        odom = {stamp(m): m for _, m in lis.get("odom")}
        pairs = [(m, odom[stamp(m)]) for _, m in lis.get("tf_test") if stamp(m) in odom]
        assert len(pairs) > 3  # one transform per odom message, same stamp
        for tf, od in pairs:
            assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
            assert tf.transform.translation.x == od.pose.pose.position.x
            assert tf.transform.translation.y == od.pose.pose.position.y
            assert tf.transform.rotation == od.pose.pose.orientation
        # The robot stands still at the initial pose (the feeder's angles never change).
        tf = pairs[-1][0]
        assert (tf.transform.translation.x, tf.transform.translation.y) == \
            pytest.approx((0.2, 0.1), abs=1e-12)
        assert quaternion_to_yaw(tf.transform.rotation) == pytest.approx(0.3, abs=1e-12)
    finally:
        feeder.close()
        lis.close()
        assert stop(proc) == 0


def test_without_tf2_the_node_says_so_and_runs(tmp_path):
    proc = start([executable("odometry_node")], 92, log_path=tmp_path / "odometry.log")
    try:
        log = tmp_path / "odometry.log"
        assert wait_for(lambda: "publish_tf" in log.read_text(), 20.0), log.read_text()
        assert proc.poll() is None
    finally:
        assert stop(proc) == 0
