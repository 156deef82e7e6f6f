"""Dead reckoning of the three-wheel platform through Eq. 2, and pose fusion.

The wheels' rim speeds are ``R omega = P(theta) [x', y', theta']`` (Eq. 1),
and ``P(theta) = P(0) Rot(-theta)`` on the planar part, so the *body* twist
``[v_x, v_y, theta']`` is ``P(0)^-1 R omega``: a constant matrix. Between two
wheel-state samples the wheel speeds are taken as constant (the counters give
only the increments), so the body twist is constant and the motion is an arc:
it is integrated exactly on SE(2), not with an Euler step::

    [dx, dy] = Rot(theta_k) V(dth) [ds_x, ds_y],
    V(a) = [[sin a / a, -(1 - cos a) / a], [(1 - cos a) / a, sin a / a]].

Covariance. Each wheel's angle increment carries the quantization of the
counter (variance ``q^2 / 12`` per reading, ``q`` = one count in rad) and a
slip term proportional to the distance it rolled (``(k_slip |dq|)^2``). These
map to the pose through the Jacobian of the step; heading uncertainty couples
into position through the usual ``F`` of the unicycle-like update. The pose
covariance so grows with distance travelled, never shrinks without an
external correction.

Fusion rule for an external pose (e.g. laser scan matching): a Kalman update
of ``[x, y, theta]`` with the correction's own covariance, the heading
innovation wrapped to (-pi, pi] so the published theta stays continuous.
"""

import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import (
    Geometry,
    cartesian_to_polar,
    p_inverse,
    polar_of_offset,
)
from omni_polar_control.core.types import floats3_or_none


def arc_chord(ds_x, ds_y, a):
    """Return ``V(a) [ds_x, ds_y]``: the chord [m] of the arc a constant body twist drives.

    In the frame of the step's start; ``(ds_x, ds_y)`` [m] is the body
    displacement and ``a`` [rad] the heading change over the step (see the module
    doc). The one SE(2) arc: `se2_step` and the plants' exact pose steps use it.
    """
    if abs(a) < 1e-9:
        # Series of sin(a)/a and (1 - cos a)/a: exact to rounding here.
        v_s, v_c = 1.0 - a * a / 6.0, 0.5 * a
    else:
        v_s, v_c = math.sin(a) / a, (1.0 - math.cos(a)) / a
    return v_s * ds_x - v_c * ds_y, v_c * ds_x + v_s * ds_y


def se2_step(x, y, theta, ds_x, ds_y, a):
    """Return the pose after the body displacement ``(ds_x, ds_y, a)``, exact on SE(2).

    The one dead-reckoning step (the odometry's and the simulator's).

    Parameters
    ----------
    x, y, theta : float
        Pose in ``odom`` before the step [m, m, rad].
    ds_x, ds_y, a : float
        Body displacement in ``base_link`` at the step's start [m, m] and the
        heading change [rad].

    Returns
    -------
    tuple of 3 float
        ``(x, y, theta)`` after the step [m, m, rad].
    """
    bx, by = arc_chord(ds_x, ds_y, a)
    c, s = math.cos(theta), math.sin(theta)
    return x + c * bx - s * by, y + s * bx + c * by, theta + a


class DeadReckoning:
    """Integrate wheel-angle increments into a pose in ``odom``.

    Parameters
    ----------
    geometry : Geometry
        Wheel distance L [m] and radius R [m].
    initial_pose : sequence of 3 float
        ``(x, y, theta)`` of ``base_link`` in ``odom`` at start [m, m, rad].
    polar_origin : sequence of 2 float
        Pole of ``(r, phi)`` in ``odom`` [m].
    count_resolution : float
        One counter step as a wheel angle [rad] (2 pi / counts per wheel turn),
        >= 0; sets the quantization variance.
    slip_fraction : float
        Standard deviation of slip as a fraction of each wheel's increment, >= 0.
    """

    def __init__(self, geometry=None, initial_pose=(0.0, 0.0, 0.0), polar_origin=(0.0, 0.0),
                 count_resolution=2.0 * math.pi / 24000.0, slip_fraction=0.01):
        self.geometry = geometry or Geometry()
        self.polar_origin = (require_finite("polar_origin[0]", polar_origin[0]),
                             require_finite("polar_origin[1]", polar_origin[1]))
        self.count_resolution = require_range("count_resolution", count_resolution, 0.0)
        self.slip_fraction = require_range("slip_fraction", slip_fraction, 0.0)
        # Body twist from wheel increments: a constant matrix (see module doc).
        self._body_from_wheels = p_inverse(0.0, self.geometry.L) * self.geometry.R
        self._wheels_rows = self._body_from_wheels.tolist()
        self._last_angles = None
        self._last_t = None
        self._pending = []  # covariance steps not taken yet: (cos, sin, dx, dy, dq) each
        self._twist = (0.0, 0.0, 0.0)  # `twist_body`
        self.set_pose(*initial_pose)

    # ------------------------------------------------------------------ state
    def set_pose(self, x, y, theta):
        """Set the pose ``(x, y, theta)`` [m, m, rad]; covariance back to zero.

        The wheel-angle baseline is kept, so the next update integrates only
        what the wheels do after this call.
        """
        # All three checked before any is set: a refused call changes nothing.
        x, y, theta = (require_finite("x", x), require_finite("y", y),
                       require_finite("theta", theta))
        self.x, self.y, self.theta = x, y, theta
        self.covariance = np.zeros((3, 3))
        self._phi = cartesian_to_polar(self.x, self.y, self.polar_origin)[1]
        self._polar_at = (math.nan, math.nan, 0.0, 0.0)  # (x, y, r, phi) of the last update

    @property
    def polar(self):
        """``(r, phi)`` [m, rad] about the polar origin, ``phi`` continuous."""
        x, y, r, phi = self._polar_at
        if x == self.x and y == self.y:  # the update's own (the sample path asks at once)
            return r, phi
        return cartesian_to_polar(self.x, self.y, self.polar_origin, self._phi)

    @property
    def twist_body(self):
        """``(v_x, v_y, w)`` of the last update, in ``base_link`` [m/s, m/s, rad/s] (3 floats)."""
        return self._twist

    @twist_body.setter
    def twist_body(self, value):
        self._twist = tuple(float(v) for v in value)

    def world_twist(self):
        """``(x', y', theta')`` in ``odom`` from the last body twist [m/s, m/s, rad/s]."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        vx, vy, w = self._twist
        return (c * vx - s * vy, s * vx + c * vy, w)

    def polar_rates(self):
        """``(r', phi', theta')`` [m/s, rad/s, rad/s] of the current motion (3 floats).

        Computed from the Cartesian twist, so it stays finite near the pole:
        within 1e-9 m of it ``r'`` is the speed and ``phi'`` is 0.
        """
        xd, yd, wd = self.world_twist()
        dx, dy = self.x - self.polar_origin[0], self.y - self.polar_origin[1]
        r2 = dx * dx + dy * dy
        if r2 < 1e-18:
            return (math.hypot(xd, yd), 0.0, wd)
        r = math.sqrt(r2)
        return ((dx * xd + dy * yd) / r, (dx * yd - dy * xd) / r2, wd)

    # ----------------------------------------------------------------- update
    def update(self, wheel_angles, t):
        """Integrate the wheels' motion since the previous call.

        Parameters
        ----------
        wheel_angles : array_like, shape (3,)
            Accumulated wheel angles [rad] (unwrapped, from the counters).
        t : float
            Time of the reading [s]; used for the twist only.

        Returns
        -------
        tuple of 3 float
            The pose ``(x, y, theta)`` [m, m, rad] (`pose` as an array).
        """
        # Plain floats, once per sample on the way to the pose: numpy's calls on 3 values
        # cost more than the arithmetic (the matrix product written out).
        q = floats3_or_none(wheel_angles)  # a copy: callers reuse their arrays
        if q is None or not (math.isfinite(q[0]) and math.isfinite(q[1]) and math.isfinite(q[2])):
            raise ParameterError("wheel_angles", wheel_angles, "must be 3 finite angles")
        t = require_finite("t", t)
        if self._last_angles is None:
            self._last_angles, self._last_t = q, t
            return self.x, self.y, self.theta
        last = self._last_angles
        dq = [q[0] - last[0], q[1] - last[1], q[2] - last[2]]
        dt = t - self._last_t
        self._last_angles, self._last_t = q, t
        ds = [m[0] * dq[0] + m[1] * dq[1] + m[2] * dq[2]  # body displacement [m, m, rad]
              for m in self._wheels_rows]
        self._integrate(ds, dq)
        if dt > 0.0:
            self._twist = (ds[0] / dt, ds[1] / dt, ds[2] / dt)
        return self.x, self.y, self.theta

    def _integrate(self, ds, dq):
        x0, y0, th0 = self.x, self.y, self.theta
        self.x, self.y, self.theta = se2_step(x0, y0, th0, ds[0], ds[1], ds[2])
        # The covariance step is taken when the covariance is next read (`covariance`):
        # the pose goes out first on the sample path, the odom message with it after.
        self._pending.append((th0, self.x - x0, self.y - y0, dq))
        if len(self._pending) >= 64:  # nobody reads it: keep the backlog bounded
            self.covariance  # noqa: B018 - reading takes the steps
        # Track phi every step so it stays on the continuous branch.
        # x, y and phi are finite here (update checked the angles): no checks again.
        origin = self.polar_origin
        r, self._phi = polar_of_offset(self.x - origin[0], self.y - origin[1], self._phi)
        self._polar_at = (self.x, self.y, r, self._phi)

    @property
    def covariance(self):
        """Covariance (3, 3) of ``[x, y, theta]`` [m², m·rad, rad²]."""
        for theta, dx, dy, dq in self._pending:
            c, s = math.cos(theta), math.sin(theta)
            # F couples heading error into position; G maps wheel noise.
            f = np.array([[1.0, 0.0, -dy], [0.0, 1.0, dx], [0.0, 0.0, 1.0]])
            rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            g = rot @ self._body_from_wheels
            q_var = self.count_resolution ** 2 / 6.0 + (self.slip_fraction * np.asarray(dq)) ** 2
            self._covariance = f @ self._covariance @ f.T + g @ np.diag(q_var) @ g.T
        self._pending.clear()
        return self._covariance

    @covariance.setter
    def covariance(self, value):
        self._pending.clear()
        self._covariance = value

    @property
    def pose(self):
        """``[x, y, theta]`` [m, m, rad] in ``odom``, theta continuous."""
        return np.array([self.x, self.y, self.theta])

    def correct(self, x, y, theta, covariance):
        """Fuse an external pose measurement (Kalman update, see module doc).

        Parameters
        ----------
        x, y, theta : float
            Measured pose in ``odom`` [m, m, rad] (theta any branch).
        covariance : array_like, shape (3, 3)
            Its covariance [m², m·rad, rad²]; must be symmetric positive definite.

        Returns
        -------
        numpy.ndarray, shape (3,)
            The corrected pose.
        """
        meas = np.array([require_finite("x", x), require_finite("y", y),
                         require_finite("theta", theta)])
        r_m = np.asarray(covariance, dtype=float)
        if r_m.shape != (3, 3) or not np.all(np.isfinite(r_m)):
            raise ParameterError("covariance", covariance, "must be a finite 3x3 matrix")
        s = self.covariance + r_m
        try:
            np.linalg.cholesky(0.5 * (r_m + r_m.T))
            gain = self.covariance @ np.linalg.inv(s)
        except np.linalg.LinAlgError:
            raise ParameterError("covariance", covariance,
                                 "must be positive definite") from None
        innov = meas - self.pose
        innov[2] = math.remainder(innov[2], 2.0 * math.pi)
        dx = gain @ innov
        self.x += dx[0]
        self.y += dx[1]
        self.theta += dx[2]
        self._phi = cartesian_to_polar(self.x, self.y, self.polar_origin, self._phi)[1]
        self.covariance = (np.eye(3) - gain) @ self.covariance
        return self.pose
