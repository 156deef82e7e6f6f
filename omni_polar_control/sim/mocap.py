"""A motion-capture system, emulated from the plant's truth: what its ROS driver publishes.

A real system (OptiTrack, Vicon, Qualisys) captures the marker set on the
robot at 100-240 Hz and its driver publishes each pose in the ``world``
frame 5-30 ms later, stamped with the capture instant. `MocapEmulator` does
the same from the simulated plant's true pose: the caller captures at its
own rate (`capture`), and takes the samples whose publication is due
(`due`). Each sample is the marker's 3-D pose: the true base pose in
``odom`` moved into ``world`` by ``world_from_odom`` (which the fusion's
alignment must find), then by the marker's offset, at ``marker_height_m``,
with noise; dropout windows publish nothing, and outliers are displaced by
``outlier_m`` in a random direction.
"""

import dataclasses
import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.fusion import se2


@dataclasses.dataclass(frozen=True)
class MocapOptions:
    """The emulated system (units in each name).

    Attributes
    ----------
    rate_hz : float
        Captures per second (> 0).
    latency_s, latency_jitter_s : float
        Publication after capture, and its uniform spread on top [s].
    position_noise_m, heading_noise_rad : float
        1-sigma noise of each capture.
    dropouts : tuple of (float, float)
        Windows ``[start, end)`` [s] of capture time in which nothing is published.
    dropout_probability : float
        Chance that a capture outside those windows is lost anyway.
    outlier_probability : float
        Chance that a capture is displaced by ``outlier_m`` [m].
    outlier_times : tuple of float
        Capture times [s] at which the next capture is an outlier (for tests).
    world_from_odom : tuple of 3 float
        Pose of ``odom`` in ``world`` (x, y, yaw) [m, m, rad].
    marker_offset : tuple of 3 float
        The marker set's pose in ``base_link`` [m, m, rad].
    marker_height_m : float
        Height of the marker set above the floor [m].
    seed : int
    """

    rate_hz: float = 120.0
    latency_s: float = 0.02
    latency_jitter_s: float = 0.0
    position_noise_m: float = 0.0005
    heading_noise_rad: float = 0.002
    dropouts: tuple = ()
    dropout_probability: float = 0.0
    outlier_probability: float = 0.0
    outlier_times: tuple = ()
    outlier_m: float = 0.5
    world_from_odom: tuple = (0.5, -0.3, 0.3)
    marker_offset: tuple = (0.0, 0.0, 0.0)
    marker_height_m: float = 0.3
    seed: int = 0

    def __post_init__(self):
        require_range("rate_hz", self.rate_hz, 0.0, 1e4, low_open=True)
        for name in ("latency_s", "latency_jitter_s", "position_noise_m", "heading_noise_rad",
                     "outlier_m", "marker_height_m"):
            require_range(name, getattr(self, name), 0.0)
        for name in ("dropout_probability", "outlier_probability"):
            require_range(name, getattr(self, name), 0.0, 1.0)
        for name in ("world_from_odom", "marker_offset"):
            v = getattr(self, name)
            if len(v) != 3:
                raise ParameterError(name, v, "must have 3 values (x, y, yaw)")
            for i, x in enumerate(v):
                require_range(f"{name}[{i}]", x)


class MocapEmulator:
    """Captures of a true pose, published late (see module doc).

    Parameters
    ----------
    options : MocapOptions
    """

    def __init__(self, options=None):
        self.options = options or MocapOptions()
        self._rng = np.random.default_rng(self.options.seed)
        self._queue = []  # (publish time, stamp, position, quaternion), in capture order
        self._outliers = sorted(self.options.outlier_times)
        self.captured = 0
        self.dropped = 0
        self.outliers = 0

    def capture(self, t, base_in_odom):
        """Capture the true base pose ``(x, y, theta)`` in ``odom`` at ``t`` [s]."""
        o = self.options
        self.captured += 1
        lost = any(a <= t < b for a, b in o.dropouts) or self._rng.random() < o.dropout_probability
        if lost:
            self.dropped += 1
            return
        marker = se2.compose(se2.compose(o.world_from_odom, tuple(base_in_odom)), o.marker_offset)
        nx, ny = self._rng.normal(0.0, 1.0, 2) * o.position_noise_m
        x, y = marker[0] + nx, marker[1] + ny
        yaw = marker[2] + self._rng.normal(0.0, 1.0) * o.heading_noise_rad
        scheduled = bool(self._outliers) and t >= self._outliers[0]
        if scheduled:
            self._outliers.pop(0)
        if scheduled or self._rng.random() < o.outlier_probability:
            a = self._rng.uniform(-math.pi, math.pi)
            x, y = x + o.outlier_m * math.cos(a), y + o.outlier_m * math.sin(a)
            self.outliers += 1
        delay = o.latency_s + (self._rng.uniform(0.0, o.latency_jitter_s)
                               if o.latency_jitter_s else 0.0)
        quat = (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))
        self._queue.append((t + delay, t, (x, y, o.marker_height_m), quat))

    def due(self, now):
        """Return the samples due by ``now``: ``(stamp, position, quaternion)``, oldest first."""
        out = [s for s in self._queue if s[0] <= now]
        if out:
            self._queue = [s for s in self._queue if s[0] > now]
        return [s[1:] for s in sorted(out)]
