"""The engine of the paper's control laws (Eqs. 14, 20, 26, 33, 34): `evaluate`.

Everything is written with plain floats and `kinematics.PolarFrame`, the one
implementation of ``T``, ``T^-1`` and their derivatives (the platform law's
too): for 3x3 work that is about 3x faster in CPython than numpy matrices
(~10 us against ~30 us per evaluation; ``benchmarks/bench_law.py`` prints
both). The results are turned into numpy arrays once, at the end (~2 us of
the 10).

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

from omni_polar_control.core.kinematics import PolarFrame
from omni_polar_control.core.paper.law_result import LawResult
from omni_polar_control.core.types import fast_frozen, floats3

_INF = math.inf
_ZERO3 = (0.0, 0.0, 0.0)


def _sign(x, eps):
    """Return ``sgn(x)`` (``sgn(0) = 0``) for ``eps == 0``, else ``sat(x / eps)``."""
    if eps > 0.0:
        y = x / eps
        return 1.0 if y > 1.0 else (-1.0 if y < -1.0 else y)
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


def evaluate(
    z, omega, z_d, z_d_dot, z_d_ddot, alpha_hat, beta_hat, *,
    L, R, kp, k1, k2,  # noqa: N803 - the paper's symbols
    lambda_alpha=0.0, lambda_beta=0.0, boundary_layer=0.0, r_min=0.0,
    omega_star_limit=_INF, kinematic_only=False, f_hat=0.0,
):  # fmt: skip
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
    rd, phid, thd = floats3(z_d)
    kp = floats3(kp)
    alpha_hat, beta_hat = float(alpha_hat), float(beta_hat)
    guarded = not r >= r_min  # (a NaN r counts as inside, as the guard always did)
    frame = PolarFrame(r_min if guarded else r, theta - phi, L)
    e = (r - rd, phi - phid, theta - thd)
    inv_R = 1.0 / R  # noqa: N806
    zd1 = floats3(z_d_dot)
    v, ws, scale, ws_max, ff_max = _omega_star(frame, kp, e, zd1, inv_R, omega_star_limit)
    w = floats3(omega)
    wsd, delta_dot, rg_dot = _omega_star_rate(frame, kp, v, scale, w, zd1, floats3(z_d_ddot),
                                              R, inv_R, guarded)
    wt = (w[0] - ws[0], w[1] - ws[1], w[2] - ws[2])
    eta = frame.t_inv(wt)
    reg_a = reg_b = _ZERO3
    ad = bd = 0.0
    if kinematic_only:
        k = beta_hat / alpha_hat if alpha_hat != 0.0 else _INF
        u = (k * ws[0], k * ws[1], k * ws[2])
    else:
        inv_a = 1.0 / alpha_hat if alpha_hat != 0.0 else _INF
        u, wv = _voltage(frame, e, ws, wsd, wt, eta, delta_dot, rg_dot, inv_a, beta_hat, R,
                         k1, k2, boundary_layer, f_hat)
        if lambda_alpha or lambda_beta:
            reg_a, reg_b = frame.t_inv(wv), frame.t_inv(ws)
            if lambda_alpha:
                ad = lambda_alpha * inv_a * (eta[0] * reg_a[0] + eta[1] * reg_a[1]
                                             + eta[2] * reg_a[2])
            if lambda_beta:
                bd = -lambda_beta * (eta[0] * reg_b[0] + eta[1] * reg_b[1] + eta[2] * reg_b[2])
    return _result(u, ad, bd, ws, wsd, eta, e, wt, scale, ws_max, ff_max, reg_a, reg_b, r, rd)


def _omega_star(frame, kp, e, zd1, inv_R, limit):  # noqa: N803
    """Return ``v``, ``omega*`` (both limited), the factor, ``max |omega*|``, the feed-forward.

    ``v = -K_p Z_e + z_d'``, ``omega* = T v / R`` [rad/s] (Eq. 14); the feed-forward
    is ``max |T z_d'| / R`` [rad/s].
    """
    v = (-kp[0] * e[0] + zd1[0], -kp[1] * e[1] + zd1[1], -kp[2] * e[2] + zd1[2])
    t0, t1, t2 = frame.t(v)
    ws = (t0 * inv_R, t1 * inv_R, t2 * inv_R)
    f0, f1, f2 = frame.t(zd1)
    ff_max = max(abs(f0), abs(f1), abs(f2)) * inv_R
    ws_max = max(abs(ws[0]), abs(ws[1]), abs(ws[2]))
    scale = 1.0
    if ws_max > limit:
        scale = limit / ws_max
        v = (scale * v[0], scale * v[1], scale * v[2])
        ws = (scale * ws[0], scale * ws[1], scale * ws[2])
    return v, ws, scale, ws_max, ff_max


def _omega_star_rate(frame, kp, v, scale, w, zd1, zd2, R, inv_R, guarded):  # noqa: N803
    """Return ``omega*'`` [rad/s^2], ``delta'`` [rad/s] and ``r'`` [m/s] of ``T``.

    ``omega*' = (T' v + T (-K_p Z_e' + z_d'')) / R``, scaled like ``v``. The rates
    are the measured ``z' = T^-1 R omega``; ``r'`` is the one of ``T``, 0 inside
    the small-r guard (``T`` is evaluated at the constant ``r_min``).
    """
    r_dot, phi_dot, theta_dot = frame.t_inv((R * w[0], R * w[1], R * w[2]))
    delta_dot = theta_dot - phi_dot
    rg_dot = 0.0 if guarded else r_dot
    b0, b1, b2 = frame.t((scale * (-kp[0] * (r_dot - zd1[0]) + zd2[0]),
                          scale * (-kp[1] * (phi_dot - zd1[1]) + zd2[1]),
                          scale * (-kp[2] * (theta_dot - zd1[2]) + zd2[2])))
    a0, a1, a2 = frame.t_dot(rg_dot, delta_dot, v)
    return ((a0 + b0) * inv_R, (a1 + b1) * inv_R, (a2 + b2) * inv_R), delta_dot, rg_dot


def _voltage(frame, e, ws, wsd, wt, eta, delta_dot, rg_dot, inv_a, beta_hat, R, k1, k2,  # noqa: N803
             eps, f_hat):
    """Return ``U = W / alpha^ - T (k1 eta + k2 sgn eta)`` and ``W`` (each 3 floats).

    ``W = beta^ omega* + omega*' - T (R Z_e + (T^-1)' omega~) + f_hat``.
    """
    m0, m1, _ = frame.t_inv_dot(rg_dot, delta_dot, wt)
    tq0, tq1, tq2 = frame.t((R * e[0] + m0, R * e[1] + m1, R * e[2]))
    wv = (beta_hat * ws[0] + wsd[0] - tq0 + f_hat, beta_hat * ws[1] + wsd[1] - tq1 + f_hat,
          beta_hat * ws[2] + wsd[2] - tq2 + f_hat)
    h0, h1, h2 = eta
    n0, n1, n2 = frame.t((k1 * h0 + k2 * _sign(h0, eps), k1 * h1 + k2 * _sign(h1, eps),
                          k1 * h2 + k2 * _sign(h2, eps)))
    return (inv_a * wv[0] - n0, inv_a * wv[1] - n1, inv_a * wv[2] - n2), wv


def _result(u, ad, bd, ws, wsd, eta, e, wt, scale, ws_max, ff_max, reg_a, reg_b, r, rd):
    """Return the `LawResult` of one evaluation (its arrays built once, here)."""
    # One test for the whole result (nan or inf anywhere makes the sum non-finite);
    # a sum that overflows from finite terms counts as non-finite too: the safe side.
    finite = math.isfinite(u[0] + u[1] + u[2] + ws[0] + ws[1] + ws[2] + eta[0] + eta[1]
                           + eta[2] + e[0] + e[1] + e[2] + ad + bd)
    return fast_frozen(
        LawResult,
        voltage=np.array(u),
        alpha_hat_dot=ad,
        beta_hat_dot=bd,
        omega_star=np.array(ws),
        omega_star_dot=np.array(wsd),
        eta=np.array(eta),
        pose_error=np.array(e),
        omega_tilde=np.array(wt),
        omega_star_scale=scale,
        omega_star_unlimited_max=ws_max,
        omega_feedforward_max=ff_max,
        regressor_alpha=reg_a,
        regressor_beta=reg_b,
        position_error_norm=math.sqrt(max(0.0, r * r + rd * rd - 2.0 * r * rd * math.cos(e[1]))),
        finite=finite,
    )
