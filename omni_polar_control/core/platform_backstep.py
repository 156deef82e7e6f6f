"""The platform controller's backstepping law (Eq. 26 on the input map), in plain floats.

One evaluation per period at the predicted state (`platform_law`, step 4)::

    v    = -K_p Z_e - K_i int Z_e + z_d',     omega* = T v / R
    eta  = T^-1 (omega - omega*)
    a    = omega*' - T [ (T^-1)' (omega - omega*) + R Z_e + k1 eta + k2 tanh(eta / w) ]
    g U  = M_w(m^, I^) a + h(omega) + (d_emf + b^) omega* + tau_c^ tanh(omega_d / w_c)

``T``, ``T^-1`` and their rates are the closed forms of `kinematics` (columns
``s``, ``r c``, ``L 1`` of ``T``; rows ``(2/3) s``, ``(2/(3 r)) c``,
``1/(3L)`` of ``T^-1``) applied to 3-vectors directly, as
`law_engine.evaluate` does for the paper's laws: on 3x3 work, numpy's
per-call cost in CPython is several times the arithmetic.
"""

from omni_polar_control.core.kinematics import sc_vectors
from omni_polar_control.core.limits import uniform_factor
from omni_polar_control.core.platform_model import smooth_sign
from omni_polar_control.core.types import LimitFlags

_TWO_THIRDS = 2.0 / 3.0


class PolarFrame:
    """``T(r, delta)`` and ``T^-1`` as functions on 3-vectors (tuples of floats).

    Parameters
    ----------
    r : float
        The ``r`` [m] at which ``T`` is evaluated (the guarded one; nonzero).
    delta : float
        ``theta - phi`` [rad].
    big_l : float
        Wheel distance ``L`` [m].
    """

    __slots__ = ("r", "big_l", "s", "c")

    def __init__(self, r, delta, big_l):
        self.r = r
        self.big_l = big_l
        self.s, self.c = sc_vectors(delta)  # the columns s(delta), c(delta) of kinematics

    def t(self, x):
        """Return ``T x``: ``s x0 + r c x1 + L x2``."""
        x0, rx1, lx2 = x[0], self.r * x[1], self.big_l * x[2]
        return tuple(si * x0 + ci * rx1 + lx2 for si, ci in zip(self.s, self.c))

    def t_inv(self, x):
        """Return ``T^-1 x``: ``((2/3) s.x, (2/(3 r)) c.x, sum(x) / (3L))``."""
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        x0, x1, x2 = x
        return (_TWO_THIRDS * (s0 * x0 + s1 * x1 + s2 * x2),
                _TWO_THIRDS / self.r * (c0 * x0 + c1 * x1 + c2 * x2),
                (x0 + x1 + x2) / (3.0 * self.big_l))

    def t_dot(self, r_dot, delta_dot, x):
        """Return ``T' x``; ``T'`` has the columns ``-c delta'``, ``r' c + r s delta'``, 0."""
        g0 = -delta_dot * x[0] + r_dot * x[1]
        g1 = self.r * delta_dot * x[1]
        return tuple(ci * g0 + si * g1 for si, ci in zip(self.s, self.c))

    def t_inv_dot(self, r_dot, delta_dot, x):
        """Return ``(T^-1)' x``; rows ``-(2/3) c delta'``, ``a c + b s``, 0.

        ``a = -2 r' / (3 r²)``, ``b = 2 delta' / (3 r)`` (`kinematics.t_inverse_dot`).
        """
        s0, s1, s2 = self.s
        c0, c1, c2 = self.c
        x0, x1, x2 = x
        c_x = c0 * x0 + c1 * x1 + c2 * x2
        s_x = s0 * x0 + s1 * x1 + s2 * x2
        r = self.r
        return (-_TWO_THIRDS * delta_dot * c_x,
                -2.0 * r_dot / (3.0 * r * r) * c_x + 2.0 * delta_dot / (3.0 * r) * s_x,
                0.0)


def backstep(ctl, z, w, zd, zd1, zd2):
    """Evaluate the backstepping law of a `PlatformController` at the predicted state.

    Parameters
    ----------
    ctl : PlatformController
        Its configuration, estimates, integral and input map.
    z : sequence of 3 float
        Predicted pose ``[r, phi, theta]`` [m, rad, rad].
    w : sequence of 3 float
        Predicted wheel speeds [rad/s].
    zd, zd1, zd2 : sequence of 3 float
        The reference carried as far ahead, and its first two rates.

    Returns
    -------
    tuple
        ``U`` [V] (before the limit), ``omega*`` [rad/s], ``eta``, the raw pose
        error ``z - z_d`` (each 3 floats), the `LimitFlags` bits (int) and the
        ``omega*`` limit's factor.
    """
    cfg, pc = ctl.config, ctl.pcfg
    big_r = cfg.geometry.R
    r, phi, th = z
    flags = 0
    rg = r
    if r < cfg.r_min:
        rg = cfg.r_min
        flags |= LimitFlags.SMALL_R_GUARD.value
    frame = PolarFrame(rg, th - phi, cfg.geometry.L)
    kp, ki = pc.kp, pc.ki
    e_raw = (r - zd[0], phi - zd[1], th - zd[2])
    e = ctl._int.feedback_error(e_raw, r)  # less the hold tolerance, holding a pose
    v = tuple(-kpi * ei - kii * ii + di
              for kpi, kii, ei, ii, di in zip(kp, ki, e, ctl._int.value, zd1))
    w_star = tuple(x / big_r for x in frame.t(v))
    s_w, _ = uniform_factor(w_star, cfg.omega_star_limit_value)
    if s_w < 1.0:
        flags |= LimitFlags.OMEGA_STAR_LIMITED.value
    z_dot = frame.t_inv(tuple(big_r * x for x in w))
    r_dot = z_dot[0] if r >= cfg.r_min else 0.0  # inside the guard T's r is constant
    delta_dot = z_dot[2] - z_dot[1]
    v_dot = tuple(s_w * (-kpi * (zi - di) - kii * ei + ddi)
                  for kpi, kii, zi, di, ei, ddi in zip(kp, ki, z_dot, zd1, e, zd2))
    v = tuple(s_w * x for x in v)
    w_star = tuple(s_w * x for x in w_star)
    w_star_dot = tuple((a + b) / big_r for a, b in
                       zip(frame.t_dot(r_dot, delta_dot, v), frame.t(v_dot)))
    w_tilde = tuple(a - b for a, b in zip(w, w_star))
    eta = frame.t_inv(w_tilde)
    k1, k2 = pc.k1, pc.k2
    robust = smooth_sign(eta, pc.robust_width)  # tanh(eta / w)
    inner = tuple(a + big_r * ei + k1 * ni + k2 * ri for a, ei, ni, ri in
                  zip(frame.t_inv_dot(r_dot, delta_dot, w_tilde), e, eta, robust))
    accel = tuple(a - b for a, b in zip(w_star_dot, frame.t(inner)))
    m, i_c, b, tau_c = ctl._est.value
    model = pc.model
    # Coulomb friction is compensated on the reference's own wheel speeds: feedback
    # (a pose error of a count, the integral) then never flips it, and at rest it is 0.
    w_ref = tuple(s_w * x / big_r for x in frame.t(zd1))
    coulomb = smooth_sign(w_ref, pc.friction_compensation_width)
    damping = model.emf_damping + b
    gain = model.drive_gain
    u = tuple((tq + damping * ws + tau_c * cs) / gain for tq, ws, cs in
              zip(ctl._map.torque(accel, w, m, i_c), w_star, coulomb))
    return u, w_star, eta, e_raw, flags, s_w
