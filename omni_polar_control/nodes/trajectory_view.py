"""The trajectory node's outputs for people and tools: paths, desired pose, ``/diagnostics``.

A mixin of `omni_polar_control.nodes.trajectory_node.TrajectoryNode` (as
`omni_polar_hw.hw_services` is of the hardware node), none of it on the
sample path. All in the reference's ``frame_id`` (``odom``, ``NAME/odom``
under a namespace), about the pole ``polar_origin`` (the odometry's):

- ``reference_path`` (nav_msgs/Path, transient-local: a viewer started later
  gets it): the reference's curve, one turn of φ
  (`omni_polar_control.core.reference.path_points.reference_points`),
  published at start and again whenever the reference changes (a new
  scenario or curve parameters);
- ``desired_pose`` (geometry_msgs/PoseStamped): z_d of each published sample;
- ``travelled_path`` (nav_msgs/Path): the robot's poses, one kept each
  ``travelled_path_spacing_m``, the newest ``travelled_path_max_points``
  (`path_points.PathDecimator`), published every ``travelled_path_period_s``
  when it grew. The poses are the odometry's, as each ``controller_state``
  carries the one its cycle stepped on: a subscriber of ``odom`` here would
  wake this process at every sample (why the rejoin takes its pose there too);
- ``/diagnostics``: `omni_polar_control.core.reference.status.reference_health`
  every `omni_polar_control.core.control.health.PERIOD_S`.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from omni_polar_control.core.control.health import PERIOD_S
from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.reference.path_points import (
    PathDecimator,
    polar_to_xy,
    reference_points,
)
from omni_polar_control.core.reference.status import reference_health
from omni_polar_control.core.types import HoldReason
from omni_polar_control.nodes import conversions_view as view
from omni_polar_control.nodes.ros_params import Param

PARAMS = (
    Param("polar_origin", [0.0, 0.0], "pole (x, y) of the polar coordinates in odom, as the "
          "odometry_node's: where reference_path, desired_pose and travelled_path are drawn",
          "m", -1e4, 1e4, True, length=2),
    Param("reference_path_spacing_m", 0.005, "largest step between reference_path's points "
          "along the curve", "m", 1e-4, 10.0, True),
    Param("reference_path_max_points", 2000, "reference_path has at most this many points "
          "(a long curve gets them spaced wider)", "-", 2, 100000, True),
    Param("travelled_path_spacing_m", 0.01, "travelled_path keeps a pose each time the robot "
          "moved this far from the last one kept", "m", 1e-4, 10.0, True),
    Param("travelled_path_max_points", 1000, "travelled_path keeps the newest this many poses "
          "(each message carries them all: about 14 ms of this node's CPU per 1000)",
          "-", 2, 100000, True),
    Param("travelled_path_period_s", 1.0, "travelled_path period (published when it grew)",
          "s", 0.05, 60.0, True),
)


class ReferenceView:
    """The paths, the desired pose and the diagnostics of the trajectory node."""

    def create_view(self):
        """Create the publishers and timers; publish ``reference_path`` once."""
        p = self.params
        self._origin = tuple(p["polar_origin"])
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.pub_ref_path = self.create_publisher(Path, "reference_path", latched)
        self.pub_desired = self.create_publisher(PoseStamped, "desired_pose", 10)
        self.pub_travelled = self.create_publisher(Path, "travelled_path", 10)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.travelled = PathDecimator(p["travelled_path_spacing_m"],
                                       p["travelled_path_max_points"])
        self.hold_reason = HoldReason.NONE  # the controller's, from its last state
        self.publish_reference_path()
        self.create_timer(p["travelled_path_period_s"], self.publish_travelled_path)
        self.create_timer(PERIOD_S, self.publish_diagnostics)

    def publish_reference_path(self):
        """Publish the reference's curve on ``reference_path``; the travelled path restarts."""
        p = self.params
        try:
            points = reference_points(self.base.reference, p["reference_path_spacing_m"],
                                      p["reference_path_max_points"], self._origin)
        except OmniPolarError as exc:  # a curve the reference runs on, not over a whole turn
            self.get_logger().warning(f"reference_path is empty: {exc}")
            points = []
        self.pub_ref_path.publish(view.path_msg(self._now(), points, p["frame_id"]))
        self.travelled.clear()

    def publish_desired_pose(self, t, sample):
        """Publish z_d of ``sample`` on ``desired_pose``, stamped ``t`` [s]."""
        self.pub_desired.publish(view.pose_stamped_msg(
            t, polar_to_xy(sample.z_d, self._origin), self.params["frame_id"]))

    def view_state(self, pose, hold_reason):
        """Take a controller state's pose (``(stamp, z)`` or None) and hold reason."""
        self.hold_reason = hold_reason
        if pose is not None:
            self.travelled.add(*polar_to_xy(pose[1], self._origin))

    def publish_travelled_path(self):
        """Publish ``travelled_path`` if a pose was kept since the last time."""
        if self.travelled.take_changed():
            self.pub_travelled.publish(view.path_msg(self._now(), self.travelled.points,
                                                     self.params["frame_id"]))

    def publish_diagnostics(self):
        """Publish the time base's status on ``/diagnostics``."""
        # /diagnostics is shared by every robot of the domain: the name says whose.
        name = f"{self.get_fully_qualified_name().lstrip('/')}: reference"
        health = reference_health(self.base, self.hold_reason)
        self.pub_diag.publish(view.diagnostic_array(self._now(), [(name, "omni_polar", health)]))
