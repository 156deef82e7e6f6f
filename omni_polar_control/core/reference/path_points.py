"""Points to look at: a reference's curve, its desired pose and the travelled path (no ROS).

The trajectory node publishes these as ``nav_msgs/Path`` and
``geometry_msgs/PoseStamped`` in the odometry's frame; here they are plain
``(x [m], y [m], theta [rad])`` tuples, so what the viewer draws is computed
and tested without ROS.

- `reference_points`: the reference's curve ``r = f(φ)`` from its φ₀, in
  the direction it runs, over as many turns of φ as f takes to repeat
  (`turns_to_close`: three for the rose ``cos(φ/3)``; one if it does not
  within `MAX_TURNS`), so a closed curve is drawn whole, as
  points in equal steps of length along the curve, at most ``spacing_m``
  apart, each exactly on it
  (``r = f(φ)`` at its own φ), with the heading the reference asks for
  there (held θ_d, or Eq. 42's tangent heading). A regulation reference is
  its goal, one point.
- `polar_to_xy`: a polar pose ``(r, φ, θ)`` about the pole ``origin`` as
  ``(x, y, θ)`` (the odometry's ``polar_origin``).
- `PathDecimator`: the travelled path, a point kept each time the robot has
  moved ``spacing_m`` from the last one kept, at most ``max_points`` (the
  oldest dropped).
"""

import collections
import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.reference.references import ThetaMode

#: Angles evaluated to measure the curve's length before it is sampled.
LENGTH_SAMPLES = 4096
#: At most this many turns of φ are drawn (`turns_to_close`).
MAX_TURNS = 8


def _f(curve, phi):
    return np.asarray(curve.evaluate(phi)[0], dtype=float) * np.ones_like(phi)


def turns_to_close(curve, phi0=0.0):
    """Return the fewest turns n (1..`MAX_TURNS`) with f(φ + 2πn) = f(φ), else 1.

    Judged on 257 angles of one turn from ``phi0`` [rad], to 1e-9 of the
    largest |f|; non-finite values: 1.
    """
    phi = phi0 + np.linspace(0.0, 2.0 * math.pi, 257)
    f0 = _f(curve, phi)
    if not np.all(np.isfinite(f0)):
        return 1
    tol = 1e-9 * max(1.0, float(np.max(np.abs(f0))))
    for n in range(1, MAX_TURNS + 1):
        fn = _f(curve, phi + 2.0 * math.pi * n)
        if np.all(np.isfinite(fn)) and float(np.max(np.abs(fn - f0))) <= tol:
            return n
    return 1


def polar_to_xy(z, origin=(0.0, 0.0)):
    """Return ``(x [m], y [m], theta [rad])`` of the polar pose ``z`` about ``origin``.

    Parameters
    ----------
    z : sequence of 3 float
        ``(r [m], phi [rad], theta [rad])``.
    origin : sequence of 2 float
        The pole ``(x, y)`` [m] in the frame of the result.
    """
    r, phi, theta = float(z[0]), float(z[1]), float(z[2])
    return (origin[0] + r * math.cos(phi), origin[1] + r * math.sin(phi), theta)


def _unwrapped(reference):
    """Return the reference a `StartRamp` (or any ``.reference`` wrapper) wraps."""
    while getattr(reference, "reference", None) is not None:
        reference = reference.reference
    return reference


def _direction(ref):
    """Return +1 or -1: the sign φ_d runs in (+1 when it does not move)."""
    for name in ("omega", "phi_dot", "v_d"):
        rate = getattr(ref, name, None)
        if rate is not None and rate != 0.0:
            return 1.0 if rate > 0.0 else -1.0
    return 1.0


def curve_points(curve, phi0, span, spacing_m, max_points, origin=(0.0, 0.0),
                 theta_mode=ThetaMode.FIXED, theta_d=math.pi / 2):
    """Sample ``r = f(φ)`` for φ from ``phi0`` over ``span`` as ``(x, y, theta)`` points.

    Parameters
    ----------
    curve : object
        With ``evaluate(phi)`` on arrays returning ``(f, f', f'')`` [m, m/rad, m/rad²].
    phi0 : float
        First angle [rad].
    span : float
        Angle covered [rad], either sign; the last point is at ``phi0 + span``.
    spacing_m : float
        Largest distance between neighbours along the curve [m], > 0.
    max_points : int
        At most this many points (>= 2): a long curve gets them spaced wider.
    origin : sequence of 2 float
        The pole ``(x, y)`` [m].
    theta_mode : ThetaMode
        FIXED: every point has ``theta_d``; TANGENT: Eq. 42's heading
        ``π/2 + φ − atan2(f′, f)``, unwrapped along the curve.
    theta_d : float
        The held heading [rad].

    Returns
    -------
    list of tuple of 3 float
        ``(x [m], y [m], theta [rad])``, each at ``r = f(φ)`` of its own φ.

    Raises
    ------
    ParameterError
        For a non-positive ``spacing_m``, ``max_points`` below 2, a
        non-finite angle, or a curve with non-finite values.
    """
    spacing_m = require_range("spacing_m", spacing_m, 0.0, low_open=True)
    if int(max_points) != max_points or max_points < 2:
        raise ParameterError("max_points", max_points, "must be an integer >= 2")
    phi0, span = require_finite("phi0", phi0), require_finite("span", span)
    dense = phi0 + span * np.linspace(0.0, 1.0, LENGTH_SAMPLES + 1)
    f, f1, _ = (np.asarray(a, dtype=float) * np.ones_like(dense) for a in curve.evaluate(dense))
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(f1))):
        raise ParameterError("curve", getattr(curve, "text", curve),
                             f"is not finite over phi in [{phi0}, {phi0 + span}]")
    x, y = f * np.cos(dense), f * np.sin(dense)
    arc = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))
    n = int(min(max_points - 1, max(1, math.ceil(arc[-1] / spacing_m))))
    # Equal steps of length along the curve; each point then exactly at f of its angle.
    phi = np.interp(np.linspace(0.0, arc[-1], n + 1), arc, dense) if arc[-1] > 0.0 \
        else phi0 + span * np.linspace(0.0, 1.0, n + 1)
    f, f1, _ = (np.asarray(a, dtype=float) * np.ones_like(phi) for a in curve.evaluate(phi))
    if theta_mode is ThetaMode.TANGENT:
        theta = 0.5 * math.pi + phi - np.unwrap(np.arctan2(f1, f))
    else:
        theta = np.full_like(phi, require_finite("theta_d", theta_d))
    ox, oy = float(origin[0]), float(origin[1])
    return [(ox + float(r) * math.cos(p), oy + float(r) * math.sin(p), float(t))
            for r, p, t in zip(f, phi, theta)]


def reference_points(reference, spacing_m=0.005, max_points=2000, origin=(0.0, 0.0)):
    """Return the curve ``reference`` follows as ``(x, y, theta)`` points (module doc).

    Parameters
    ----------
    reference : object
        A reference of `references` (a `start_ramp.StartRamp` is looked through):
        with ``curve``, ``phi0`` and ``theta_mode``, or a regulation's ``z_goal``.
    spacing_m : float
        Largest distance between neighbours along the curve [m], > 0.
    max_points : int
        At most this many points, >= 2.
    origin : sequence of 2 float
        The pole ``(x, y)`` [m] of the polar coordinates.

    Returns
    -------
    list of tuple of 3 float
        ``(x [m], y [m], theta [rad])``; one point, the goal, for regulation; none for
        a velocity reference (``cmd_vel`` teleop: no path known ahead).
    """
    ref = _unwrapped(reference)
    if getattr(ref, "curve", None) is None:
        goal = getattr(ref, "z_goal", None)  # a velocity reference has neither: no points
        return [] if goal is None else [polar_to_xy(goal, origin)]
    span = _direction(ref) * 2.0 * math.pi * turns_to_close(ref.curve, ref.phi0)
    return curve_points(ref.curve, ref.phi0, span, spacing_m, max_points, origin,
                        ref.theta_mode, ref.theta_d)


class PathDecimator:
    """The travelled path: points at least ``spacing_m`` apart, the newest ``max_points``.

    Parameters
    ----------
    spacing_m : float
        A point is kept when it is this far [m] (> 0) from the last one kept.
    max_points : int
        At most this many are kept (>= 2), the oldest dropped first.
    """

    def __init__(self, spacing_m, max_points):
        self.spacing_m = require_range("spacing_m", spacing_m, 0.0, low_open=True)
        if int(max_points) != max_points or max_points < 2:
            raise ParameterError("max_points", max_points, "must be an integer >= 2")
        self.points = collections.deque(maxlen=int(max_points))
        self.changed = False  # a point was kept since the last `take_changed`

    def add(self, x, y, theta):
        """Offer the pose ``(x [m], y [m], theta [rad])``; return True if it was kept.

        Non-finite poses are ignored.
        """
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(theta)):
            return False
        if self.points:
            lx, ly, _ = self.points[-1]
            if math.hypot(x - lx, y - ly) < self.spacing_m:
                return False
        self.points.append((float(x), float(y), float(theta)))
        self.changed = True
        return True

    def take_changed(self):
        """Return whether a point was kept since the last call (and clear that)."""
        changed, self.changed = self.changed, False
        return changed

    def clear(self):
        """Forget every point (a new run)."""
        self.points.clear()
        self.changed = True
