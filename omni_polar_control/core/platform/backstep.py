"""The platform controller's backstepping law (Eq. 26 on the input map), in plain floats.

One evaluation per period at the predicted state (`platform_law`, step 4)::

    v    = -K_p Z_e - K_i int Z_e + z_d',     omega* = T v / R
    eta  = T^-1 (omega - omega*)
    a    = omega*' - T [ (T^-1)' (omega - omega*) + R Z_e + k1 eta + k2 tanh(eta / w) ]
    g U  = M_w(m^, I^) a + h(omega) + (d_emf + b^) omega* + tau_c^ tanh(omega_d / w_c)

``T``, ``T^-1`` and their rates are `kinematics.PolarFrame`'s, applied to
3-vectors directly, as `law_engine.evaluate` does for the paper's laws: on 3x3
work, numpy's per-call cost in CPython is several times the arithmetic.
"""

from typing import NamedTuple

from omni_polar_control.core.control.limits import uniform_factor
from omni_polar_control.core.kinematics import PolarFrame
from omni_polar_control.core.platform.model import smooth_sign
from omni_polar_control.core.types import LimitFlags


class Backstep(NamedTuple):
    """What one evaluation of `backstep` gives (3-vectors as tuples of 3 float)."""

    voltage: tuple
    """``U`` [V], before the voltage limit."""
    omega_star: tuple
    """``omega*`` [rad/s], after its limit."""
    eta: tuple
    """``T^-1 (omega - omega*)`` [m/s, rad/s, rad/s]."""
    pose_error: tuple
    """The raw pose error ``z - z_d`` [m, rad, rad] (at the predicted state)."""
    flags: int
    """`LimitFlags` bits of the law (small-r guard, ``omega*`` limit)."""
    omega_star_factor: float
    """The ``omega*`` limit's factor in (0, 1]."""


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
    Backstep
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
    (kp0, kp1, kp2), (ki0, ki1, ki2) = pc.kp, pc.ki
    rd, phid, thd = zd
    e_raw = (r - rd, phi - phid, th - thd)
    e0, e1, e2 = ctl._int.feedback_error(e_raw, r)  # less the hold tolerance, holding
    n0, n1, n2 = ctl._int.value
    f0, f1, f2 = zd1
    g0, g1, g2 = zd2
    # Written out per component: generators would cost more than the arithmetic here.
    v = (-kp0 * e0 - ki0 * n0 + f0, -kp1 * e1 - ki1 * n1 + f1, -kp2 * e2 - ki2 * n2 + f2)
    t0, t1, t2 = frame.t(v)
    w_star = (t0 / big_r, t1 / big_r, t2 / big_r)
    s_w, _ = uniform_factor(w_star, cfg.omega_star_limit_value)
    if s_w < 1.0:
        flags |= LimitFlags.OMEGA_STAR_LIMITED.value
    w0, w1, w2 = w
    r_dot, phi_dot, th_dot = frame.t_inv((big_r * w0, big_r * w1, big_r * w2))
    delta_dot = th_dot - phi_dot
    rg_dot = r_dot if r >= cfg.r_min else 0.0  # inside the guard T's r is constant
    v_dot = (s_w * (-kp0 * (r_dot - f0) - ki0 * e0 + g0),
             s_w * (-kp1 * (phi_dot - f1) - ki1 * e1 + g1),
             s_w * (-kp2 * (th_dot - f2) - ki2 * e2 + g2))
    v = (s_w * v[0], s_w * v[1], s_w * v[2])
    ws0, ws1, ws2 = s_w * w_star[0], s_w * w_star[1], s_w * w_star[2]
    a0, a1, a2 = frame.t_dot(rg_dot, delta_dot, v)
    b0, b1, b2 = frame.t(v_dot)
    w_tilde = (w0 - ws0, w1 - ws1, w2 - ws2)
    h0, h1, h2 = frame.t_inv(w_tilde)  # eta
    k1, k2 = pc.k1, pc.k2
    q0, q1, q2 = smooth_sign((h0, h1, h2), pc.robust_width)  # tanh(eta / w)
    m0, m1, m2 = frame.t_inv_dot(rg_dot, delta_dot, w_tilde)
    c0, c1, c2 = frame.t((m0 + big_r * e0 + k1 * h0 + k2 * q0,
                          m1 + big_r * e1 + k1 * h1 + k2 * q1,
                          m2 + big_r * e2 + k1 * h2 + k2 * q2))
    # a = omega*' - T [(T^-1)' omega~ + R Z_e + k1 eta + k2 tanh(eta / w)]
    accel = ((a0 + b0) / big_r - c0, (a1 + b1) / big_r - c1, (a2 + b2) / big_r - c2)
    m, i_c, b, tau_c = ctl._est.value
    # Coulomb friction is compensated on the reference's own wheel speeds: feedback
    # (a pose error of a count, the integral) then never flips it, and at rest it is 0.
    d0, d1, d2 = frame.t(zd1)
    cs0, cs1, cs2 = smooth_sign((s_w * d0 / big_r, s_w * d1 / big_r, s_w * d2 / big_r),
                                pc.friction_compensation_width)
    gain, emf = ctl.drive  # the model's drive_gain and emf_damping
    damping = emf + b
    tq0, tq1, tq2 = ctl._map.torque(accel, w, m, i_c)
    u = ((tq0 + damping * ws0 + tau_c * cs0) / gain, (tq1 + damping * ws1 + tau_c * cs1) / gain,
         (tq2 + damping * ws2 + tau_c * cs2) / gain)
    return Backstep(u, (ws0, ws1, ws2), (h0, h1, h2), e_raw, flags, s_w)
