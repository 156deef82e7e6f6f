"""The engine of the paper's control laws (Eqs. 14, 20, 26, 33, 34): `evaluate`.

Everything is written with plain floats and the closed forms of ``T``, ``T^-1``
and their derivatives (see `kinematics`): for 3x3 work that is about 3x faster
in CPython than numpy matrices (~10 us against ~30 us per evaluation;
``benchmarks/bench_law.py`` prints both). The results are turned into numpy
arrays once, at the end (~2 us of the 10).

Readings follow ``docs/theory.md``:

- ``Z_e = z - z_d``; ``v = -K_p Z_e + z_d'``; ``omega* = T v / R`` (Eq. 14).
- measured ``z' = T^-1 R omega``, ``Z_e' = z' - z_d'``, ``delta' = theta' - phi'``.
- ``omega*' = (T' v + T (-K_p Z_e' + z_d'')) / R``.
- ``omega~ = omega - omega*``, ``eta = T^-1 omega~``.
- ``U = (b/a) omega* + omega*'/a - T (R Z_e + (T^-1)' omega~)/a - T (k1 eta + k2 sgn eta)``
  with ``(a, b) = (alpha, beta)`` (Eq. 20) or ``(alpha^, beta^)`` (Eq. 26).
- ``alpha^' = (lambda_a / alpha^) eta^T T^-1 W`` with
  ``W = beta^ omega* + omega*' - T (R Z_e + (T^-1)' omega~)``, which expands to Eq. 33;
  ``beta^' = -lambda_b eta^T T^-1 omega*`` (Eq. 34).

The laws never raise for a singular state: with ``r == 0`` (and no guard) or
``alpha^ == 0`` the affected numbers come out infinite or NaN, and the caller
(`omni_polar_control.core.controllers`) turns a non-finite result into 0 V.
"""

import math

import numpy as np

from omni_polar_control.core.kinematics import _SIN60
from omni_polar_control.core.paper.law_result import LawResult
from omni_polar_control.core.types import fast_frozen, floats3

_INF = math.inf


def _sign(x, eps):
    """Return ``sgn(x)`` (``sgn(0) = 0``) for ``eps == 0``, else ``sat(x / eps)``."""
    if eps > 0.0:
        y = x / eps
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def evaluate(
    z,
    omega,
    z_d,
    z_d_dot,
    z_d_ddot,
    alpha_hat,
    beta_hat,
    *,
    L,  # noqa: N803 - the paper's symbol
    R,  # noqa: N803
    kp,
    k1,
    k2,
    lambda_alpha=0.0,
    lambda_beta=0.0,
    boundary_layer=0.0,
    r_min=0.0,
    omega_star_limit=_INF,
    kinematic_only=False,
    f_hat=0.0,
):
    """Evaluate the backstepping law with every option (the engine of the public laws).

    Parameters
    ----------
    z, omega, z_d, z_d_dot, z_d_ddot : sequence of 3 float
        Pose ``[r, phi, theta]`` [m, rad, rad], wheel speeds [rad/s], the
        reference and its first two derivatives.
    alpha_hat, beta_hat : float
        The ``alpha``, ``beta`` the law uses [rad/(s^2 V)], [1/s].
    L, R : float
        Geometry [m].
    kp : sequence of 3 float
        Diagonal of ``K_p`` [1/s].
    k1, k2 : float
        Backstepping gains [1/s], [V s/m or V] (units follow ``T``).
    lambda_alpha, lambda_beta : float
        Adaptation gains; 0 gives zero rates.
    boundary_layer : float
        ``eps >= 0``: ``sgn(eta)`` becomes ``sat(eta / eps)``; 0 is the printed law.
    r_min : float
        Small-r guard [m]: ``T``, ``T^-1`` and their rates are evaluated at
        ``max(r, r_min)`` (and, inside the guard, with ``r`` held so its rate in
        ``T'``, ``(T^-1)'`` is 0); ``Z_e`` and the measured ``r'`` keep the
        measured values. 0 = no guard.
    omega_star_limit : float
        If ``max |omega*_i|`` exceeds it, the kinematic command ``v`` and its
        rate are scaled by one factor so ``omega*`` keeps its direction.
    kinematic_only : bool
        If True, ``voltage = (beta_hat / alpha_hat) omega*`` (Eq. 14 through a
        velocity drive) and the adaptation rates are 0.
    f_hat : float
        Estimate of the constant part of the disturbance ``f`` [rad/s^2], the
        same on every wheel (not in the paper): ``W`` gains ``+ f_hat`` per
        wheel, so ``U`` cancels it. 0 is the printed law.

    Returns
    -------
    LawResult
    """
    r, phi, theta = floats3(z)
    w0, w1, w2 = floats3(omega)
    rd, phid, thd = floats3(z_d)
    rdd, phidd, thdd = floats3(z_d_dot)
    a0, a1, a2 = floats3(z_d_ddot)
    kp0, kp1, kp2 = floats3(kp)
    alpha_hat = float(alpha_hat)
    beta_hat = float(beta_hat)

    rg = r if r >= r_min else r_min
    inv_r = 1.0 / rg if rg != 0.0 else _INF
    delta = theta - phi
    sd = math.sin(delta)
    cd = math.cos(delta)
    hs, hc, qs, qc = 0.5 * sd, 0.5 * cd, _SIN60 * sd, _SIN60 * cd
    # Columns of T: s, rg * c, L * 1 (see kinematics); rows of T^-1: 2/3 s, 2/(3 rg) c, 1/(3L).
    s0, s1, s2 = -sd, hs - qc, qc + hs
    c0, c1, c2 = cd, -(hc + qs), qs - hc
    inv_R = 1.0 / R  # noqa: N806

    e0, e1, e2 = r - rd, phi - phid, theta - thd
    v0 = -kp0 * e0 + rdd
    v1 = -kp1 * e1 + phidd
    v2 = -kp2 * e2 + thdd
    rv1 = rg * v1
    ws0 = (s0 * v0 + c0 * rv1 + L * v2) * inv_R
    ws1 = (s1 * v0 + c1 * rv1 + L * v2) * inv_R
    ws2 = (s2 * v0 + c2 * rv1 + L * v2) * inv_R
    rphidd = rg * phidd
    ff_max = max(
        abs(s0 * rdd + c0 * rphidd + L * thdd),
        abs(s1 * rdd + c1 * rphidd + L * thdd),
        abs(s2 * rdd + c2 * rphidd + L * thdd),
    ) * inv_R
    ws_max = max(abs(ws0), abs(ws1), abs(ws2))
    scale = 1.0
    if ws_max > omega_star_limit:
        scale = omega_star_limit / ws_max
        v0, v1, v2 = scale * v0, scale * v1, scale * v2
        ws0, ws1, ws2 = scale * ws0, scale * ws1, scale * ws2

    # Measured polar rates z' = T^-1 R omega.
    rw0, rw1, rw2 = R * w0, R * w1, R * w2
    r_dot = (2.0 / 3.0) * (s0 * rw0 + s1 * rw1 + s2 * rw2)
    phi_dot = (2.0 / 3.0) * inv_r * (c0 * rw0 + c1 * rw1 + c2 * rw2)
    theta_dot = (rw0 + rw1 + rw2) / (3.0 * L)
    delta_dot = theta_dot - phi_dot
    # Inside the guard T is evaluated at the constant r_min, so its r-rate is 0.
    rg_dot = r_dot if r >= r_min else 0.0

    # omega*' = (T' v + T (-K_p Z_e' + z_d'')) / R, scaled like v.
    b0 = scale * (-kp0 * (r_dot - rdd) + a0)
    b1 = scale * (-kp1 * (phi_dot - phidd) + a1)
    b2 = scale * (-kp2 * (theta_dot - thdd) + a2)
    # T' columns: -c delta', r' c + rg s delta'.
    g0 = -delta_dot * v0 + rg_dot * v1
    g1 = rg * delta_dot * v1
    rb1 = rg * b1
    wsd0 = (c0 * g0 + s0 * g1 + s0 * b0 + c0 * rb1 + L * b2) * inv_R
    wsd1 = (c1 * g0 + s1 * g1 + s1 * b0 + c1 * rb1 + L * b2) * inv_R
    wsd2 = (c2 * g0 + s2 * g1 + s2 * b0 + c2 * rb1 + L * b2) * inv_R

    wt0, wt1, wt2 = w0 - ws0, w1 - ws1, w2 - ws2
    s_wt = s0 * wt0 + s1 * wt1 + s2 * wt2
    c_wt = c0 * wt0 + c1 * wt1 + c2 * wt2
    eta0 = (2.0 / 3.0) * s_wt
    eta1 = (2.0 / 3.0) * inv_r * c_wt
    eta2 = (wt0 + wt1 + wt2) / (3.0 * L)

    reg_a = reg_b = (0.0, 0.0, 0.0)
    if kinematic_only:
        k = beta_hat / alpha_hat if alpha_hat != 0.0 else _INF
        u = (k * ws0, k * ws1, k * ws2)
        ad = bd = 0.0
    else:
        # (T^-1)' omega~: rows -(2/3) c delta', -(2 r'/(3 rg^2)) c + (2/(3 rg)) s delta'.
        m0 = -(2.0 / 3.0) * delta_dot * c_wt
        m1 = (2.0 / 3.0) * inv_r * (-rg_dot * inv_r * c_wt + delta_dot * s_wt)
        # q = R Z_e + (T^-1)' omega~ (third row of (T^-1)' is zero).
        q0, q1, q2 = R * e0 + m0, R * e1 + m1, R * e2
        rq1 = rg * q1
        tq0 = s0 * q0 + c0 * rq1 + L * q2
        tq1 = s1 * q0 + c1 * rq1 + L * q2
        tq2 = s2 * q0 + c2 * rq1 + L * q2
        # W = beta^ omega* + omega*' - T q; U = W / alpha^ - T (k1 eta + k2 sgn eta).
        wv0 = beta_hat * ws0 + wsd0 - tq0 + f_hat
        wv1 = beta_hat * ws1 + wsd1 - tq1 + f_hat
        wv2 = beta_hat * ws2 + wsd2 - tq2 + f_hat
        n0 = k1 * eta0 + k2 * _sign(eta0, boundary_layer)
        n1 = k1 * eta1 + k2 * _sign(eta1, boundary_layer)
        n2 = k1 * eta2 + k2 * _sign(eta2, boundary_layer)
        rn1 = rg * n1
        inv_a = 1.0 / alpha_hat if alpha_hat != 0.0 else _INF
        u = (
            inv_a * wv0 - (s0 * n0 + c0 * rn1 + L * n2),
            inv_a * wv1 - (s1 * n0 + c1 * rn1 + L * n2),
            inv_a * wv2 - (s2 * n0 + c2 * rn1 + L * n2),
        )
        if lambda_alpha or lambda_beta:
            # T^-1 x = ((2/3) s.x, (2/(3 rg)) c.x, sum(x) / (3L)).
            def tinv(x0, x1, x2):
                return (
                    (2.0 / 3.0) * (s0 * x0 + s1 * x1 + s2 * x2),
                    (2.0 / 3.0) * inv_r * (c0 * x0 + c1 * x1 + c2 * x2),
                    (x0 + x1 + x2) / (3.0 * L),
                )

            reg_a = tinv(wv0, wv1, wv2)
            reg_b = tinv(ws0, ws1, ws2)
            if lambda_alpha:
                ad = lambda_alpha * inv_a * (eta0 * reg_a[0] + eta1 * reg_a[1] + eta2 * reg_a[2])
            else:
                ad = 0.0
            if lambda_beta:
                bd = -lambda_beta * (eta0 * reg_b[0] + eta1 * reg_b[1] + eta2 * reg_b[2])
            else:
                bd = 0.0
        else:
            ad = bd = 0.0

    # One test for the whole result (nan or inf anywhere makes the sum non-finite);
    # a sum that overflows from finite terms counts as non-finite too: the safe side.
    finite = math.isfinite(u[0] + u[1] + u[2] + ws0 + ws1 + ws2 + eta0 + eta1 + eta2
                           + e0 + e1 + e2 + ad + bd)
    return fast_frozen(
        LawResult,
        voltage=np.array(u),
        alpha_hat_dot=ad,
        beta_hat_dot=bd,
        omega_star=np.array((ws0, ws1, ws2)),
        omega_star_dot=np.array((wsd0, wsd1, wsd2)),
        eta=np.array((eta0, eta1, eta2)),
        pose_error=np.array((e0, e1, e2)),
        omega_tilde=np.array((wt0, wt1, wt2)),
        omega_star_scale=scale,
        omega_star_unlimited_max=ws_max,
        omega_feedforward_max=ff_max,
        regressor_alpha=reg_a,
        regressor_beta=reg_b,
        position_error_norm=math.sqrt(max(0.0, r * r + rd * rd - 2.0 * r * rd * math.cos(e1))),
        finite=finite,
    )
