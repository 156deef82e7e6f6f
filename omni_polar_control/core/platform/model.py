"""The rigid-body input map of the platform, as the platform controller models it.

The robot is one rigid body on three gearmotor-driven omni wheels that grip
the floor. With the body twist ``nu = (u, v, r)`` in ``base_link`` and
``P0 = P(0)`` of `kinematics` the wheels turn at ``omega = P0 nu / R``. Wheel
i is pushed by its motor with ``tau_i = g U_i - d omega_i - tau_c sgn(omega_i)``
(``g = N k_t / R_a``, ``d = N² k_t k_e / R_a + b``) and by the floor with
``-R F_i``; the floor pushes the body with ``P0^T F``. Newton-Euler about
``base_link`` in ``base_link`` (body mass matrix ``M_b``, velocity product
``c(nu)``; the centre of mass at ``rho`` = ``com_offset``)::

    J omega' = tau - R F,        M_b nu' + c(nu) = P0^T F

Eliminating ``F`` with ``nu' = R P0^-1 omega'``::

    M_w omega' + h(omega) = tau,
    M_w = J I + R² P0^-T M_b P0^-1,       h = R P0^-T c(R P0^-1 omega)

``M_w`` is constant (the twist is taken in the body frame, so ``P0`` does not
turn with the robot): the input map is one 3x3 matrix. With the wheels 120°
apart and ``rho = 0`` its eigenvalues are ``J + (2/3) m R²`` (twice, the
translations) and ``J + I_z R² / (3 L²)`` (the rotation); for the default
12 kg platform 0.061 and 0.048 kg·m², so the body adds half again to the
wheels' own inertia and the two directions differ by a quarter: no single
``alpha`` describes both.

``M_w`` and ``h`` are linear in the body mass ``m`` and the yaw inertia
``I_c`` (``rho`` fixed): ``M_w a + h = J a + m Y_m + I_c Y_I`` with
`regressors`. The friction terms are linear in ``b`` and ``tau_c``.
"""

import math

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry, p_inverse
from omni_polar_control.core.platform.description import PlatformParams

#: The physical platform the controller assumes: the robot's `PlatformParams`
#: (SI units; wheel-side torques). It uses the body (mass, yaw inertia, centre of
#: mass), the wheel inertia, the drive constants and the friction; its geometry
#: comes from the controller's configuration, and the contact fields (floor
#: friction, rollers, per-wheel spread) are the plants' alone.
PlatformModel = PlatformParams


def body_mass_matrix(mass, yaw_inertia, com_offset=(0.0, 0.0)):
    """Return ``M_b`` about ``base_link``'s origin in ``base_link``, shape (3, 3).

    ``[[m, 0, -m rho_y], [0, m, m rho_x], [-m rho_y, m rho_x, I_c + m |rho|²]]``.
    """
    rx, ry = (float(v) for v in com_offset)
    m = float(mass)
    return np.array([[m, 0.0, -m * ry], [0.0, m, m * rx],
                     [-m * ry, m * rx, float(yaw_inertia) + m * (rx * rx + ry * ry)]])


def _rows(a):
    """Return a 3x3 array as a tuple of three row tuples of Python floats."""
    return tuple(tuple(row) for row in np.asarray(a, dtype=float).tolist())


def mat_vec(rows, v):
    """Return ``A v`` for ``A`` as three row tuples and ``v`` a 3-sequence of floats."""
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = rows
    v0, v1, v2 = v
    # Written out: a generator per product would cost more than the arithmetic.
    return (a0 * v0 + a1 * v1 + a2 * v2, b0 * v0 + b1 * v1 + b2 * v2,
            c0 * v0 + c1 * v1 + c2 * v2)


def inverse_3x3(rows):
    """Return the inverse of a 3x3 matrix given as row tuples, in closed form (row tuples).

    The adjugate over the determinant: for the well-conditioned ``M_w`` (eigenvalues
    within a factor of 2) as accurate as an LU solve, and a tenth of the cost of
    `numpy.linalg.solve` on 3x3 in CPython. A singular matrix gives inf or nan
    entries (or raises ZeroDivisionError), which the controller turns into 0 V.
    """
    (a, b, c), (d, e, f), (g, h, i) = rows
    c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g  # cofactors of row 0
    inv_det = 1.0 / (a * c00 + b * c01 + c * c02)
    return ((c00 * inv_det, (c * h - b * i) * inv_det, (b * f - c * e) * inv_det),
            (c01 * inv_det, (a * i - c * g) * inv_det, (c * d - a * f) * inv_det),
            (c02 * inv_det, (b * g - a * h) * inv_det, (a * e - b * d) * inv_det))


class InputMap:
    """``M_w`` and ``h`` of a platform for any body mass and yaw inertia.

    The 3-vectors of the methods used on every control period (`twist`,
    `velocity_torque_per_mass`, `regressors`, `torque`, `solve`) are tuples of
    Python floats: on 3-vectors numpy's per-call cost is several times the
    arithmetic (the platform controller calls them a dozen times a period).

    Parameters
    ----------
    model : PlatformParams
        ``J``, the drive constants and ``rho`` (mass and inertia may be replaced).
    geometry : Geometry
        ``L``, ``R`` [m].
    """

    def __init__(self, model, geometry):
        if not isinstance(model, PlatformParams):
            raise ParameterError("model", model, "must be a PlatformParams")
        if not isinstance(geometry, Geometry):
            raise ParameterError("geometry", geometry, "must be a Geometry")
        self.model = model
        self.geometry = geometry
        big_r = geometry.R
        pinv = p_inverse(0.0, geometry.L)                    # nu = R P0^-1 omega
        self._pinv = _rows(pinv)
        self._pinv_t = _rows(pinv.T)
        rx, ry = (float(v) for v in model.com_offset)
        self._rho = (rx, ry)
        # M_w = J I + m R² P0^-T A P0^-1 + I_c R² P0^-T e3 e3^T P0^-1, A = M_b(m=1, I_c=0).
        a_unit = body_mass_matrix(1.0, 0.0, model.com_offset)
        self._m_mass = _rows(big_r * big_r * pinv.T @ a_unit @ pinv)
        e3 = np.zeros((3, 3))
        e3[2, 2] = 1.0
        self._m_yaw = _rows(big_r * big_r * pinv.T @ e3 @ pinv)
        # M_w and its inverse for the last (m, I_c) asked: the estimates change at most once
        # a period, and the model is evaluated three times a period with the same ones.
        self._cached = (None, None, None)

    def _mass_inertia(self, mass, yaw_inertia):
        m = self.model.body_mass if mass is None else float(mass)
        i_c = self.model.yaw_inertia if yaw_inertia is None else float(yaw_inertia)
        return m, i_c

    def rows(self, mass=None, yaw_inertia=None):
        """Return ``M_w`` [kg·m²] as three row tuples, and its inverse [1/(kg·m²)].

        Parameters
        ----------
        mass, yaw_inertia : float or None
            ``m`` [kg], ``I_c`` [kg·m²] (None = the model's value).

        Returns
        -------
        m_w, m_w_inverse : tuple of 3 tuple of 3 float
        """
        key = self._mass_inertia(mass, yaw_inertia)
        if key != self._cached[0]:
            m, i_c = key
            j = self.model.wheel_inertia
            (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = self._m_mass
            (b00, b01, b02), (b10, b11, b12), (b20, b21, b22) = self._m_yaw
            # J I + m A_m + I_c A_y, entry by entry (the numpy sum's order).
            m_w = ((j + m * a00 + i_c * b00, m * a01 + i_c * b01, m * a02 + i_c * b02),
                   (m * a10 + i_c * b10, j + m * a11 + i_c * b11, m * a12 + i_c * b12),
                   (m * a20 + i_c * b20, m * a21 + i_c * b21, j + m * a22 + i_c * b22))
            self._cached = (key, m_w, inverse_3x3(m_w))
        return self._cached[1], self._cached[2]

    def matrix(self, mass=None, yaw_inertia=None):
        """Return ``M_w`` [kg·m²], shape (3, 3) (None = the model's value)."""
        return np.array(self.rows(mass, yaw_inertia)[0])

    def solve(self, tau, mass=None, yaw_inertia=None):
        """Return ``M_w^-1 tau`` [rad/s²]: the wheel accelerations under torques ``tau`` [N·m]."""
        return mat_vec(self.rows(mass, yaw_inertia)[1], tau)

    def twist(self, omega):
        """Return the body twist ``nu = R P0^-1 omega`` [m/s, m/s, rad/s], 3 floats."""
        big_r = self.geometry.R
        n0, n1, n2 = mat_vec(self._pinv, omega)
        return big_r * n0, big_r * n1, big_r * n2

    def velocity_torque_per_mass(self, omega):
        """Return ``h / m`` [N·m/kg]: the velocity-product torque of a unit body mass, 3 floats.

        ``c / m = r (-(v + r rho_x), u - r rho_y, rho_x u + rho_y v)``; ``nu . c = 0``.
        """
        u, v, r = self.twist(omega)
        rx, ry = self._rho
        c = (-r * (v + r * rx), r * (u - r * ry), r * (rx * u + ry * v))
        big_r = self.geometry.R
        h0, h1, h2 = mat_vec(self._pinv_t, c)
        return big_r * h0, big_r * h1, big_r * h2

    def regressors(self, accel, omega):
        """Return ``(Y_m, Y_I)``, each 3 floats: ``M_w a + h = J a + m Y_m + I_c Y_I``.

        Parameters
        ----------
        accel : sequence of 3 float
            Wheel accelerations [rad/s²].
        omega : sequence of 3 float
            Wheel speeds [rad/s].
        """
        h0, h1, h2 = self.velocity_torque_per_mass(omega)
        a0, a1, a2 = mat_vec(self._m_mass, accel)
        return (a0 + h0, a1 + h1, a2 + h2), mat_vec(self._m_yaw, accel)

    def torque(self, accel, omega, mass=None, yaw_inertia=None):
        """Return ``M_w a + h`` [N·m], 3 floats: the wheel torques that give ``accel``."""
        m, i_c = self._mass_inertia(mass, yaw_inertia)
        j = self.model.wheel_inertia
        (m0, m1, m2), (i0, i1, i2) = self.regressors(accel, omega)
        a0, a1, a2 = accel
        return (j * a0 + m * m0 + i_c * i0, j * a1 + m * m1 + i_c * i1,
                j * a2 + m * m2 + i_c * i2)


def _sign(v):
    """Return ``sgn(v)`` as numpy's: 0 at 0, nan for nan."""
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else v * 0.0)


def smooth_sign(x, width):
    """Return ``tanh(x_i / width)`` (``sgn(x_i)`` for ``width = 0``) of a 3-sequence, 3 floats."""
    x0, x1, x2 = x
    if width <= 0.0:
        return _sign(x0), _sign(x1), _sign(x2)
    tanh = math.tanh
    return tanh(x0 / width), tanh(x1 / width), tanh(x2 / width)


def modal_inertias(model, geometry):
    """Return ``(translation, rotation)`` eigenvalues of ``M_w`` for ``rho = 0`` [kg·m²].

    ``J + (2/3) m R²`` and ``J + I_c R² / (3 L²)`` (see the module docstring).
    """
    big_r, big_l = geometry.R, geometry.L
    return (model.wheel_inertia + 2.0 / 3.0 * model.body_mass * big_r * big_r,
            model.wheel_inertia + model.yaw_inertia * big_r * big_r / (3.0 * big_l * big_l))


def free_wheel_equivalent(model):
    """Return the lifted wheel's Eq. 11 ``(alpha [rad/(s² V)], beta [1/s])``: ``g/J``, ``d/J``."""
    j = model.wheel_inertia
    return model.drive_gain / j, (model.emf_damping + model.viscous_friction) / j


__all__ = ["InputMap", "PlatformModel", "PlatformParams", "body_mass_matrix",
           "free_wheel_equivalent", "inverse_3x3", "mat_vec", "modal_inertias", "smooth_sign"]
