"""Adaptation of the platform's physical parameters from the torque prediction error.

The estimates ``p = (m, I_c, b, tau_c)`` (body mass, yaw inertia, viscous
and Coulomb friction) enter the wheel torques linearly
(`omni_polar_control.core.platform_model`)::

    g U = J a + m Y_m(a, omega) + I_c Y_I(a) + (d_emf + b) omega + tau_c sigma(omega)
        = known(a, omega) + Y(a, omega) p

The wheel-speed observer (`omni_polar_control.core.platform_observer`) keeps
``d``, the acceleration the model with ``p^`` does not explain, so the
acceleration the robot really had is ``a = a_model + d`` and the torque the
model lacks is ``e = M_w(p^) d`` (Y evaluated at that ``a``). ``e = Y (p - p^)``
to first order, and the normalised gradient

    p^' = lambda S (Y S)^T e / (e0² + |Y S|²)

(``S`` the diagonal of scales that make the parameters comparable) drives
``e`` to zero at the rate ``lambda`` whatever the level of excitation, and
slows down in proportion to ``|Y S|²`` when the motion barely excites the
parameters (``e0`` the excitation below which it does). This is the
prediction-error (indirect) form of the Lyapunov gradient of Eq. 33: it
learns from what the model mispredicts, not from the tracking error, so the
integral action, the one-sample delay or a saturated transient (whose
applied voltage the controller knows) do not bias it.

Safeguards, each from the configuration (`PlatformLawConfig`): a dead zone
(no update while ``|e|`` is under ``adaptation_dead_zone``: at rest, or with
only quantisation noise, the estimates stay), sigma-modification
``- leakage (p^ - p_nominal)`` (0 by default) and projection on a box
(clipping after the step; flags which estimates sit at a bound).
"""

import math

import numpy as np


class ParameterEstimator:
    """The estimates ``p^`` and their update (see the module docstring).

    Parameters
    ----------
    nominal : sequence of 4 float
        Initial and leakage values of ``(m, I_c, b, tau_c)``.
    bounds : sequence of 4 (low, high)
        Projection boxes.
    rate, excitation, dead_zone, leakage : float
        ``lambda`` [1/s], ``e0`` [N·m], dead zone [N·m], ``sigma`` [1/s].
    active : sequence of 4 bool
        Which estimates adapt.
    """

    def __init__(self, nominal, bounds, rate, excitation, dead_zone, leakage, active):
        self.value = None
        self.configure(nominal, bounds, rate, excitation, dead_zone, leakage, active)
        self.reset()

    def configure(self, nominal, bounds, rate, excitation, dead_zone, leakage, active):
        """Apply new settings (the parameters of the class); keep the estimates, clipped."""
        self.nominal = np.array(nominal, dtype=float)
        self.low = np.array([b[0] for b in bounds], dtype=float)
        self.high = np.array([b[1] for b in bounds], dtype=float)
        # Scales: the nominal magnitude, or a quarter of the box when the nominal is ~0.
        span = 0.25 * (self.high - self.low)
        self.scale = np.where(np.abs(self.nominal) > 0.1 * span, np.abs(self.nominal), span)
        self.rate = float(rate)
        self.excitation = float(excitation)
        self.dead_zone = float(dead_zone)
        self.leakage = float(leakage)
        self.active = np.array(active, dtype=bool)
        if self.value is not None:
            self.value = np.clip(self.value, self.low, self.high)

    def reset(self):
        """Back to the nominal values."""
        self.value = self.nominal.copy()
        self.at_bound = np.zeros(4, dtype=bool)

    def update(self, regressor, error, dt):
        """Advance the estimates over ``dt`` [s].

        Parameters
        ----------
        regressor : numpy.ndarray, shape (3, 4)
            ``Y``: the torque of each wheel per unit of each parameter.
        error : numpy.ndarray, shape (3,)
            ``e`` [N·m]: the torque the model lacks.
        dt : float

        Returns
        -------
        bool
            True if some estimate was clipped to its box.
        """
        if self.rate <= 0.0 or dt <= 0.0:
            return False
        e_norm = math.sqrt(float(error @ error))
        step = np.zeros(4)
        if e_norm > self.dead_zone:
            ys = regressor * (self.scale * self.active)
            shrink = 1.0 - self.dead_zone / e_norm
            denom = self.excitation ** 2 + float(np.sum(ys * ys))
            step = (self.rate * dt * shrink / denom) * self.scale * (ys.T @ error)
        if self.leakage > 0.0:
            step -= self.leakage * dt * (self.value - self.nominal) * self.active
        new = self.value + step
        clipped = np.clip(new, self.low, self.high)
        self.at_bound = (clipped <= self.low) | (clipped >= self.high)
        if not np.all(np.isfinite(clipped)):
            return False  # keep the last finite estimates
        self.value = clipped
        return bool(np.any(self.at_bound & self.active))
