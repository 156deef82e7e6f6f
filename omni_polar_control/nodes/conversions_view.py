"""Messages for people and tools looking at the graph: paths, poses, diagnostics, joints.

The points and statuses are the core's (`omni_polar_control.core.reference.path_points`,
`omni_polar_control.core.control.health`); here they only become messages:
``nav_msgs/Path`` and ``geometry_msgs/PoseStamped`` of ``(x [m], y [m],
theta [rad])`` points, ``diagnostic_msgs/DiagnosticArray`` of `Health` statuses
and ``sensor_msgs/JointState`` of a wheel state. None of them is on the sample path.
"""

import math

from omni_polar_control.nodes.conversions_fields import seconds_to_stamp, set_stamp

#: The wheels' joint names in ``joint_states`` (wheels 1, 2, 3 of the docs).
WHEEL_JOINTS = ("wheel_1", "wheel_2", "wheel_3")


def _fill_pose(pose, point):
    x, y, theta = point
    pose.position.x, pose.position.y = float(x), float(y)
    o = pose.orientation  # a rotation theta [rad] about z
    o.z, o.w = math.sin(0.5 * theta), math.cos(0.5 * theta)


def pose_stamped_msg(t, point, frame_id):
    """Return ``geometry_msgs/PoseStamped`` of ``point`` ``(x, y, theta)`` at ``t`` [s]."""
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    _fill_pose(msg.pose, point)
    return msg


def path_msg(t, points, frame_id):
    """Return ``nav_msgs/Path`` of ``(x, y, theta)`` points, each pose stamped ``t`` [s]."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path

    msg = Path()
    stamp = seconds_to_stamp(t)
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    poses = []
    for point in points:
        p = PoseStamped()
        p.header.stamp = stamp
        p.header.frame_id = frame_id
        _fill_pose(p.pose, point)
        poses.append(p)
    msg.poses = poses
    return msg


def diagnostic_array(t, statuses):
    """Return ``diagnostic_msgs/DiagnosticArray`` at ``t`` [s].

    Parameters
    ----------
    t : float
        Stamp [s].
    statuses : iterable of (str, str, Health)
        ``(name, hardware_id, health)``: the status's name (the node's
        qualified name and what it reports on, as the other nodes name theirs).
    """
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

    arr = DiagnosticArray()
    arr.header.stamp = seconds_to_stamp(t)
    for name, hardware_id, health in statuses:
        st = DiagnosticStatus(name=name, hardware_id=hardware_id, level=bytes([int(health.level)]),
                              message=health.message)
        st.values = [KeyValue(key=k, value=str(v)) for k, v in health.values.items()]
        arr.status.append(st)
    return arr


def fill_joint_state(msg, stamp, frame_id, angle, velocity, voltage, names=WHEEL_JOINTS):
    """Fill ``sensor_msgs/JointState`` with the wheels of one reading and return it.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        Message to fill (modified in place).
    stamp : builtin_interfaces.msg.Time or conversions_fields.Stamp
        The reading's time (the counters' latch).
    frame_id : str
        Header frame (the hardware node's ``frame_id``).
    angle, velocity : sequence of 3 float
        Wheel angles [rad] and speeds [rad/s].
    voltage : sequence of 3 float
        The voltage the drives held over the reading [V], as ``effort``.
    names : sequence of 3 str
        The joints' names.
    """
    set_stamp(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    msg.name = list(names)
    msg.position = [float(v) for v in angle]
    msg.velocity = [float(v) for v in velocity]
    msg.effort = [float(v) for v in voltage]
    return msg
