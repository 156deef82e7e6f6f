"""The fields many messages share: stamps, the node clock that makes them, orientation.

``builtin_interfaces/Time`` to and from seconds, nanoseconds and `Stamp`;
`NodeClock`; yaw to and from ``geometry_msgs/Quaternion``. The messages
themselves are built and read in `omni_polar_control.nodes.conversions`, with
these. As there, message modules are imported inside the functions.
"""

import math
import time
from typing import NamedTuple


def stamp_to_seconds(stamp):
    """``builtin_interfaces/Time`` → float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


class NodeClock:
    """A node's ROS clock, read as the sample path needs it.

    Unless ROS time is active (``use_sim_time``) that clock reads the system
    clock, CLOCK_REALTIME, as `time.time_ns` does: read directly, it costs a
    tenth of ``clock.now()``, which builds a ``Time``. Whether ROS time is
    active is kept here: asking the clock takes its handle's lock (~1 us, ~3 on
    a cold sample path, where the nodes read the time three times per reading).
    rclpy switches it only when the node's ``use_sim_time`` is set, and a
    post-set callback reads it again then.

    Parameters
    ----------
    node : rclpy.node.Node
    """

    def __init__(self, node):
        self._clock = node.get_clock()
        self._ros_time = self._clock.ros_time_is_active
        node.add_post_set_parameters_callback(self._refresh)

    def _refresh(self, _parameters):
        self._ros_time = self._clock.ros_time_is_active

    def ns(self):
        """Return the clock's now [ns]."""
        if self._ros_time:
            return self._clock.now().nanoseconds
        return time.time_ns()

    def seconds(self):
        """Return the clock's now [s]."""
        return self.ns() * 1e-9


class Stamp(NamedTuple):
    """The two fields of a ``builtin_interfaces/Time`` as ints, without the message object.

    For a reading's stamp on the sample path (made from its clock, or read from
    bytes): building a ``Time`` there cost ~25 us when a sample started with
    cold caches. Wherever these conversions take a ``Time`` they take this too
    (they copy ``sec`` and ``nanosec``).
    """

    sec: int
    nanosec: int


def ns_to_fields(ns):
    """Integer nanoseconds → `Stamp` (exact, as `ns_to_stamp`)."""
    return Stamp(*divmod(int(ns), 1_000_000_000))


def set_stamp(dst, stamp):
    """Copy ``stamp`` (a ``Time`` or `Stamp`) into the ``Time`` field object ``dst``."""
    dst.sec, dst.nanosec = int(stamp.sec), int(stamp.nanosec)


def ns_to_stamp(ns):
    """Integer nanoseconds → ``builtin_interfaces/Time`` (exact, as ``rclpy`` ``Time.to_msg``)."""
    from builtin_interfaces.msg import Time

    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def seconds_to_stamp(t):
    """Float seconds → ``builtin_interfaces/Time``."""
    from builtin_interfaces.msg import Time

    sec, nanosec = stamp_fields(t)
    return Time(sec=sec, nanosec=nanosec)


def stamp_fields(t):
    """Float seconds → ``(sec, nanosec)`` of its ``builtin_interfaces/Time`` (ints)."""
    sec = math.floor(t)
    return int(sec), min(int(round((t - sec) * 1e9)), 999_999_999)


def yaw_to_quaternion(yaw):
    """Return ``geometry_msgs/Quaternion`` of a rotation ``yaw`` [rad] about z."""
    from geometry_msgs.msg import Quaternion

    return Quaternion(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def quaternion_to_yaw(q):
    """Return the yaw [rad] in (-pi, pi] of a ``geometry_msgs/Quaternion``."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose_stamped_fields(msg):
    """``geometry_msgs/PoseStamped`` → ``(stamp [s], frame_id, (x, y, z), (qx, qy, qz, qw))``."""
    p, q = msg.pose.position, msg.pose.orientation
    return (stamp_to_seconds(msg.header.stamp), msg.header.frame_id, (p.x, p.y, p.z),
            (q.x, q.y, q.z, q.w))


def innovation_msg(t, nu, frame_id):
    """Return ``geometry_msgs/Vector3Stamped`` of a fusion innovation at capture time ``t`` [s].

    ``nu`` is ``(x, y, theta)`` of sample minus prediction [m, m, rad]: x and y
    go to ``vector.x`` / ``.y``, the heading to ``vector.z``.
    """
    from geometry_msgs.msg import Vector3Stamped

    msg = Vector3Stamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in nu)
    return msg
