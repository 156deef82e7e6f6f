"""The trajectory node's ``mode: velocity``: cmd_vel teleop through the same law.

A mixin of `omni_polar_control.nodes.trajectory_node.TrajectoryNode` (as
`trajectory_view` is). It subscribes ``cmd_vel`` (relative: ``/NAME/cmd_vel``
under a namespace; ``geometry_msgs/TwistStamped``, or ``Twist`` with
``cmd_vel_stamped`` false) and hands each command to the running reference
when that is a `VelocityReference`
(`omni_polar_control.core.reference.velocity_reference`: the integration,
limits, timeout and anchoring are there); in the other modes commands are
ignored. A refused command (not finite, beyond ``cmd_vel_bound``, another
frame) is named in a warning, at most one a second, and stops the reference.
"""

from omni_polar_control.core.reference.velocity_reference import (
    VelocityLimits,
    VelocityReference,
    anchor_of,
)
from omni_polar_control.nodes.conversions_teleop import twist_command
from omni_polar_control.nodes.ros_params import Param

VELOCITY_NAME = "velocity (cmd_vel)"
_LIM = VelocityLimits()   # one default per value: the rows take the core's

PARAMS = (
    Param("cmd_vel_stamped", True, "cmd_vel is geometry_msgs/TwistStamped (Jazzy); false: "
          "plain Twist", "-", read_only=True),
    Param("base_frame", "base_link", "frame a stamped cmd_vel must be in (or empty)", "-",
          read_only=True),
    Param("max_linear_speed", _LIM.max_linear_speed,
          "velocity mode: planar speed limit of the reference", "m/s", 1e-3, 5.0),
    Param("max_yaw_rate", _LIM.max_yaw_rate,
          "velocity mode: yaw rate limit of the reference", "rad/s", 1e-3, 20.0),
    Param("max_linear_accel", _LIM.max_linear_accel, "velocity mode: planar acceleration "
          "limit (0.5 saturated the demo robot's 24 V drives)", "m/s^2", 1e-3, 20.0),
    Param("max_yaw_accel", _LIM.max_yaw_accel, "velocity mode: yaw acceleration limit",
          "rad/s^2", 1e-3, 100.0),
    Param("cmd_vel_timeout_s", _LIM.timeout_s, "velocity mode: no cmd_vel this long, the "
          "reference decelerates to rest and holds", "s", 0.01, 10.0),
    Param("cmd_vel_bound", _LIM.command_bound, "velocity mode: a cmd_vel component beyond "
          "+-this is refused (m/s or rad/s; within it, clipped to the limits)", "m/s, rad/s",
          1e-3, 1e3),
)


def limits_of(p):
    """Return the `VelocityLimits` of the parameter values ``p`` (a dict)."""
    return VelocityLimits(p["max_linear_speed"], p["max_yaw_rate"], p["max_linear_accel"],
                          p["max_yaw_accel"], p["cmd_vel_timeout_s"], p["cmd_vel_bound"])


def velocity_reference(p, clock, base_of):
    """Return ``(VelocityReference, name)`` for ``p``; it anchors on ``base_of()``'s time base."""
    return VelocityReference(limits_of(p), clock, lambda: anchor_of(base_of()),
                             lambda: base_of().pose_z), VELOCITY_NAME


class Teleop:
    """The ``cmd_vel`` subscription of the trajectory node."""

    def create_teleop(self):
        """Subscribe ``cmd_vel`` (its type by ``cmd_vel_stamped``)."""
        from geometry_msgs.msg import Twist, TwistStamped

        kind = TwistStamped if self.params["cmd_vel_stamped"] else Twist
        self.create_subscription(kind, "cmd_vel", self.on_cmd_vel, 10)

    def on_cmd_vel(self, msg):
        """Hand a command to a velocity reference; warn (throttled) when it is refused."""
        ref = self.base.reference
        if not isinstance(ref, VelocityReference):
            return
        command, why = twist_command(msg, self.params["base_frame"])
        if command is not None:
            why = ref.command(command)
        else:
            ref.refuse()
        if why is not None:
            self.get_logger().warning(f"cmd_vel refused, the reference stops: {why}",
                                      throttle_duration_sec=1.0)
