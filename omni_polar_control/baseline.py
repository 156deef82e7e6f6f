"""The Cartesian PI baseline (Watanabe et al., the paper's ref. [19]; EQUATIONS.md).

With ``p = [x, y, theta]`` and the polar reference converted to Cartesian
(``p_d``, ``p_d'`` from ``z_d``, ``z_d'``)::

    omega* = P(theta) (p_d' + K_P e + K_I int e) / R,   e = p_d - p
    U      = K_w (omega* - omega) + K_wI int (omega* - omega)

Gains from `ControllerConfig` (``pi_kp = 7.5``, ``pi_ki = 2``, ``pi_kw = 25``,
``pi_kwi = 10`` by default). The ``omega*`` and voltage limits are the uniform
ones of `omni_polar_control.limits`. Conditional integration is part of this
baseline's definition, so it is on whatever ``anti_windup`` says: both
integrals advance only in periods where neither limit acted (with no limits
configured they always advance). The polar ``pose_error = z - z_d`` is
reported so that all controllers are compared on the same error; ``eta`` is 0.
Angles are used unwrapped, as measured (``e_theta = theta_d - theta``).
"""

import math

import numpy as np

from omni_polar_control.kinematics import sc_vectors
from omni_polar_control.limits import ControllerBase, scale_uniform
from omni_polar_control.types import ControlOutput, LimitFlags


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
        from omni_polar_control.controllers import ControllerKind

        self.kind = ControllerKind.CARTESIAN_PI
        super().__init__(config)

    def _reset_state(self):
        self._int_e = np.zeros(3)
        self._int_w = np.zeros(3)

    def _compute(self, z, omega, ref, dt):
        cfg = self.config
        L, R = cfg.geometry.L, cfg.geometry.R  # noqa: N806 - the paper's symbols
        r, phi, theta = float(z[0]), float(z[1]), float(z[2])
        p = np.array((r * math.cos(phi), r * math.sin(phi), theta))
        p_d, p_d_dot = cartesian_reference(ref.z_d, ref.z_d_dot)
        e = p_d - p
        cmd = p_d_dot + cfg.pi_kp * e + cfg.pi_ki * self._int_e
        s, c = sc_vectors(theta)
        p_mat = np.array((s, c, (L, L, L))).T
        w_star, s_w = scale_uniform(p_mat @ cmd / R, cfg.omega_star_limit_value)
        w_err = w_star - omega
        u, s_u = scale_uniform(cfg.pi_kw * w_err + cfg.pi_kwi * self._int_w,
                               cfg.voltage_limit_value)  # fmt: skip
        flags = LimitFlags.NONE
        if s_w < 1.0:
            flags |= LimitFlags.OMEGA_STAR_LIMITED
        if s_u < 1.0:
            flags |= LimitFlags.VOLTAGE_SATURATED
        if not ref.feasible:
            flags |= LimitFlags.REFERENCE_INFEASIBLE
        if s_w == 1.0 and s_u == 1.0:
            self._int_e = self._int_e + dt * e
            self._int_w = self._int_w + dt * w_err
        out = ControlOutput(
            voltage=u,
            omega_star=w_star,
            eta=np.zeros(3),
            pose_error=z - np.asarray(ref.z_d, dtype=float),
            estimates={},
            flags=flags,
            speed_scale=min(1.0, s_w, s_u),
        )
        ok = bool(np.all(np.isfinite(self._int_e)) and np.all(np.isfinite(self._int_w)))
        if not ok:
            self._reset_state()  # never keep a non-finite integrator
        return out, ok
