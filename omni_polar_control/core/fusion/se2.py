"""Planar poses ``(x, y, theta)`` [m, m, rad] on SE(2), as plain float tuples.

A pose ``a`` maps points of its own frame into its parent's:
``p_parent = R(theta_a) p + t_a``. ``compose(a, b)`` is ``a`` then ``b``
expressed in ``a`` (``a ⊕ b``), ``between(a, b)`` is ``a^-1 ⊕ b`` (``b`` seen
from ``a``), so ``compose(a, between(a, b)) == b``. Headings are kept in
(-pi, pi] by `wrap`.
"""

import math

from omni_polar_control.core.kinematics import unwrap_near


def wrap(angle):
    """Return ``angle`` [rad] on its branch nearest 0, i.e. in [-pi, pi]."""
    return unwrap_near(angle, 0.0)


def compose(a, b):
    """Return ``a ⊕ b``: pose ``b`` (given in frame ``a``) in ``a``'s parent frame."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], wrap(a[2] + b[2]))


def inverse(a):
    """Return ``a^-1``, so that ``compose(a, inverse(a))`` is the identity."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-c * a[0] - s * a[1], s * a[0] - c * a[1], wrap(-a[2]))


def between(a, b):
    """Return ``a^-1 ⊕ b``: pose ``b`` seen from pose ``a`` (both in one frame)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return (c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2]))


def jacobians(a, b):
    """Return ``(F, G)``, the Jacobians of ``compose(a, b)`` by ``a`` and by ``b``.

    Returns
    -------
    F, G : tuple of three 3-tuples
        Row-major 3x3 matrices: ``d(a ⊕ b)/da`` and ``d(a ⊕ b)/db``.
    """
    c, s = math.cos(a[2]), math.sin(a[2])
    f = ((1.0, 0.0, -s * b[0] - c * b[1]),
         (0.0, 1.0, c * b[0] - s * b[1]),
         (0.0, 0.0, 1.0))
    g = ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0))
    return f, g


def interpolate(a, b, w):
    """Return the pose a fraction ``w`` in [0, 1] of the way from ``a`` to ``b``.

    Position linearly, heading along the shorter arc: what the odometry did
    between two of its samples, at the resolution they have.
    """
    d = wrap(b[2] - a[2])
    return (a[0] + w * (b[0] - a[0]), a[1] + w * (b[1] - a[1]), wrap(a[2] + w * d))
