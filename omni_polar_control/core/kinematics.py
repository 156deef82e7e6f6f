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

`PolarFrame` is the one implementation of ``T``, ``T^-1`` and their rates (on
tuples of floats, for the laws); the matrix functions are built from it.
``T^-1`` divides by ``r``: every matrix function that needs it raises
`ParameterError` for ``r == 0`` (the model is singular there) and is exact
otherwise; `PolarFrame` gives infinite or NaN numbers there instead. The
controllers apply their own small-r guard before calling the law.
"""

import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range

_SIN60 = math.sqrt(3.0) / 2.0
_TWO_THIRDS = 2.0 / 3.0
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


class PolarFrame:
    """``T(r, delta)``, ``T^-1`` and their rates as functions on 3-vectors (tuples of floats).

    The one implementation of the polar transform: the laws apply it to
    3-vectors directly (on 3x3 work numpy's per-call cost in CPython is several
    times the arithmetic), and the matrices below are built from it. Columns of
    ``T``: ``s``, ``r c``, ``L 1``; rows of ``T^-1``: ``(2/3) s``,
    ``(2/(3 r)) c``, ``1/(3L)``.

    Parameters
    ----------
    r : float
        The ``r`` [m] at which ``T`` is evaluated (a guarded one, if any). At
        ``r == 0`` the ``T^-1`` terms come out infinite or NaN, never raise.
    delta : float
        ``theta - phi`` [rad].
    big_l : float
        Wheel distance ``L`` [m].
    """

    __slots__ = ("r", "big_l", "s", "c", "_k_c", "_three_l", "_three_r", "_three_r2")

    def __init__(self, r, delta, big_l):
        self.r = r
        self.big_l = big_l
        self.s, self.c = sc_vectors(delta)
        # Factors of T^-1 and its rate, once per frame (the same roundings as inline).
        self._k_c = _TWO_THIRDS / r if r != 0.0 else math.inf
        self._three_l = 3.0 * big_l
        self._three_r = 3.0 * r
        self._three_r2 = self._three_r * r

    def t(self, x):
        """Return ``T x``: ``s x0 + r c x1 + L x2``."""
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        x0, x1, x2 = x
        rx1, lx2 = self.r * x1, self.big_l * x2
        return s0 * x0 + c0 * rx1 + lx2, s1 * x0 + c1 * rx1 + lx2, s2 * x0 + c2 * rx1 + lx2

    def t_inv(self, x):
        """Return ``T^-1 x``: ``((2/3) s.x, (2/(3 r)) c.x, sum(x) / (3L))``."""
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        x0, x1, x2 = x
        return (_TWO_THIRDS * (s0 * x0 + s1 * x1 + s2 * x2),
                self._k_c * (c0 * x0 + c1 * x1 + c2 * x2),
                (x0 + x1 + x2) / self._three_l)

    def t_dot(self, r_dot, delta_dot, x):
        """Return ``T' x``; ``T'`` has the columns ``-c delta'``, ``r' c + r s delta'``, 0."""
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        g0 = -delta_dot * x[0] + r_dot * x[1]
        g1 = self.r * delta_dot * x[1]
        return c0 * g0 + s0 * g1, c1 * g0 + s1 * g1, c2 * g0 + s2 * g1

    def t_inv_dot(self, r_dot, delta_dot, x):
        """Return ``(T^-1)' x = -T^-1 T' T^-1 x``; rows ``-(2/3) c delta'``, ``a c + b s``, 0.

        ``a = -2 r' / (3 r²)``, ``b = 2 delta' / (3 r)``; at ``r == 0`` the
        second entry is NaN.
        """
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        x0, x1, x2 = x
        c_x = c0 * x0 + c1 * x1 + c2 * x2
        s_x = s0 * x0 + s1 * x1 + s2 * x2
        try:
            m1 = -2.0 * r_dot / self._three_r2 * c_x + 2.0 * delta_dot / self._three_r * s_x
        except ZeroDivisionError:  # r == 0: the model is singular there
            m1 = math.nan
        return -_TWO_THIRDS * delta_dot * c_x, m1, 0.0


_UNIT = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _columns(c0, c1, c2):
    return np.array([c0, c1, c2], dtype=float).T


def _matrix(apply):
    """Return the 3x3 matrix of the linear map ``apply`` (its images of the unit vectors)."""
    return _columns(*(apply(e) for e in _UNIT))


def p_matrix(theta, L):  # noqa: N803 - the paper's symbol
    """Return ``P(theta)`` of Eq. 1, shape (3, 3): ``R omega = P [x', y', theta']``."""
    s, c = sc_vectors(require_finite("theta", theta))
    return _columns(s, c, (L, L, L))


def p_inverse(theta, L):  # noqa: N803
    """Return ``P(theta)^-1`` (Eq. 2), shape (3, 3): ``[x', y', theta'] = P^-1 R omega``."""
    s, c = sc_vectors(require_finite("theta", theta))
    third = 1.0 / (3.0 * L)
    return np.array([[2.0 / 3.0 * v for v in s], [2.0 / 3.0 * v for v in c], (third,) * 3])


def _frame(r, delta, L):  # noqa: N803
    return PolarFrame(require_finite("r", r), require_finite("delta", delta), L)


def t_matrix(r, delta, L):  # noqa: N803
    """Return ``T(r, delta)``, shape (3, 3): ``R omega = T z'`` (Eq. 8 inverted)."""
    return _matrix(_frame(r, delta, L).t)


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
    return _matrix(_frame(_require_nonzero_r(r), delta, L).t_inv)


def t_dot(r, delta, r_dot, delta_dot, L):  # noqa: N803
    """Return ``dT/dt`` for rates ``r_dot`` [m/s], ``delta_dot`` [rad/s], shape (3, 3).

    Columns: ``-c delta'``, ``r' c + r s delta'``, ``0`` (from ``ds = -c``, ``dc = s``).
    """
    frame = _frame(r, delta, L)
    return _matrix(lambda x: frame.t_dot(r_dot, delta_dot, x))


def t_inverse_dot(r, delta, r_dot, delta_dot, L):  # noqa: N803
    """Return ``d(T^-1)/dt = -T^-1 T' T^-1``, shape (3, 3), in closed form.

    Rows: ``-(2/3) c delta'``, ``-(2 r'/(3 r^2)) c + (2/(3 r)) s delta'``, ``0``.

    Raises
    ------
    ParameterError
        If ``r == 0``.
    """
    frame = _frame(_require_nonzero_r(r), delta, L)
    return _matrix(lambda x: frame.t_inv_dot(r_dot, delta_dot, x))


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
    """Return ``angle + 2 pi k`` nearest to ``near`` [rad] (ties go to the larger value).

    The package's one branch formula (``test_one_formula`` greps for others).
    Unchecked while both are finite (it runs per sample: the checks would cost
    more than the arithmetic).

    Raises
    ------
    ParameterError
        If ``angle`` or ``near`` is not a finite number.
    """
    try:
        return angle + TWO_PI * math.floor((near - angle) / TWO_PI + 0.5)
    except (TypeError, ValueError, OverflowError):  # floor(nan), floor(inf), a non-number
        require_finite("angle", angle)
        require_finite("near", near)
        raise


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
    return r, unwrap_near(math.atan2(dy, dx), phi_near)


def polar_to_cartesian(r, phi, origin=(0.0, 0.0)):
    """Return ``(x, y)`` [m] of the polar point ``(r, phi)`` about ``origin``."""
    r = require_finite("r", r)
    phi = require_finite("phi", phi)
    return origin[0] + r * math.cos(phi), origin[1] + r * math.sin(phi)
