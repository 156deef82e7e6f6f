"""The Cartesian PI baseline (Watanabe et al., the paper's ref. [19]; docs/theory.md).

With ``p = [x, y, theta]`` and the polar reference converted to Cartesian
(``p_d``, ``p_d'`` from ``z_d``, ``z_d'``)::

    omega* = P(theta) (p_d' + K_P e + K_I int e) / R,   e = p_d - p
    U      = K_w (omega* - omega) + K_wI int (omega* - omega)

Gains from `ControllerConfig` (``pi_kp = 7.5``, ``pi_ki = 2``, ``pi_kw = 25``,
``pi_kwi = 10`` by default). The ``omega*`` and voltage limits are the uniform
ones of `omni_polar_control.core.control.limits`. Conditional integration is part of this
baseline's definition, so it is on whatever ``anti_windup`` says: both
integrals advance only in periods where neither limit acted (with no limits
configured they always advance). The polar ``pose_error = z - z_d`` is
reported so that all controllers are compared on the same error; ``eta`` is 0.
Angles are used unwrapped, as measured (``e_theta = theta_d - theta``).
"""

import math

import numpy as np

from omni_polar_control.core.control.base import ControllerBase
from omni_polar_control.core.control.limits import uniform_factor
from omni_polar_control.core.kinematics import sc_vectors
from omni_polar_control.core.types import ControllerKind, LimitFlags


def cartesian_reference(z_d, z_d_dot):
    """Return ``(p_d, p_d')`` [m, rad], [m/s, rad/s] of a polar reference.

    Parameters
    ----------
    z_d, z_d_dot : sequence of 3 float
        ``[r_d, phi_d, theta_d]`` and its rate.

    Returns
    -------
    p_d, p_d_dot : numpy.ndarray, shape (3,)
    """
    r, phi, th = (float(v) for v in z_d)
    rd, phid, thd = (float(v) for v in z_d_dot)
    c, s = math.cos(phi), math.sin(phi)
    p = np.array((r * c, r * s, th))
    pd = np.array((rd * c - r * phid * s, rd * s + r * phid * c, thd))
    return p, pd


class CartesianPIController(ControllerBase):
    """Cartesian PI pose loop around PI wheel-speed loops.

    Parameters
    ----------
    config : ControllerConfig
    """

    def __init__(self, config):
        self.kind = ControllerKind.CARTESIAN_PI
        super().__init__(config)

    def _reset_state(self):
        self._int_e = (0.0, 0.0, 0.0)
        self._int_w = (0.0, 0.0, 0.0)

    def _compute(self, z, omega, ref, dt):
        # Plain floats throughout: a dozen 3-vector numpy operations cost more than the
        # arithmetic (the simulator's speed target).
        cfg = self.config
        L, R = cfg.geometry.L, cfg.geometry.R  # noqa: N806 - the paper's symbols
        r, phi, theta = z.tolist()
        rd, phid, thd = (float(v) for v in ref.z_d)
        rdd, phidd, thdd = (float(v) for v in ref.z_d_dot)
        cp, sp = math.cos(phi), math.sin(phi)
        cd, sd = math.cos(phid), math.sin(phid)
        # e = p_d - p, with p_d' from the polar reference (cartesian_reference).
        e = (rd * cd - r * cp, rd * sd - r * sp, thd - theta)
        pdd = (rdd * cd - rd * phidd * sd, rdd * sd + rd * phidd * cd, thdd)
        kp, ki, ie = cfg.pi_kp, cfg.pi_ki, self._int_e
        cmd = [pdd[i] + kp * e[i] + ki * ie[i] for i in range(3)]
        s, c = sc_vectors(theta)
        # omega* = P(theta) cmd / R, rows (s_i, c_i, L).
        w_star = [(s[i] * cmd[0] + c[i] * cmd[1] + L * cmd[2]) / R for i in range(3)]
        s_w, _ = uniform_factor(w_star, cfg.omega_star_limit_value)
        w_star = [s_w * v for v in w_star]
        wl = omega.tolist()
        w_err = [w_star[i] - wl[i] for i in range(3)]
        kw, kwi, iw = cfg.pi_kw, cfg.pi_kwi, self._int_w
        u = [kw * w_err[i] + kwi * iw[i] for i in range(3)]
        s_u, _ = uniform_factor(u, cfg.voltage_limit_value)
        u = [s_u * v for v in u]
        flags = 0
        if s_w < 1.0:
            flags |= LimitFlags.OMEGA_STAR_LIMITED.value
        if s_u < 1.0:
            flags |= LimitFlags.VOLTAGE_SATURATED.value
        if not ref.feasible:
            flags |= LimitFlags.REFERENCE_INFEASIBLE.value
        if s_w == 1.0 and s_u == 1.0 and not self.frozen:  # frozen: the drives are off
            self._int_e = tuple(ie[i] + dt * e[i] for i in range(3))
            self._int_w = tuple(iw[i] + dt * w_err[i] for i in range(3))
        pose_error = (r - rd, phi - phid, theta - thd)
        ok = math.isfinite(sum(self._int_e) + sum(self._int_w) + sum(u) + sum(w_star)
                           + sum(pose_error))
        if not ok:
            self._reset_state()  # never keep a non-finite integrator
        return (np.array(u), np.array(w_star), np.zeros(3), np.array(pose_error), flags,
                min(1.0, s_w, s_u), ok)
