"""What one evaluation of a control law gives: the voltage and its diagnostics.

`LawResult` carries, besides ``U``, the intermediate signals the controllers,
the adaptation (`omni_polar_control.core.paper.adaptation`) and the published
``controller_state`` use: ``omega*`` and its rate, ``eta``, ``Z_e``, the
limit factor, the regressors and a finiteness flag.
"""

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LawResult:
    """What one evaluation of a law gives.

    Attributes
    ----------
    voltage : numpy.ndarray, shape (3,)
        Wheel voltages ``U`` [V] (no limit applied).
    alpha_hat_dot, beta_hat_dot : float
        Adaptation rates of Eqs. 33, 34 [rad/(s^3 V), 1/s^2]; 0 for the
        non-adaptive laws.
    omega_star : numpy.ndarray, shape (3,)
        Kinematic wheel-speed command ``omega*`` [rad/s] (after ``omega_star_scale``).
    omega_star_dot : numpy.ndarray, shape (3,)
        Its time derivative [rad/s^2].
    eta : numpy.ndarray, shape (3,)
        ``T^-1 (omega - omega*)`` [m/s, rad/s, rad/s].
    pose_error : numpy.ndarray, shape (3,)
        ``Z_e = z - z_d`` [m, rad, rad].
    omega_tilde : numpy.ndarray, shape (3,)
        ``omega - omega*`` [rad/s].
    omega_star_scale : float
        Factor in ``(0, 1]`` by which the kinematic command was scaled to meet
        ``omega_star_limit`` (1 when no limit acted).
    omega_star_unlimited_max : float
        ``max |omega*_i|`` before any scaling [rad/s].
    omega_feedforward_max : float
        ``max |(T z_d')_i| / R`` [rad/s]: what the reference alone asks of the wheels.
    regressor_alpha, regressor_beta : tuple of 3 float
        ``T^-1 W`` and ``T^-1 omega*`` (``W`` as in `law_engine`'s notes, including
        ``f_hat``): the directions in which ``alpha_hat``, ``beta_hat`` move
        ``eta``'; `omni_polar_control.core.paper.adaptation` normalises with them. Zeros
        for the kinematic law.
    position_error_norm : float
        ``|p - p_d|`` [m], the Euclidean distance between the measured and the
        reference positions (``r^2 + r_d^2 - 2 r r_d cos(phi - phi_d)``).
    finite : bool
        True when ``U``, ``omega*``, ``eta``, ``Z_e`` and the adaptation rates
        are all finite (one test on their sum, overflow counting as non-finite).
    """

    voltage: np.ndarray
    alpha_hat_dot: float
    beta_hat_dot: float
    omega_star: np.ndarray
    omega_star_dot: np.ndarray
    eta: np.ndarray
    pose_error: np.ndarray
    omega_tilde: np.ndarray
    omega_star_scale: float = 1.0
    omega_star_unlimited_max: float = 0.0
    omega_feedforward_max: float = 0.0
    regressor_alpha: tuple = (0.0, 0.0, 0.0)
    regressor_beta: tuple = (0.0, 0.0, 0.0)
    position_error_norm: float = 0.0
    finite: bool = True
