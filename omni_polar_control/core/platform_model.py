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

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry, p_inverse
from omni_polar_control.core.platform_description import PlatformParams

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


class InputMap:
    """``M_w`` and ``h`` of a platform for any body mass and yaw inertia.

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
        self._pinv = p_inverse(0.0, geometry.L)              # nu = R P0^-1 omega
        self._pinv_t = self._pinv.T
        rx, ry = (float(v) for v in model.com_offset)
        self._rho = (rx, ry)
        # M_w = J I + m R² P0^-T A P0^-1 + I_c R² P0^-T e3 e3^T P0^-1, A = M_b(m=1, I_c=0).
        a_unit = body_mass_matrix(1.0, 0.0, model.com_offset)
        self._m_mass = big_r * big_r * self._pinv_t @ a_unit @ self._pinv
        e3 = np.zeros((3, 3))
        e3[2, 2] = 1.0
        self._m_yaw = big_r * big_r * self._pinv_t @ e3 @ self._pinv

    def matrix(self, mass=None, yaw_inertia=None):
        """Return ``M_w`` [kg·m²], shape (3, 3) (None = the model's value)."""
        m = self.model.body_mass if mass is None else float(mass)
        i_c = self.model.yaw_inertia if yaw_inertia is None else float(yaw_inertia)
        return self.model.wheel_inertia * np.eye(3) + m * self._m_mass + i_c * self._m_yaw

    def twist(self, omega):
        """Return the body twist ``nu = R P0^-1 omega`` [m/s, m/s, rad/s], shape (3,)."""
        return self.geometry.R * (self._pinv @ np.asarray(omega, dtype=float))

    def velocity_torque_per_mass(self, omega):
        """Return ``h / m`` [N·m/kg]: the velocity-product torque of a unit body mass, (3,).

        ``c / m = r (-(v + r rho_x), u - r rho_y, rho_x u + rho_y v)``; ``nu . c = 0``.
        """
        u, v, r = self.twist(omega).tolist()
        rx, ry = self._rho
        c = np.array([-r * (v + r * rx), r * (u - r * ry), r * (rx * u + ry * v)])
        return self.geometry.R * (self._pinv_t @ c)

    def regressors(self, accel, omega):
        """Return ``(Y_m, Y_I)``, each shape (3,): ``M_w a + h = J a + m Y_m + I_c Y_I``.

        Parameters
        ----------
        accel : array_like, shape (3,)
            Wheel accelerations [rad/s²].
        omega : array_like, shape (3,)
            Wheel speeds [rad/s].
        """
        a = np.asarray(accel, dtype=float)
        return self._m_mass @ a + self.velocity_torque_per_mass(omega), self._m_yaw @ a

    def torque(self, accel, omega, mass=None, yaw_inertia=None):
        """Return ``M_w a + h`` [N·m], shape (3,): the wheel torques that give ``accel``."""
        m = self.model.body_mass if mass is None else float(mass)
        i_c = self.model.yaw_inertia if yaw_inertia is None else float(yaw_inertia)
        y_m, y_i = self.regressors(accel, omega)
        return self.model.wheel_inertia * np.asarray(accel, dtype=float) + m * y_m + i_c * y_i


def smooth_sign(x, width):
    """Return ``tanh(x / width)`` (``sgn(x)`` for ``width = 0``), elementwise."""
    x = np.asarray(x, dtype=float)
    if width <= 0.0:
        return np.sign(x)
    return np.tanh(x / width)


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
           "free_wheel_equivalent", "modal_inertias", "smooth_sign"]
