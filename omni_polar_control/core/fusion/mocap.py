"""One motion-capture sample made planar, the marker offset, and the world alignment.

A motion-capture driver publishes the pose of a rigid body (the marker set on
the robot) in its ``world`` frame, stamped with the capture instant. The
robot moves on the floor, so only ``(x, y, yaw)`` of that pose is used; roll,
pitch and height are checked first. Beyond their bounds the robot is not on
the floor (lifted, tipped, or the marker set was confused with another), and
the sample is refused with its reason (`SampleVerdict`).
"""

import enum
import math

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.fusion import se2


class SampleVerdict(enum.IntEnum):
    """What became of one external pose sample (the filter counts each)."""

    ACCEPTED = 0
    NON_FINITE = 1     # a NaN or infinite number, or a zero quaternion
    TILTED = 2         # roll/pitch beyond the bound: not standing on the floor
    OFF_FLOOR = 3      # height away from the floor's by more than the bound
    WRONG_FRAME = 4    # not in the configured world frame
    STALE = 5          # older than the filter's history, or than the last one applied
    FUTURE = 6         # stamped after the newest odometry by more than the tolerance
    OUTLIER = 7        # refused by the Mahalanobis gate
    ALIGNING = 8       # taken for the world -> odom alignment, not fused


def planar(position, quaternion, *, max_tilt_rad, floor_z_m, max_dz_m):
    """Return ``((x, y, yaw), verdict)`` of a 3-D pose, or ``(None, verdict)`` if refused.

    Parameters
    ----------
    position : sequence of 3 float
        ``(x, y, z)`` [m] in the world frame.
    quaternion : sequence of 4 float
        ``(x, y, z, w)``, normalized here (a driver's rounding is allowed).
    max_tilt_rad : float
        Largest angle between the body's z axis and the world's [rad].
    floor_z_m : float or None
        Height of the marker when the robot stands on the floor [m]; None
        skips the height check (not known yet).
    max_dz_m : float
        Largest departure from ``floor_z_m`` [m].
    """
    vals = (*position, *quaternion)
    if len(position) != 3 or len(quaternion) != 4 or not all(map(math.isfinite, vals)):
        return None, SampleVerdict.NON_FINITE
    qx, qy, qz, qw = quaternion
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    if n < 1e-9:
        return None, SampleVerdict.NON_FINITE
    qx, qy, qz, qw = qx / n, qy / n, qz / n, qw / n
    # The body z axis's world z component is 1 - 2 (qx^2 + qy^2): cos(tilt).
    cos_tilt = max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))
    if math.acos(cos_tilt) > max_tilt_rad:
        return None, SampleVerdict.TILTED
    if floor_z_m is not None and abs(position[2] - floor_z_m) > max_dz_m:
        return None, SampleVerdict.OFF_FLOOR
    yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
    return (float(position[0]), float(position[1]), yaw), SampleVerdict.ACCEPTED


def base_from_marker(marker, offset):
    """Return the pose of ``base_link`` given the marker's pose and its offset.

    Parameters
    ----------
    marker : tuple of 3 float
        The marker set's planar pose in the world [m, m, rad].
    offset : tuple of 3 float
        The marker's pose in ``base_link`` ``(x, y, yaw)`` [m, m, rad].
    """
    return se2.compose(marker, se2.inverse(offset))


class WorldAlignment:
    """The ``world -> odom`` transform, given or taken from samples at rest.

    Each sample pairs the base pose seen in ``world`` with the odometry's pose
    at the same instant; their ``world ⊕ odom^-1`` is one reading of the
    transform. `add` collects ``count`` readings that agree within
    ``tolerance`` and then fixes the mean. A reading off the running mean (the
    robot moved, or a bad sample) starts the collection again.

    Parameters
    ----------
    count : int
        Readings averaged (>= 1).
    tolerance_m, tolerance_rad : float
        Largest departure of one reading from their mean [m], [rad].
    given : tuple of 3 float or None
        A known transform; then no samples are needed.
    """

    def __init__(self, count=50, tolerance_m=0.005, tolerance_rad=0.01, given=None):
        self.count = int(require_range("alignment_samples", count, 1))
        self.tolerance_m = require_range("alignment_tolerance_m", tolerance_m, 0.0, low_open=True)
        self.tolerance_rad = require_range("alignment_tolerance_rad", tolerance_rad, 0.0,
                                           low_open=True)
        self.transform = None if given is None else tuple(float(v) for v in given)
        self.restarts = 0
        self._readings = []

    @property
    def done(self):
        """True once the transform is known."""
        return self.transform is not None

    def add(self, base_in_world, odom_pose):
        """Add one reading; return True when the transform has just become known."""
        if self.done:
            return False
        reading = se2.compose(base_in_world, se2.inverse(odom_pose))
        if self._readings:
            mean = self._mean()
            dist = math.hypot(reading[0] - mean[0], reading[1] - mean[1])
            if dist > self.tolerance_m or abs(se2.wrap(reading[2] - mean[2])) > self.tolerance_rad:
                self._readings = []
                self.restarts += 1
        self._readings.append(reading)
        if len(self._readings) >= self.count:
            self.transform = self._mean()
            self._readings = []
            return True
        return False

    def _mean(self):
        n = len(self._readings)
        x = sum(r[0] for r in self._readings) / n
        y = sum(r[1] for r in self._readings) / n
        s = sum(math.sin(r[2]) for r in self._readings)
        c = sum(math.cos(r[2]) for r in self._readings)
        return (x, y, math.atan2(s, c))
