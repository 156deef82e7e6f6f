"""Adaptation of the platform's physical parameters from the torque prediction error.

The estimates ``p = (m, I_c, b, tau_c)`` (body mass, yaw inertia, viscous
and Coulomb friction) enter the wheel torques linearly
(`omni_polar_control.core.platform.model`)::

    g U = J a + m Y_m(a, omega) + I_c Y_I(a) + (d_emf + b) omega + tau_c sigma(omega)
        = known(a, omega) + Y(a, omega) p

The wheel-speed observer (`omni_polar_control.core.platform.observer`) keeps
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
``- leakage (p^ - p_nominal)`` (0 by default), a switching sigma outside a
trust band (below) and projection on a box (clipping after the step; flags
which estimates sit at a bound).

The trust band: within ``|p^ - p_nominal| <= band S`` (``S`` the scale of each
estimate, its nominal magnitude) the estimates learn without bias; beyond it
a strong leakage ``band_leakage`` pulls the excess back. A model that cannot
explain what the robot does (rollers, contact, a friction per wheel) keeps
feeding ``e`` one way; the gradient alone then walks an estimate to its box,
where the inflated mass raises the law's gain and its chatter. With the band
the estimate stops where that leak balances the gradient, a little past the
band, far from the box, and comes back when the excitation ends. Inside the
band nothing changes: a robot within the plausible range is learnt exactly.

`ParameterEstimator.update` runs once a period on plain Python floats (the
estimates are a list of 4): on a 3x4 regressor numpy's per-call cost is
several times the arithmetic.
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
    band : float
        The trust band, in scales ``S`` of each estimate (inf = none), >= 0.
    band_leakage : float
        [1/s] >= 0: the leakage of the part of ``p^ - p_nominal`` beyond the band.
    """

    def __init__(self, nominal, bounds, rate, excitation, dead_zone, leakage, active,
                 band=math.inf, band_leakage=0.0):
        self.value = None
        self.configure(nominal, bounds, rate, excitation, dead_zone, leakage, active,
                       band, band_leakage)
        self.reset()

    def configure(self, nominal, bounds, rate, excitation, dead_zone, leakage, active,
                  band=math.inf, band_leakage=0.0):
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
        # The same as floats for `update`: the scales of the active estimates (0 = frozen).
        self._nominal = self.nominal.tolist()
        self._lo = self.low.tolist()
        self._hi = self.high.tolist()
        self._active = [1.0 if a else 0.0 for a in self.active.tolist()]
        self._scale = self.scale.tolist()
        self._scale_active = [s * a for s, a in zip(self._scale, self._active)]
        self.band_leakage = float(band_leakage)
        self._band = [float(band) * c for c in self._scale]  # [unit of each estimate]
        if self.value is not None:
            self.value = [_clip(v, lo, hi) for v, lo, hi in zip(self.value, self._lo, self._hi)]

    def reset(self):
        """Back to the nominal values (``value``: a list of 4 floats, `ESTIMATE_NAMES` order)."""
        self.value = self.nominal.tolist()
        self.at_bound = [False] * 4

    def update(self, regressor, error, dt):
        """Advance the estimates over ``dt`` [s].

        Parameters
        ----------
        regressor : sequence of 3 sequences of 4 float
            ``Y`` (shape (3, 4)): the torque of each wheel per unit of each parameter.
        error : sequence of 3 float
            ``e`` [N·m]: the torque the model lacks.
        dt : float

        Returns
        -------
        bool
            True if some estimate was clipped to its box.
        """
        if self.rate <= 0.0 or dt <= 0.0:
            return False
        e0, e1, e2 = error
        e_norm = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if e_norm > self.dead_zone:
            # Y S column by column (S the scales of the active estimates), written out: a
            # 3x4 product in comprehensions costs several times its arithmetic.
            (y00, y01, y02, y03), (y10, y11, y12, y13), (y20, y21, y22, y23) = regressor
            s0, s1, s2, s3 = self._scale_active
            y00, y10, y20 = y00 * s0, y10 * s0, y20 * s0
            y01, y11, y21 = y01 * s1, y11 * s1, y21 * s1
            y02, y12, y22 = y02 * s2, y12 * s2, y22 * s2
            y03, y13, y23 = y03 * s3, y13 * s3, y23 * s3
            shrink = 1.0 - self.dead_zone / e_norm
            denom = self.excitation ** 2 + (
                y00 * y00 + y01 * y01 + y02 * y02 + y03 * y03
                + y10 * y10 + y11 * y11 + y12 * y12 + y13 * y13
                + y20 * y20 + y21 * y21 + y22 * y22 + y23 * y23)
            k = self.rate * dt * shrink / denom
            # S (Y S)^T e, one entry per parameter.
            c0, c1, c2, c3 = self._scale
            step = [k * c0 * (y00 * e0 + y10 * e1 + y20 * e2),
                    k * c1 * (y01 * e0 + y11 * e1 + y21 * e2),
                    k * c2 * (y02 * e0 + y12 * e1 + y22 * e2),
                    k * c3 * (y03 * e0 + y13 * e1 + y23 * e2)]
        else:
            step = [0.0, 0.0, 0.0, 0.0]
        if self.leakage > 0.0:
            k_leak = self.leakage * dt
            step = [st - k_leak * (v - n) * a for st, v, n, a in
                    zip(step, self.value, self._nominal, self._active)]
        if self.band_leakage > 0.0:
            k_out = min(1.0, self.band_leakage * dt)
            step = [st - k_out * a * _excess(v - n, w) for st, v, n, w, a in
                    zip(step, self.value, self._nominal, self._band, self._active)]
        clipped = [_clip(v + st, lo, hi) for v, st, lo, hi in
                   zip(self.value, step, self._lo, self._hi)]
        self.at_bound = [c <= lo or c >= hi for c, lo, hi in zip(clipped, self._lo, self._hi)]
        if not math.isfinite(clipped[0] + clipped[1] + clipped[2] + clipped[3]):
            return False  # keep the last finite estimates (a nan or inf makes the sum one)
        self.value = clipped
        (b0, b1, b2, b3), (a0, a1, a2, a3) = self.at_bound, self._active
        return bool(b0 and a0 or b1 and a1 or b2 and a2 or b3 and a3)

def _excess(x, width):
    """Return the part of ``x`` beyond ``[-width, width]`` (0 inside)."""
    return x - width if x > width else (x + width if x < -width else 0.0)


def _clip(x, low, high):
    """Return ``x`` clipped to ``[low, high]`` (nan stays nan, as `numpy.clip`)."""
    return low if x < low else (high if x > high else x)
