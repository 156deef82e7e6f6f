"""The odometry node's motion-capture fusion: ``mocap/pose`` in, ``odometry/fused`` and TF out.

With ``fusion.enabled`` the odometry node subscribes ``mocap/pose``
(geometry_msgs/PoseStamped, the marker set's pose in the motion-capture
``fusion.frame``, stamped with its capture instant) and hands every odometry
pose and every sample to the ROS-free core (`omni_polar_control.core.fusion`:
`MocapSource` checks the frame, tilt and height and removes the marker
offset, `PoseFusion` is the SE(2) filter with the samples applied at their
own stamps and a Mahalanobis gate). ``odom`` stays the wheel odometry,
continuous (REP-105); what the fusion adds is the ``map -> odom`` transform
(``map`` is the motion-capture world), broadcast on /tf at each odometry
sample once the alignment is known, and the fused pose of ``base_link`` in
``map`` as nav_msgs/Odometry on ``odometry/fused``.

The alignment (``world -> odom``) is given (``fusion.alignment_given`` with
``fusion.world_from_odom``) or taken from the first ``fusion.alignment_samples``
samples that agree within ``fusion.alignment_tolerance_m`` (the robot must
stand still meanwhile; a move starts the count again). ``~/set_pose`` and
``pose_correction`` move ``odom``; the fusion keeps its estimate in ``map``
(`PoseFusion.rebase`): ``map -> odom`` takes the jump, the fused pose does not.

For the controller (``pose_source: fused``) the fused pose goes out, once
aligned, as a second ``PolarPose`` on ``fused/polar_pose`` (and to
``fused_sinks`` in one process): the raw pose's stamp, cycle, rates and
wheel state, with ``(r, phi, theta)`` of the fused pose in ``odom``'s
coordinates (`PoseFusion.fused_in_odom`: equal to the odometry at the
alignment, departing from it only by the corrections), so the law's
references stay in ``odom`` and sample-triggered stepping works as on the
raw pose. That is on the sample path: `FusionLink.on_pose`, right after the
raw pose is out (the filter's odometry step and the fused pose: about 7 us
of Python, plus the second pose's publish), only with ``fusion.enabled``.
``odometry/fused`` and the TF are monitoring (`FusionLink.on_odometry`), as is
``fused/innovation`` (geometry_msgs/Vector3Stamped, stamped with each accepted
sample's capture instant, in ``map``): the sample minus the filter's prediction,
x and y [m] and the heading in ``z`` [rad].
"""

import math

from omni_polar_control.core.fusion.filter import FusionConfig, PoseFusion
from omni_polar_control.core.fusion.mocap import SampleVerdict, WorldAlignment
from omni_polar_control.core.fusion.source import MocapSource
from omni_polar_control.core.kinematics import cartesian_to_polar, unwrap_near
from omni_polar_control.core.params.param_table import Param
from omni_polar_control.nodes import conversions as conv
from omni_polar_control.nodes import wire
from omni_polar_control.nodes.conversions_fields import innovation_msg, pose_stamped_fields

#: The fusion's rows of the odometry node's table (all applied at start: read-only).
FUSION = (
    Param("fusion.enabled", False, "fuse mocap/pose (motion capture) with the odometry: "
          "publish odometry/fused and TF map -> odom", "-", read_only=True),
    Param("fusion.frame", "world", "frame mocap/pose must be in (others are refused)", "-",
          read_only=True),
    Param("fusion.map_frame", "map", "frame of odometry/fused, parent of odom on /tf", "-",
          read_only=True),
    Param("fusion.marker_offset", [0.0, 0.0, 0.0], "pose (x, y, yaw) of the marker set in "
          "base_link", "m, m, rad", -10.0, 10.0, True, length=3),
    Param("fusion.alignment_given", False, "take fusion.world_from_odom as the alignment "
          "instead of the first samples at rest", "-", read_only=True),
    Param("fusion.world_from_odom", [0.0, 0.0, 0.0], "pose (x, y, yaw) of odom in the "
          "world when fusion.alignment_given", "m, m, rad", -1e4, 1e4, True, length=3),
    Param("fusion.alignment_samples", 50, "samples at rest averaged for the alignment", "-",
          1, 100000, True),
    Param("fusion.alignment_tolerance_m", 0.005, "largest departure of one alignment "
          "sample from their mean (beyond: the count starts again)", "m", 1e-6, 1.0, True),
    Param("fusion.position_sigma_m", 0.0005, "1-sigma position noise of a sample", "m",
          1e-6, 1.0, True),
    Param("fusion.heading_sigma_rad", 0.002, "1-sigma heading noise of a sample", "rad",
          1e-6, 1.0, True),
    Param("fusion.gate_chi2", 16.27, "Mahalanobis gate on the 3-D innovation (16.27: "
          "99.9 %); beyond it a sample is an outlier", "-", 0.1, 1e9, True),
    Param("fusion.max_step_m", 0.0005, "largest move of the published correction per "
          "odometry sample", "m", 1e-6, 1.0, True),
    Param("fusion.max_step_rad", 0.001, "largest turn of the published correction per "
          "odometry sample", "rad", 1e-6, 1.0, True),
    Param("fusion.latency_compensation", True, "apply each sample at its capture stamp "
          "(true) or as captured at its arrival, the newest odometry (false: the latency "
          "becomes error; for comparison)", "-", read_only=True),
    Param("fusion.max_tilt_rad", 0.1, "roll/pitch beyond which a sample is refused (not "
          "on the floor)", "rad", 1e-3, 3.0, True),
    Param("fusion.max_dz_m", 0.05, "height change beyond which a sample is refused", "m",
          1e-4, 10.0, True),
)
NAMES = tuple(p.name for p in FUSION)


def make_fusion(values):
    """Return the `MocapSource` (with its `PoseFusion`) of the ``fusion.*`` values.

    Raises `ParameterError` naming the value refused.
    """
    v = values
    config = FusionConfig(position_sigma_m=v["fusion.position_sigma_m"],
                          heading_sigma_rad=v["fusion.heading_sigma_rad"],
                          gate_chi2=v["fusion.gate_chi2"], max_step_m=v["fusion.max_step_m"],
                          max_step_rad=v["fusion.max_step_rad"],
                          compensate_latency=bool(v["fusion.latency_compensation"]))
    given = tuple(v["fusion.world_from_odom"]) if v["fusion.alignment_given"] else None
    alignment = WorldAlignment(count=v["fusion.alignment_samples"],
                               tolerance_m=v["fusion.alignment_tolerance_m"], given=given)
    fusion = PoseFusion(config, alignment)
    return MocapSource(fusion, frame=v["fusion.frame"],
                       marker_offset=tuple(v["fusion.marker_offset"]),
                       max_tilt_rad=v["fusion.max_tilt_rad"], max_dz_m=v["fusion.max_dz_m"])


class FusionLink:
    """The fusion's subscription, publications and counts in the odometry node.

    Parameters
    ----------
    node : rclpy.node.Node
        The odometry node (its ``fusion.*`` parameters declared).
    tf : tf2_ros.TransformBroadcaster or None
        The node's broadcaster (None: no /tf, ``odometry/fused`` alone).
    odom_frame, base_frame : str
    """

    def __init__(self, node, tf, odom_frame, base_frame):
        from geometry_msgs.msg import PoseStamped, Vector3Stamped
        from nav_msgs.msg import Odometry

        from omni_polar_msgs.msg import PolarPose

        values = {n: node.get_parameter(n).value for n in NAMES}
        self.source = make_fusion(values)
        self.fusion = self.source.fusion
        self.map_frame = values["fusion.map_frame"]
        self.odom_frame, self.base_frame = odom_frame, base_frame
        self.tf = tf
        self._log = node.get_logger()
        self._aligned_said = False
        self.fused_sinks = []  # bringup --single-process: the controller's, with pose_source fused
        self.pub = node.create_publisher(Odometry, "odometry/fused", 10)
        self.polar_pub = node.create_publisher(PolarPose, "fused/polar_pose", 10)
        self.innovation_pub = node.create_publisher(Vector3Stamped, "fused/innovation", 10)
        self.sub = node.create_subscription(PoseStamped, "mocap/pose", self.on_mocap, 50)

    def on_mocap(self, msg):
        """Check and fuse one motion-capture sample."""
        verdict = self.source.add(*pose_stamped_fields(msg))
        if verdict is SampleVerdict.ACCEPTED and self.fusion.last_innovation is not None:
            t, nu = self.fusion.last_innovation
            self.innovation_pub.publish(innovation_msg(t, nu, self.map_frame))
        if verdict is SampleVerdict.OUTLIER:
            self._log.warn(f"mocap sample refused by the gate (d^2 = "
                           f"{self.fusion.last_distance2:.1f})", throttle_duration_sec=1.0)

    def on_pose(self, sample, pose, z, rates, origin, frame_id):
        """Add one odometry pose; once aligned, hand on the fused polar pose (module doc).

        Parameters
        ----------
        sample : conversions.WheelSample
            The wheel state the pose came from (stamp, cycle, speeds, faults).
        pose : sequence of 3 float
            ``(x, y, theta)`` of ``base_link`` in ``odom`` [m, m, rad].
        z, rates : sequence of 3 float
            The raw polar pose ``(r, phi, theta)`` [m, rad, rad] and its rates.
        origin : sequence of 2 float
            The polar coordinates' pole in ``odom`` [m].
        frame_id : str
            The pose's frame (``odom``).
        """
        self.fusion.add_odometry(sample.t, pose)
        f = self.fusion.fused_in_odom()
        if f is None:
            return
        r, phi = cartesian_to_polar(f[0], f[1], origin, z[1])
        zf = (float(r), float(phi), float(unwrap_near(f[2], z[2])))
        if self.fused_sinks:
            out = conv.PoseSample(sample.t, zf, rates, frame_id, sample.cycle, sample.stamp,
                                  sample.velocity, sample.faults)
            for sink in self.fused_sinks:
                sink(out)
        self.polar_pub.publish(wire.pose_bytes(sample.stamp, frame_id, sample.cycle, zf, rates,
                                               f[:2], sample.velocity, sample.faults))

    def on_odometry(self, t, body_twist):
        """Publish the fused pose and ``map -> odom`` of the newest odometry, once aligned.

        Parameters
        ----------
        t : float
            The wheel state's stamp [s] (the pose `on_pose` took last).
        body_twist : sequence of 3 float
            ``(v_x, v_y, w)`` in ``base_link`` [m/s, m/s, rad/s] (the fused pose's too).
        """
        correction = self.fusion.correction()
        if correction is None:
            return
        if not self._aligned_said:
            self._aligned_said = True
            x, y, yaw = self.fusion.alignment.transform
            self._log.info(f"mocap aligned: odom at ({x:.4f} m, {y:.4f} m, {yaw:.4f} rad) "
                           f"in {self.map_frame}")
        self.pub.publish(wire.odometry_bytes(t, self.fusion.fused(), body_twist,
                                             self.fusion.covariance(), self.map_frame,
                                             self.base_frame))
        if self.tf is not None:
            self.tf.sendTransform(conv.transform_msg(t, correction, self.map_frame,
                                                     self.odom_frame))

    def diagnostic_values(self):
        """Return ``{key: text}`` of the fusion's state and its counts by verdict."""
        c = self.source.counts
        vals = {"mocap_aligned": str(self.fusion.aligned),
                "mocap_alignment_restarts": str(self.fusion.alignment.restarts),
                "mocap_samples": str(sum(c.values())),
                "mocap_outliers": str(c[SampleVerdict.OUTLIER])}
        vals.update({f"mocap_{v.name.lower()}": str(c[v]) for v in SampleVerdict
                     if v is not SampleVerdict.OUTLIER})
        d2 = self.fusion.last_distance2
        vals["mocap_last_distance2"] = f"{d2:.2f}" if math.isfinite(d2) else "nan"
        return vals

    def level_warn(self):
        """Return True while the fusion is not aligned (outliers are counted, not warned)."""
        return not self.fusion.aligned
