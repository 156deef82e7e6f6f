"""Rejoin a held reference where the robot stands: the path point it coasted to.

While the controller holds 0 V (an e-stop, a command timeout, a lost link)
the reference waits, but the robot does not stop at once: with the drives
off it coasts on along the path (on the robot ellipse at 0.06 m/s, 30-60 mm
before friction stops it). Resumed at the held point, the reference lies
*behind* the robot: the controller's soft start pulls the robot back to it,
the reference then starts forward from rest, and the reversal between the
two asked for 10-13.6 V where driving the path needs 3-5 V.

`rejoin` moves the held reference on, along its own path, to the first
point nearest the robot's position, never further than the reference would
have gone had it not waited (``horizon_s``): a tracking reference's time
advances (its time offset grows by the hold time less the time the robot
coasted on), a path's parameter advances. The search walks forward in steps
of ``step_s`` of reference time and stops at the first local minimum of the
planar distance (the robot coasted forward from the held point, so the
distance falls and then rises again; a later lap of a closed curve is never
reached), then refines it by a parabola through the three samples around
that minimum. A robot that stands at the held point (a plain pause) gives
the held time back.
"""

import math

from omni_polar_control.core.errors import require_finite, require_range
from omni_polar_control.core.types import ReferenceKind


def _xy(z):
    return z[0] * math.cos(z[1]), z[0] * math.sin(z[1])


def _distance(xy, z):
    x, y = _xy(z)
    return math.hypot(x - xy[0], y - xy[1])


def first_minimum(dist, horizon, step):
    """Return ``u`` in ``[0, horizon]`` at the first local minimum of ``dist(u)``.

    Parameters
    ----------
    dist : callable
        ``dist(u) -> float`` for ``u >= 0``.
    horizon : float
        Largest ``u`` searched (>= 0).
    step : float
        Grid step (> 0).

    Returns
    -------
    u : float
        0 if ``dist`` rises from the start; ``horizon`` if it falls all the way;
        otherwise the vertex of the parabola through the grid minimum and its
        two neighbours (kept within them).
    """
    if horizon <= 0.0:
        return 0.0
    n = max(1, math.ceil(horizon / step))
    h = horizon / n
    prev, cur = dist(0.0), dist(h)
    if cur >= prev:
        return 0.0
    for k in range(2, n + 1):
        nxt = dist(k * h)
        if nxt >= cur:
            # Parabola through (k-2, prev), (k-1, cur), (k, nxt): vertex offset in steps.
            den = prev - 2.0 * cur + nxt
            off = 0.5 * (prev - nxt) / den if den > 0.0 else 0.0
            return (k - 1 + max(-1.0, min(1.0, off))) * h
        prev, cur = cur, nxt
    return horizon


def rejoin(reference, t, z, horizon_s, step_s=0.01):
    """Move a held ``reference`` on to its path point nearest the pose ``z``.

    Parameters
    ----------
    reference : TrackingReference, PathFollowingReference, StartRamp or RegulationReference
        The reference standing at time ``t``.
    t : float
        Its (held) time [s].
    z : array_like, shape (3,)
        The robot's pose ``(r, phi, theta)`` [m, rad, rad]; only its position counts.
    horizon_s : float
        How far on the reference may go [s of reference time] >= 0: the hold's length.
    step_s : float
        Search step [s] > 0.

    Returns
    -------
    t_new : float
        The reference time to go on from [s]: ``t`` plus the shift for a
        tracking reference, ``t`` for the others (a path's parameter is moved
        in place; a regulation goal stays; a velocity reference, with
        ``rejoin_at``, goes on from ``z`` itself).

    Raises
    ------
    ParameterError
        If ``horizon_s`` or ``step_s`` is out of range or ``z`` not finite.
    """
    horizon = require_range("horizon_s", horizon_s, 0.0)
    step = require_range("step_s", step_s, 0.0, low_open=True)
    z = [require_finite("z", float(v)) for v in z]
    if hasattr(reference, "rejoin_at"):  # a velocity reference: on from where the robot is
        reference.rejoin_at(z)
        return t
    xy = _xy(z)
    kind = reference.kind
    if kind is ReferenceKind.TRACKING:
        shift = first_minimum(lambda u: _distance(xy, reference.sample(t + u).z_d),
                              horizon, step)
        return t + shift
    if kind is ReferenceKind.PATH_FOLLOWING:
        path = getattr(reference, "reference", reference)  # inside a StartRamp
        phi0 = path.phi
        rate = path.nominal_rate(phi0)  # nominal speed: how far it would have gone
        curve = path.curve

        def dist(u):
            phi = phi0 + rate * u
            return _distance(xy, (curve.f(phi), phi))

        path.phi = phi0 + rate * first_minimum(dist, horizon, step)
    return t
