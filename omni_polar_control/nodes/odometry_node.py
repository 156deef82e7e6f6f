"""odometry_node: wheel state → dead reckoning (Eq. 2) → polar pose and nav_msgs/Odometry.

Subscribes ``wheel_states`` (sensor-data QoS) and the optional
``pose_correction`` (geometry_msgs/PoseWithCovarianceStamped); publishes
``polar_pose`` and ``odom`` once per wheel state, at once (the sample-triggered
controller steps on each pose: ``polar_pose`` goes first and carries the wheel
state's stamp and ``cycle``); serves ``~/set_pose``. ``bringup
--single-process`` hands each pose to the controller by a direct call first
(``pose_sinks``, a `conversions.PoseSample`), and bringup's hardware process
hands it each wheel state (``on_wheel_sample``). The real-time options
(`omni_polar_control.nodes.realtime`) are applied at start.
A wheel state with non-finite values, or stamped earlier than the previous
one, is dropped and counted (no pose is published for it, so the controller
sees its input go stale and commands 0 V).

With ``fusion.enabled`` it also fuses ``mocap/pose`` (motion capture) and
publishes ``odometry/fused`` (``map``) and the TF ``map -> odom``
(`omni_polar_control.nodes.fusion`); ``odom`` is unchanged by it.

With ``publish_tf`` (default) the same pose is broadcast as the TF
``odom -> base_link`` (REP-105) through ``tf2_ros.TransformBroadcaster``.
tf2_ros ships with a system ROS 2 (the robot PC) but not with the PyPI
wheels: there the node says so once and ``odom`` alone carries the pose.
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data

from omni_polar_control.core.errors import require_finite
from omni_polar_control.core.odometry import DeadReckoning
from omni_polar_control.core.params import robot_description
from omni_polar_control.core.sampling import reading_in_order
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import realtime, wire
from omni_polar_control.nodes.fusion import FUSION, FusionLink
from omni_polar_control.nodes.ros_params import Param, check_update, declare_all
from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown
from omni_polar_msgs.msg import PolarPose, WheelState
from omni_polar_msgs.srv import SetPose

PARAMS = (
    Param("initial_pose", [0.01, 0.0, 0.0], "start pose (x, y, theta) of base_link in odom",
          "m, m, rad", -1e4, 1e4, True, length=3),
    Param("polar_origin", [0.0, 0.0], "pole (x, y) of the polar coordinates in odom", "m",
          -1e4, 1e4, True, length=2),
    Param("slip_fraction", 0.01, "1-sigma wheel slip as a fraction of each increment", "-",
          0.0, 1.0),
    Param("correction_timeout_s", 0.5, "pose corrections older than this are ignored", "s",
          0.0, 60.0),
    Param("stamp_tolerance_s", 0.75, "a wheel state stamped further than this ahead of its "
          "arrival is dropped (taken, it made every later one look old)", "s", 0.001, 3600.0,
          True),
    Param("odom_frame", "odom", "frame of the pose (REP-105)", "-", read_only=True),
    Param("base_frame", "base_link", "child frame of odom (REP-105)", "-", read_only=True),
    Param("publish_tf", True, "broadcast odom -> base_link on /tf (needs tf2_ros)", "-",
          read_only=True),
) + FUSION + robot_description.ROBOT + realtime.REALTIME  # ROBOT: geometry, encoder cov.


def make_broadcaster(node):
    """Return a ``tf2_ros.TransformBroadcaster`` for ``node``, or None without tf2_ros."""
    try:
        from tf2_ros import TransformBroadcaster
    except ImportError:
        return None
    return TransformBroadcaster(node)


def _now(fn):
    fn()


class OdometryNode(Node):
    """Dead reckoning node (see module doc)."""

    def __init__(self, **kwargs):
        super().__init__("odometry_node", **kwargs)
        p = declare_all(self, PARAMS)
        self.add_on_set_parameters_callback(lambda ps: check_update(PARAMS, ps))
        self.odo = DeadReckoning(
            robot_description.geometry(p),
            initial_pose=p["initial_pose"], polar_origin=p["polar_origin"],
            count_resolution=robot_description.count_resolution(p),
            slip_fraction=p["slip_fraction"])
        self.odom_frame = p["odom_frame"]
        self.base_frame = p["base_frame"]
        self.tf = make_broadcaster(self) if p["publish_tf"] else None
        if p["publish_tf"] and self.tf is None:
            self.get_logger().warn("publish_tf: tf2_ros is not installed (ROS from PyPI "
                                   "wheels?): no /tf, the odom topic carries the pose")
        self.dropped = 0
        self.corrections = 0
        self._last_stamp = None
        self.stamp_tolerance = p["stamp_tolerance_s"]
        self.pose_sinks = []  # bringup --single-process: called with each conv.PoseSample
        # How odom and /tf go out after the pose: at once; in bringup's hardware process the
        # hardware node's `later`, once the command answering this sample is written.
        self.later = _now
        self.pose_pub = self.create_publisher(PolarPose, "polar_pose", 10)
        self.odom_pub = self.create_publisher(Odometry, "odom", 10)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.sub_wheels = self.create_subscription(WheelState, "wheel_states", self.on_wheels,
                                                   qos_profile_sensor_data)
        self.create_subscription(PoseWithCovarianceStamped, "pose_correction",
                                 self.on_correction, 10)
        self.create_service(SetPose, "~/set_pose", self.on_set_pose)
        # Motion capture (nodes/fusion.py): odometry/fused and map -> odom, odom unchanged.
        self.fusion = (FusionLink(self, self.tf, self.odom_frame, self.base_frame)
                       if p["fusion.enabled"] else None)
        self.create_timer(1.0, self.publish_diagnostics)

    def on_wheels(self, msg):
        """Integrate one wheel state and publish the poses."""
        self.on_wheel_sample(conv.wheel_sample_from_msg(msg))

    def on_wheel_sample(self, sample):
        """`on_wheels` of a `conv.WheelSample` (None: unusable; the direct call in one process)."""
        now = self.get_clock().now().nanoseconds * 1e-9
        if sample is None or not reading_in_order(sample.t, self._last_stamp, now,
                                                  self.stamp_tolerance):
            self.dropped += 1
            self.get_logger().warn("dropped an unusable wheel state (non-finite, old or "
                                   "from the future)",
                                   throttle_duration_sec=1.0)
            return
        t, angle = sample.t, sample.angle
        self._last_stamp = t
        pose = self.odo.update(angle, t)
        r, phi = self.odo.polar
        rates = self.odo.polar_rates()
        z = (float(r), float(phi), float(pose[2]))
        # The pose carries the wheel state it came from: the controller steps on it alone.
        if self.pose_sinks:  # the sample goes on first, its message after
            out = conv.PoseSample(t, z, rates, self.odom_frame,
                                  sample.cycle, sample.stamp, sample.velocity, sample.faults)
            for sink in self.pose_sinks:
                sink(out)
        # Its bytes packed here (wire): the message object would cost more than the law.
        self.pose_pub.publish(wire.pose_bytes(sample.stamp, self.odom_frame, sample.cycle, z,
                                              rates, pose[:2], sample.velocity, sample.faults))
        if self.fusion is not None:  # the fused pose, for a controller on pose_source fused
            self.fusion.on_pose(sample, pose, z, rates, self.odo.polar_origin, self.odom_frame)
        self.later(lambda: self._publish_odom(t, pose))

    def _publish_odom(self, t, pose):
        """Publish ``odom`` and the TF of one pose (monitoring: after the sample's pose).

        Run before the next wheel state is integrated, so the twist is this one's.
        """
        # Its bytes packed here (wire): the same message, a fraction of the CPU.
        self.odom_pub.publish(wire.odometry_bytes(t, pose, self.odo.twist_body,
                                                  self.odo.covariance, self.odom_frame,
                                                  self.base_frame))
        if self.tf is not None:
            self.tf.sendTransform(conv.transform_msg(t, pose, self.odom_frame, self.base_frame))
        if self.fusion is not None:
            self.fusion.on_odometry(t, self.odo.twist_body)

    def on_correction(self, msg):
        """Fuse an external pose (Kalman rule of `DeadReckoning.correct`)."""
        got = conv.pose_correction_from_msg(msg, self.odom_frame)
        now = self.get_clock().now().nanoseconds * 1e-9
        timeout = self.get_parameter("correction_timeout_s").value
        if got is None or now - got[0] > timeout:
            self.dropped += 1
            return
        try:
            self.odo.correct(got[1], got[2], got[3], got[4])
            self.corrections += 1
            self._rebase()
        except ValueError as exc:
            self.dropped += 1
            self.get_logger().warn(f"pose correction refused: {exc}")

    def on_set_pose(self, request, response):
        """Set the pose; refuse non-finite values with a reason."""
        try:
            # All three checked before any is set: a refused request changes nothing.
            pose = [require_finite(n, v) for n, v in (("x", request.x), ("y", request.y),
                                                       ("theta", request.theta))]
            self.odo.set_pose(*pose)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            return response
        self._rebase()
        response.success = True
        response.message = f"pose set to x={request.x} y={request.y} theta={request.theta}"
        self.get_logger().info(response.message)
        return response

    def _rebase(self):
        """Tell the fusion the odometry jumped (set or corrected): it keeps its pose in map."""
        if self.fusion is not None:
            self.fusion.fusion.rebase(tuple(self.odo.pose))

    def publish_diagnostics(self):
        """Publish counts of dropped inputs and corrections on /diagnostics."""
        # /diagnostics is shared by every robot of the domain: the name says whose.
        st = DiagnosticStatus(name=f"{self.get_fully_qualified_name().lstrip('/')}: odometry",
                              hardware_id="omni_polar")
        st.level = DiagnosticStatus.OK if self.dropped == 0 else DiagnosticStatus.WARN
        st.message = "ok" if self.dropped == 0 else f"{self.dropped} inputs dropped"
        st.values = [KeyValue(key="dropped_inputs", value=str(self.dropped)),
                     KeyValue(key="corrections", value=str(self.corrections))]
        if self.fusion is not None:  # the motion capture's counts, outliers among them
            st.values += [KeyValue(key=k, value=v)
                          for k, v in self.fusion.diagnostic_values().items()]
            if st.level == DiagnosticStatus.OK and self.fusion.level_warn():
                st.level = DiagnosticStatus.WARN
                st.message = "mocap: aligning (the robot must stand still)"
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(arr)


def main(args=None):
    """Run the node until SIGINT, SIGTERM or shutdown."""
    stop = init(args)
    node = None
    code = 0
    try:
        node = OdometryNode()
        realtime.apply({n: node.get_parameter(n).value for n in realtime.NAMES})
        spin(node, stop, executor=node.get_parameter("executor").value)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except realtime.RealtimeError as exc:
        print(f"odometry_node: {exc}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
