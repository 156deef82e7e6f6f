"""Body mass and yaw inertia from the lumped wheel-space model, given the motor constants.

The rigid platform on gripping wheels (centre of mass at the centre) has the
wheel-space inertia (docs/identification.md)::

    M_w = J I + (2/3) R^2 m Pi + R^2 I_z / (3 L^2) Pi_1,   Pi_1 = 1 1^T / 3,  Pi = I - Pi_1

(eigenvalues ``lambda_t = J + 2 R^2 m / 3`` twice, for translations, and
``lambda_r = J + R^2 I_z / (3 L^2)`` for the spin), and the input matrix
``B = M_w^-1 g diag(s)`` with ``g = N k_t / R_a`` [N m/V] per wheel and
``s`` the wheels' spread. Volts and wheel speeds fix ``B`` only: scaling
``M_w`` and ``g`` together changes nothing, so mass and inertia need the
constants the user states (`MotorConstants`: gear ratio, torque constant,
armature resistance, and the wheel plus reflected rotor inertia ``J``).
With them, ``M_w B = g diag(s)`` is linear in ``(m, I_z, s)``; the spread is
taken to average 1 (the stated torque constant is the wheels' mean) and
solved by least squares over the nine entries. Then ``D = -M_w A`` gives the
damping ``s_i (g N k_e + b)`` (so the viscous friction ``b`` for the stated
``k_e``), and the Coulomb voltages ``nu_i = s_i tau_c / (g s_i)`` give
``tau_c = g nu_i``.
"""

from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.identification.models import unpack_lumped
from omni_polar_control.core.identification.stats import delta_method

_PI1 = np.full((3, 3), 1.0 / 3.0)
_PI = np.eye(3) - _PI1


@dataclass(frozen=True)
class MotorConstants:
    """What the datasheets say (wheel side where it matters).

    Attributes
    ----------
    gear_ratio : float
        N, motor turns per wheel turn.
    torque_constant : float
        k_t [N m/A] (motor side).
    armature_resistance : float
        R_a [Ohm].
    wheel_inertia : float
        J [kg m²]: wheel plus rotor reflected through the gear (``J_rotor N²``).
    emf_constant : float or None
        k_e [V s/rad]; None = k_t (SI units: the same constant).
    """

    gear_ratio: float
    torque_constant: float
    armature_resistance: float
    wheel_inertia: float
    emf_constant: float | None = None

    def __post_init__(self):
        for name in ("gear_ratio", "torque_constant", "armature_resistance", "wheel_inertia"):
            require_range(name, getattr(self, name), 0.0, low_open=True)
        if self.emf_constant is not None:
            require_range("emf_constant", self.emf_constant, 0.0, low_open=True)

    @property
    def k_e(self):
        """The back-EMF constant used [V s/rad]."""
        return self.torque_constant if self.emf_constant is None else self.emf_constant

    @property
    def gain(self):
        """``g = N k_t / R_a``: wheel torque per volt at rest [N m/V]."""
        return self.gear_ratio * self.torque_constant / self.armature_resistance


@dataclass
class BodyFit:
    """Physical parameters from the lumped model (each an `Estimate`).

    Attributes
    ----------
    body_mass : Estimate
        [kg].
    yaw_inertia : Estimate
        [kg m²].
    spread : list of Estimate
        Per-wheel factor on the torque constant (mean 1 by assumption).
    viscous_friction, coulomb_friction : Estimate
        b [N m s/rad] and tau_c [N m] at the axle, mean over the wheels.
    viscous_per_wheel, coulomb_per_wheel : list of Estimate
        The same per wheel (the description has one row for the three).
    mass_from_kappa : float
        The mass the velocity-product term alone implies, ``kappa lambda_t`` [kg]
        (a check that needs J only).
    assumed : dict of str to float
        The stated constants used.
    """

    body_mass: object
    yaw_inertia: object
    spread: list
    viscous_friction: object
    coulomb_friction: object
    mass_from_kappa: float
    assumed: dict
    viscous_per_wheel: list = ()
    coulomb_per_wheel: list = ()


def _inertia_and_spread(b, constants):
    """Solve ``M_w B = g diag(s)`` for ``a = 2 R² m / 3``, ``c = R² I_z / (3 L²)`` and s."""
    g, j = constants.gain, constants.wheel_inertia
    e = [np.zeros((3, 3)) for _ in range(3)]
    for i in range(3):
        e[i][i, i] = 1.0
    # s3 = 3 - s1 - s2: unknowns (a, c, s1, s2); residual r0 + M p.
    cols = [(_PI @ b).ravel(), (_PI1 @ b).ravel(), (-g * (e[0] - e[2])).ravel(),
            (-g * (e[1] - e[2])).ravel()]
    r0 = (j * b - 3.0 * g * e[2]).ravel()
    p = np.linalg.lstsq(np.column_stack(cols), -r0, rcond=None)[0]
    s = np.array([p[2], p[3], 3.0 - p[2] - p[3]])
    return p[0], p[1], s


def _physical(theta, constants, geometry):
    """Return ``[m, I_z, s1..s3, b, tau_c, lambda_t, b_1..b_3, tau_c1..tau_c3]`` of ``theta``."""
    a_mat, b_mat, nu, _, _ = unpack_lumped(theta)
    a_t, c_r, s = _inertia_and_spread(b_mat, constants)
    big_r, big_l = geometry.R, geometry.L
    m = 1.5 * a_t / big_r ** 2
    i_z = 3.0 * big_l ** 2 * c_r / big_r ** 2
    m_w = constants.wheel_inertia * np.eye(3) + a_t * _PI + c_r * _PI1
    damping = np.diag(-m_w @ a_mat) / s
    visc = damping - constants.gain * constants.gear_ratio * constants.k_e
    tau_c = constants.gain * nu   # nu_i = s_i tau_c / (g s_i)
    return np.array([m, i_z, *s, np.mean(visc), np.mean(tau_c), constants.wheel_inertia + a_t,
                     *visc, *tau_c])


def body_from_lumped(fit, constants, geometry):
    """Return the `BodyFit` of a `LumpedFit` for the stated ``constants`` and ``geometry``."""
    def func(theta):
        return _physical(theta, constants, geometry)

    est = delta_method(func, fit.theta, fit.cov)
    lam_t = est[7].value
    assumed = {"gear_ratio": constants.gear_ratio, "torque_constant": constants.torque_constant,
               "emf_constant": constants.k_e,
               "armature_resistance": constants.armature_resistance,
               "wheel_inertia": constants.wheel_inertia}
    return BodyFit(body_mass=est[0], yaw_inertia=est[1], spread=est[2:5],
                   viscous_friction=est[5], coulomb_friction=est[6],
                   mass_from_kappa=float(fit.kappa * lam_t), assumed=assumed,
                   viscous_per_wheel=est[8:11], coulomb_per_wheel=est[11:14])
