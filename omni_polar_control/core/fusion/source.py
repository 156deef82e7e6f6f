"""`MocapSource`: one motion-capture message's content in, a verdict out.

What a node hands over is plain numbers: the stamp, the frame id, the 3-D
position and quaternion, and the 6x6 covariance when the message has one.
Here the frame is checked, the pose made planar (roll, pitch, height),
moved from the marker to ``base_link``, and given to `PoseFusion`; the
verdict of each sample is counted, so diagnostics can say what was refused
and why.
"""

import collections
import math

import numpy as np

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.fusion.mocap import SampleVerdict, base_from_marker, planar

#: Rows/columns of x, y and yaw in a ROS 6x6 pose covariance (x, y, z, roll, pitch, yaw).
PLANAR_INDEX = (0, 1, 5)


class MocapSource:
    """The external pose input of the fusion.

    Parameters
    ----------
    fusion : PoseFusion
    frame : str
        The world frame the samples must be in.
    marker_offset : tuple of 3 float
        The marker set's pose in ``base_link`` [m, m, rad].
    max_tilt_rad : float
        Roll/pitch beyond which the robot is not on the floor [rad].
    max_dz_m : float
        Height change beyond which it is not on the floor [m].
    floor_z_m : float or None
        The marker's height on the floor [m]; None takes the first sample's.
    """

    def __init__(self, fusion, frame="world", marker_offset=(0.0, 0.0, 0.0),
                 max_tilt_rad=0.1, max_dz_m=0.05, floor_z_m=None):
        self.fusion = fusion
        self.frame = frame
        self.marker_offset = tuple(float(v) for v in marker_offset)
        self.max_tilt_rad = require_range("max_tilt_rad", max_tilt_rad, 0.0, math.pi,
                                          low_open=True)
        self.max_dz_m = require_range("max_dz_m", max_dz_m, 0.0, low_open=True)
        self.floor_z_m = floor_z_m
        self.counts = collections.Counter()

    def add(self, stamp, frame_id, position, quaternion, covariance=None):
        """Check and fuse one sample; return its `SampleVerdict`.

        Parameters
        ----------
        stamp : float
            Capture instant [s].
        frame_id : str
        position : sequence of 3 float
            [m] in ``frame_id``.
        quaternion : sequence of 4 float
            ``(x, y, z, w)``.
        covariance : sequence of 36 float or None
            Row-major 6x6 (x, y, z, roll, pitch, yaw); None: the configured sigmas.
        """
        verdict = self._add(stamp, frame_id, position, quaternion, covariance)
        self.counts[verdict] += 1
        return verdict

    def _add(self, stamp, frame_id, position, quaternion, covariance):
        if frame_id != self.frame:
            return SampleVerdict.WRONG_FRAME
        if not math.isfinite(stamp):
            return SampleVerdict.NON_FINITE
        marker, verdict = planar(position, quaternion, max_tilt_rad=self.max_tilt_rad,
                                 floor_z_m=self.floor_z_m, max_dz_m=self.max_dz_m)
        if marker is None:
            return verdict
        if self.floor_z_m is None:
            self.floor_z_m = float(position[2])
        cov = None
        if covariance is not None and len(covariance) == 36:
            full = np.asarray(covariance, dtype=float).reshape(6, 6)
            cov = full[np.ix_(PLANAR_INDEX, PLANAR_INDEX)]
        return self.fusion.add_sample(stamp, base_from_marker(marker, self.marker_offset), cov)
