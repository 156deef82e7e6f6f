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


#: A gap between two truth samples longer than this [s] (a stalled process) is not
#: filled with interpolated captures: the capture grid starts again at the new sample.
MAX_GAP_S = 0.25


class MocapFeed:
    """A capture clock of its own over a truth known only at the caller's instants.

    The hardware loop knows the plant's true pose at each read (100 Hz); the
    emulated system captures at ``rate_hz`` on a grid of its own, starting at
    the first truth sample. Each capture instant between two truth samples
    gets the pose interpolated between them (the plant is smooth over a
    period). Dropout windows and outlier times of the options count from the
    first capture (not from the clock's epoch), so parameters can name them.

    Parameters
    ----------
    options : MocapOptions
        ``dropouts`` and ``outlier_times`` relative to the first capture [s].
    """

    def __init__(self, options=None):
        self.options = options or MocapOptions()
        self.emulator = None
        self._last = None       # (t, pose) of the previous truth sample
        self._next = None       # the next capture instant [s]
        self._k = 0             # captures on the current grid

    def add_truth(self, t, pose):
        """Capture every grid instant in (previous truth, ``t``]; ``pose`` is at ``t`` [s].

        Parameters
        ----------
        t : float
            Instant of the truth sample [s] (the stamps' clock); earlier or equal
            ones than the previous are ignored.
        pose : sequence of 3 float
            True ``(x, y, theta)`` of ``base_link`` in ``odom`` [m, m, rad].
        """
        t, pose = float(t), tuple(float(v) for v in pose)
        if self.emulator is None:
            o = self.options
            self.emulator = MocapEmulator(dataclasses.replace(
                o, dropouts=tuple((t + a, t + b) for a, b in o.dropouts),
                outlier_times=tuple(t + x for x in o.outlier_times)))
            self._start_grid(t)
        elif t <= self._last[0]:
            return
        elif t - self._last[0] > MAX_GAP_S:
            self._start_grid(t)
        while self._next <= t:
            if self._last is None or self._next >= t:
                at = pose
            else:
                t0, p0 = self._last
                at = se2.interpolate(p0, pose, (self._next - t0) / (t - t0))
                at = (at[0], at[1], p0[2] + se2.wrap(at[2] - p0[2]))  # theta stays unwrapped
            self.emulator.capture(self._next, at)
            self._k += 1
            self._next = self._grid_t0 + self._k / self.options.rate_hz
        self._last = (t, pose)

    def _start_grid(self, t):
        self._grid_t0, self._k, self._next = t, 0, t

    def due(self, now):
        """Return the samples due by ``now`` [s]: ``(stamp, position, quaternion)``."""
        return [] if self.emulator is None else self.emulator.due(now)
