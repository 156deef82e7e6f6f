"""Kinematics of the three-wheel platform in Cartesian and polar form (Eqs. 1, 2, 8).

Pose ``z = [r, phi, theta]`` with ``x = r cos phi``, ``y = r sin phi`` and
``delta = theta - phi``. Wheel rim speeds are ``R omega = P(theta) [x', y', theta']``
(Eq. 1) and ``R omega = T(r, delta) z'`` (Eq. 8 inverted). Both matrices share
two column vectors of ``delta`` (or ``theta``)::

    s(a) = [-sin a, -sin(pi/3 - a),  sin(pi/3 + a)]
    c(a) = [ cos a, -cos(pi/3 - a), -cos(pi/3 + a)]

with ``ds/da = -c`` and ``dc/da = s``, so ``P = [s(theta), c(theta), L 1]`` and
``T = [s(delta), r c(delta), L 1]`` (columns). ``s``, ``c`` and ``1`` are
mutually orthogonal with squared norms 3/2, 3/2 and 3, which gives the inverses
in closed form: rows ``(2/3) s``, ``(2/(3 r)) c`` and ``1/(3 L)`` for ``T^-1``
(the corrected reading of the paper's Eq. 8).

``T^-1`` divides by ``r``: every function here that needs it raises
`ParameterError` for ``r == 0`` (the model is singular there) and is exact
otherwise. The controllers apply their own small-r guard before calling the law.
"""

import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range

_SIN60 = math.sqrt(3.0) / 2.0
TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Geometry:
    """Platform geometry.

    Attributes
    ----------
    L : float
        Distance from the centre to each wheel [m], > 0. Default 0.23.
    R : float
        Wheel radius [m], > 0. Default 0.0508.
    """

    L: float = 0.23  # noqa: N815 - the paper's symbol
    R: float = 0.0508  # noqa: N815 - the paper's symbol

    def __post_init__(self):
        require_range("geometry.L", self.L, 0.0, low_open=True)
        require_range("geometry.R", self.R, 0.0, low_open=True)


def sc_vectors(angle):
    """Return the column vectors ``s(angle)`` and ``c(angle)`` as tuples.

    Parameters
    ----------
    angle : float
        ``theta`` for ``P`` or ``delta = theta - phi`` for ``T`` [rad].

    Returns
    -------
    s, c : tuple of 3 float
        ``[-sin a, -sin(pi/3 - a), sin(pi/3 + a)]`` and
        ``[cos a, -cos(pi/3 - a), -cos(pi/3 + a)]``.
    """
    sa = math.sin(angle)
    ca = math.cos(angle)
    # sin(pi/3 -+ a) and cos(pi/3 -+ a) from sin a, cos a: two trig calls, not six.
    h_s = 0.5 * sa
    h_c = 0.5 * ca
    r_s = _SIN60 * sa
    r_c = _SIN60 * ca
    s = (-sa, -(r_c - h_s), r_c + h_s)
    c = (ca, -(h_c + r_s), -(h_c - r_s))
    return s, c


def _columns(c0, c1, c2):
    return np.array([c0, c1, c2], dtype=float).T


def _rows(r0, r1, r2):
    return np.array([r0, r1, r2], dtype=float)


def p_matrix(theta, L):  # noqa: N803 - the paper's symbol
    """Return ``P(theta)`` of Eq. 1, shape (3, 3): ``R omega = P [x', y', theta']``."""
    s, c = sc_vectors(require_finite("theta", theta))
    return _columns(s, c, (L, L, L))


def p_inverse(theta, L):  # noqa: N803
    """Return ``P(theta)^-1`` (Eq. 2), shape (3, 3): ``[x', y', theta'] = P^-1 R omega``."""
    s, c = sc_vectors(require_finite("theta", theta))
    third = 1.0 / (3.0 * L)
    return _rows([2.0 / 3.0 * v for v in s], [2.0 / 3.0 * v for v in c], (third,) * 3)


def t_matrix(r, delta, L):  # noqa: N803
    """Return ``T(r, delta)``, shape (3, 3): ``R omega = T z'`` (Eq. 8 inverted)."""
    r = require_finite("r", r)
    s, c = sc_vectors(require_finite("delta", delta))
    return _columns(s, [r * v for v in c], (L, L, L))


def _require_nonzero_r(r):
    r = require_finite("r", r)
    if r == 0.0:
        raise ParameterError("r", r, "must be nonzero (T is singular at r = 0)")
    return r


def t_inverse(r, delta, L):  # noqa: N803
    """Return ``T(r, delta)^-1``, shape (3, 3): ``z' = T^-1 R omega`` (Eq. 8).

    Raises
    ------
    ParameterError
        If ``r == 0``, where ``T`` is singular.
    """
    r = _require_nonzero_r(r)
    s, c = sc_vectors(require_finite("delta", delta))
    k = 2.0 / (3.0 * r)
    third = 1.0 / (3.0 * L)
    return _rows([2.0 / 3.0 * v for v in s], [k * v for v in c], (third,) * 3)


def t_dot(r, delta, r_dot, delta_dot, L):  # noqa: N803
    """Return ``dT/dt`` for rates ``r_dot`` [m/s], ``delta_dot`` [rad/s], shape (3, 3).

    Columns: ``-c delta'``, ``r' c + r s delta'``, ``0`` (from ``ds = -c``, ``dc = s``).
    """
    r = require_finite("r", r)
    s, c = sc_vectors(require_finite("delta", delta))
    col0 = [-delta_dot * v for v in c]
    col1 = [r_dot * cv + r * delta_dot * sv for sv, cv in zip(s, c)]
    return _columns(col0, col1, (0.0, 0.0, 0.0))


def t_inverse_dot(r, delta, r_dot, delta_dot, L):  # noqa: N803
    """Return ``d(T^-1)/dt = -T^-1 T' T^-1``, shape (3, 3), in closed form.

    Rows: ``-(2/3) c delta'``, ``-(2 r'/(3 r^2)) c + (2/(3 r)) s delta'``, ``0``.

    Raises
    ------
    ParameterError
        If ``r == 0``.
    """
    r = _require_nonzero_r(r)
    s, c = sc_vectors(require_finite("delta", delta))
    row0 = [-2.0 / 3.0 * delta_dot * v for v in c]
    a = -2.0 * r_dot / (3.0 * r * r)
    b = 2.0 * delta_dot / (3.0 * r)
    row1 = [a * cv + b * sv for sv, cv in zip(s, c)]
    return _rows(row0, row1, (0.0, 0.0, 0.0))


def _vec3(name, v):
    a = np.asarray(v, dtype=float)
    if a.shape != (3,):
        raise ParameterError(name, v, "must have shape (3,)")
    return a


def wheel_speeds_from_body(theta, xy_theta_dot, geometry):
    """Return wheel speeds ``omega = P(theta) p' / R`` [rad/s], shape (3,).

    Parameters
    ----------
    theta : float
        Heading [rad].
    xy_theta_dot : array_like, shape (3,)
        ``[x', y', theta']`` in the world frame [m/s, m/s, rad/s].
    geometry : Geometry
    """
    p_dot = _vec3("xy_theta_dot", xy_theta_dot)
    return p_matrix(theta, geometry.L) @ p_dot / geometry.R


def body_from_wheel_speeds(theta, omega, geometry):
    """Return ``[x', y', theta'] = P(theta)^-1 R omega`` [m/s, m/s, rad/s], shape (3,)."""
    om = _vec3("omega", omega)
    return p_inverse(theta, geometry.L) @ (geometry.R * om)


def polar_rates_from_wheel_speeds(z, omega, geometry):
    """Return ``z' = T^-1(r, theta - phi) R omega`` [m/s, rad/s, rad/s], shape (3,).

    Raises
    ------
    ParameterError
        If ``r == 0`` (``phi'`` is undefined at the origin).
    """
    zz = _vec3("z", z)
    om = _vec3("omega", omega)
    return t_inverse(zz[0], zz[2] - zz[1], geometry.L) @ (geometry.R * om)


def wheel_speeds_from_polar_rates(z, z_dot, geometry):
    """Return ``omega = T(r, theta - phi) z' / R`` [rad/s], shape (3,)."""
    zz = _vec3("z", z)
    zd = _vec3("z_dot", z_dot)
    return t_matrix(zz[0], zz[2] - zz[1], geometry.L) @ zd / geometry.R


def unwrap_near(angle, near):
    """Return ``angle + 2 pi k`` nearest to ``near`` [rad] (ties go to the larger value)."""
    return _nearest_branch(require_finite("angle", angle), require_finite("near", near))


def _nearest_branch(angle, near):
    """`unwrap_near` of two finite floats, unchecked."""
    return angle + TWO_PI * math.floor((near - angle) / TWO_PI + 0.5)


def cartesian_to_polar(x, y, origin=(0.0, 0.0), phi_near=None):
    """Convert a point to polar coordinates about ``origin`` with a continuous ``phi``.

    Parameters
    ----------
    x, y : float
        Point [m].
    origin : sequence of 2 float
        Pole of the polar frame [m].
    phi_near : float or None
        If given, ``phi`` is the branch of ``atan2`` nearest to it (so a track of
        points gives an unwrapped ``phi``); at the pole itself, where ``phi`` is
        undefined, ``phi_near`` is returned unchanged.

    Returns
    -------
    r : float
        Radius [m], >= 0.
    phi : float
        Polar angle [rad]; in ``(-pi, pi]`` when ``phi_near`` is None.
    """
    dx = require_finite("x", x) - require_finite("origin[0]", origin[0])
    dy = require_finite("y", y) - require_finite("origin[1]", origin[1])
    if phi_near is None:
        return math.hypot(dx, dy), math.atan2(dy, dx)
    return polar_of_offset(dx, dy, require_finite("phi_near", phi_near))


def polar_of_offset(dx, dy, phi_near):
    """`cartesian_to_polar` of the offset ``(dx, dy)`` [m] from the pole, unchecked.

    For callers whose three floats are finite by construction (the odometry,
    once per sample: the checks cost more than the arithmetic); ``phi`` is the
    branch nearest ``phi_near`` [rad], and ``phi_near`` itself at the pole.
    """
    r = math.hypot(dx, dy)
    if r == 0.0:
        return r, phi_near
    return r, _nearest_branch(math.atan2(dy, dx), phi_near)


def polar_to_cartesian(r, phi, origin=(0.0, 0.0)):
    """Return ``(x, y)`` [m] of the polar point ``(r, phi)`` about ``origin``."""
    r = require_finite("r", r)
    phi = require_finite("phi", phi)
    return origin[0] + r * math.cos(phi), origin[1] + r * math.sin(phi)
