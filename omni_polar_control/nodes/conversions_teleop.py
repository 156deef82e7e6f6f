"""``cmd_vel`` messages to the core's body-frame command (`core.reference.velocity_reference`).

``geometry_msgs/TwistStamped`` (Jazzy's convention, its frame ``base_link`` or
empty) or plain ``geometry_msgs/Twist``: ``linear.x`` forward, ``linear.y``
to the left [m/s], ``angular.z`` yaw [rad/s]. The other three components
(``linear.z``, ``angular.x``, ``angular.y``) mean nothing to a planar robot
and are ignored.
"""


def twist_command(msg, base_frame):
    """Return ``((v_x, v_y, w), None)`` of a cmd_vel message, or ``(None, why)``.

    Parameters
    ----------
    msg : geometry_msgs.msg.TwistStamped or geometry_msgs.msg.Twist
    base_frame : str
        The frame a stamped twist must be in (an empty ``frame_id`` is taken as it).
    """
    twist = msg
    header = getattr(msg, "header", None)
    if header is not None:
        if header.frame_id not in ("", base_frame):
            return None, f"its frame is {header.frame_id!r}, not {base_frame!r}"
        twist = msg.twist
    return (twist.linear.x, twist.linear.y, twist.angular.z), None
