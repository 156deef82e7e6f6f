"""The update of the adaptive law's estimates, as one small replaceable step.

`adaptation_update` is what the adaptive controller calls once per period
with the estimates ``(alpha_hat, beta_hat, f_hat)`` it used in this period's
law (`Estimates`):

1. a *rule* (``ControllerConfig.adaptation_rule``, registered in ``RULES``)
   maps the law's evaluation to the rates ``theta' = (alpha_hat', beta_hat',
   f_hat')``:

   - ``GRADIENT``: Eqs. 33, 34 as printed, plus ``f_hat' = -lambda_f eta^T
     T^-1 1 = -lambda_f eta_theta / L`` (the same Lyapunov argument with
     ``V_3 + (f - f_hat)^2 / (2 lambda_f)``; ``T^-1 1 = (0, 0, 1/L)``).
     In the common form ``theta_i' = lambda_i g_i^T eta`` the regressors are
     ``g_alpha = T^-1 W / alpha_hat``, ``g_beta = -T^-1 omega*``,
     ``g_f = -(0, 0, 1/L)``: increasing ``theta_i`` by ``d`` changes
     ``eta'`` by ``-g_i d`` (to first order, ``alpha / alpha_hat ~ 1``).
   - ``DISCRETE``: the same update solved implicitly over one period. Over
     ``dt`` the step ``d`` changes ``eta`` by ``-dt G d``; asking the update to
     use the error *after* its own correction, ``d = Lambda dt G^T (eta - dt G
     d)``, gives ``d = (I + dt^2 Lambda G^T G)^-1 Lambda dt G^T eta``. It equals
     the gradient for small ``dt |G|`` and never overshoots for large ones
     (explicit Euler of the gradient does, which is the divergence at 100 Hz
     described in docs/theory.md, Eq. 33).

2. modifiers, each off by default: a dead zone on ``eta``, normalisation by
   ``1 + mu sum |g_i|^2``, leakage (sigma- or e-modification) towards the
   nominal values ``(alpha_nominal, beta_nominal, 0)``;
3. anti-windup while ``U`` is saturated (``config.anti_windup``): the rates
   are zeroed (``FREEZE``: the law's rates assume the computed ``U`` is
   applied; while it is not they integrate a mismatch that is no parameter
   error) or scaled by the applied fraction of ``U`` (``SCALE``); and, with
   ``adaptation_error_limit``, the estimates are held while the position
   error exceeds it (what a saturated transient leaves behind: after the
   limit stops acting, metres of pose error still drive ``eta`` for seconds,
   and the gradient turns them into estimate errors);
4. explicit Euler over ``dt`` (the controller's period);
5. projection into the configured boxes with ``config.projection`` (for a
   box, clipping after the step is the discrete projection), flagging
   ``ALPHA_PROJECTED`` / ``BETA_PROJECTED`` (``f_hat`` has no flag of its own).

A further rule is a new `AdaptationRule` member plus a function
``rule(config, estimates, law_result, dt) -> (alpha_dot, beta_dot, f_dot)``
in ``RULES``. `adaptation_step` is the two-estimate form kept for callers
written before ``f_hat`` existed.
"""

import math
from dataclasses import dataclass

from omni_polar_control.core.paper.adaptation_options import (
    AdaptationRule,
    EstimateWindup,
    Leakage,
)
from omni_polar_control.core.types import LimitFlags


@dataclass(frozen=True)
class Estimates:
    """The adaptive law's estimates.

    Attributes
    ----------
    alpha, beta : float
        ``alpha_hat`` [rad/(s^2 V)], ``beta_hat`` [1/s].
    f : float
        ``f_hat`` [rad/s^2], the constant part of the wheel disturbance
        (0 and constant when ``lambda_f = 0``).
    """

    alpha: float
    beta: float
    f: float = 0.0


def regressors(config, est, law_result):
    """Return the regressors ``(g_alpha, g_beta, g_f)``, each a tuple of 3 float.

    See the module notes: ``theta_i' = lambda_i g_i^T eta`` is the gradient
    law, and ``-g_i`` is the direction in which ``theta_i`` moves ``eta'``.
    """
    ra = law_result.regressor_alpha
    rb = law_result.regressor_beta
    inv_a = 1.0 / est.alpha if est.alpha != 0.0 else math.inf
    g_a = (ra[0] * inv_a, ra[1] * inv_a, ra[2] * inv_a)
    g_b = (-rb[0], -rb[1], -rb[2])
    g_f = (0.0, 0.0, -1.0 / config.geometry.L)
    return g_a, g_b, g_f


def _dot(u, v):
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _gains(config):
    return (config.lambda_alpha, config.lambda_beta, config.lambda_f)


def gradient_rule(config, est, law_result, dt):
    """Return the printed rates of Eqs. 33, 34 and ``f_hat' = -lambda_f eta_theta / L``.

    Parameters
    ----------
    config : ControllerConfig
    est : Estimates
        Estimates used in this period's law.
    law_result : LawResult
        This period's evaluation (``eta``, ``regressor_alpha``, ...).
    dt : float
        Period [s] (unused: the printed law is continuous).

    Returns
    -------
    alpha_dot, beta_dot, f_dot : float
    """
    f_dot = 0.0
    if config.lambda_f:
        f_dot = -config.lambda_f * float(law_result.eta[2]) / config.geometry.L
    # The law already computed Eqs. 33, 34: use them as they are (bit-identical to the paper).
    return law_result.alpha_hat_dot, law_result.beta_hat_dot, f_dot


def _solve3(m, rhs):
    """Solve the 3x3 system ``m x = rhs`` by Cramer's rule (m is close to I here)."""
    (a, b, c), (d, e, f), (g, h, i) = m
    co0, co1, co2 = e * i - f * h, f * g - d * i, d * h - e * g
    det = a * co0 + b * co1 + c * co2
    r0, r1, r2 = rhs
    x0 = (r0 * co0 + b * (f * r2 - r1 * i) + c * (r1 * h - e * r2)) / det
    x1 = (a * (r1 * i - f * r2) + r0 * co1 + c * (d * r2 - r1 * g)) / det
    x2 = (a * (e * r2 - r1 * h) + b * (r1 * g - d * r2) + r0 * co2) / det
    return x0, x1, x2


def discrete_rule(config, est, law_result, dt):
    """Return the rates of the implicit (discrete-time) form of the gradient update.

    ``d = (I + dt^2 Lambda G^T G)^-1 Lambda dt G^T eta`` and ``theta' = d / dt``
    (see the module notes). For ``dt = 0`` this is the gradient law.

    Parameters and returns as for `gradient_rule`.
    """
    gs = regressors(config, est, law_result)
    lam = _gains(config)
    eta = law_result.eta.tolist()
    grad = tuple(lam[i] * _dot(gs[i], eta) for i in range(3))
    if dt <= 0.0:
        return grad
    dt2 = dt * dt
    m = tuple(
        tuple((1.0 if i == j else 0.0) + dt2 * lam[i] * _dot(gs[i], gs[j]) for j in range(3))
        for i in range(3)
    )
    return _solve3(m, grad)


RULES = {AdaptationRule.GRADIENT: gradient_rule, AdaptationRule.DISCRETE: discrete_rule}


def _modified_rates(config, est, law_result, dt):
    """Rule, dead zone, normalisation and leakage: the rates before anti-windup."""
    rule = config.adaptation_rule
    # The common rule without the enum-keyed lookup (this runs every control period).
    ad, bd, fd = (gradient_rule if rule is AdaptationRule.GRADIENT else RULES[rule])(
        config, est, law_result, dt)
    scale = 1.0
    if config.dead_zone > 0.0:
        e = law_result.eta.tolist()
        n = max(abs(e[0]), abs(e[1]), abs(e[2]))
        scale = 0.0 if n <= config.dead_zone else 1.0 - config.dead_zone / n
    if config.normalisation > 0.0 and scale:
        g_a, g_b, g_f = regressors(config, est, law_result)
        gg = 0.0  # |G|^2 over the estimates that adapt
        if config.lambda_alpha:
            gg += _dot(g_a, g_a)
        if config.lambda_beta:
            gg += _dot(g_b, g_b)
        if config.lambda_f:
            gg += _dot(g_f, g_f)
        scale /= 1.0 + config.normalisation * gg
    ad, bd, fd = scale * ad, scale * bd, scale * fd
    if config.leakage is not Leakage.NONE and config.leakage_gain > 0.0:
        sigma = config.leakage_gain
        if config.leakage is Leakage.E_MODIFICATION:
            e = law_result.eta.tolist()
            sigma *= math.sqrt(_dot(e, e))
        # Leak only the estimates that adapt (a zero gain means "held").
        if config.lambda_alpha:
            ad -= sigma * (est.alpha - config.alpha_nominal)
        if config.lambda_beta:
            bd -= sigma * (est.beta - config.beta_nominal)
        if config.lambda_f:
            fd -= sigma * est.f
    return ad, bd, fd


def adaptation_update(config, est, law_result, dt, voltage_scale=1.0):
    """Advance the estimates by one period.

    Parameters
    ----------
    config : ControllerConfig
    est : Estimates
        Estimates used in this period's law.
    law_result : LawResult
        This period's evaluation.
    dt : float
        Period [s], >= 0.
    voltage_scale : float
        ``U_max / max |U_i|`` in ``(0, 1]`` (1 when the voltage limit did not act).

    Returns
    -------
    est : Estimates
        Estimates for the next period.
    flags : LimitFlags
        ``ALPHA_PROJECTED`` / ``BETA_PROJECTED`` if projection acted.
    """
    if law_result.position_error_norm > config.adaptation_error_limit_value:
        return est, LimitFlags.NONE
    ad, bd, fd = _modified_rates(config, est, law_result, dt)
    if config.anti_windup and voltage_scale < 1.0:
        k = 0.0 if config.estimate_windup is EstimateWindup.FREEZE else voltage_scale
        ad, bd, fd = k * ad, k * bd, k * fd
    a = est.alpha + dt * ad
    b = est.beta + dt * bd
    f = est.f + dt * fd
    flags = LimitFlags.NONE
    if config.projection:
        if a < config.alpha_min or a > config.alpha_max:
            a = min(max(a, config.alpha_min), config.alpha_max)
            flags |= LimitFlags.ALPHA_PROJECTED
        if b < config.beta_min or b > config.beta_max:
            b = min(max(b, config.beta_min), config.beta_max)
            flags |= LimitFlags.BETA_PROJECTED
        f = min(max(f, config.f_min), config.f_max)
    return Estimates(a, b, f), flags


def adaptation_step(config, alpha_hat, beta_hat, law_result, dt, saturated):
    """Advance ``alpha_hat``, ``beta_hat`` by one period (`adaptation_update` without ``f_hat``).

    Parameters
    ----------
    config : ControllerConfig
    alpha_hat, beta_hat : float
        Estimates used in this period's law.
    law_result : LawResult
    dt : float
        Period [s], >= 0.
    saturated : bool
        True if the voltage limit acted this period (``SCALE`` then acts as ``FREEZE``:
        the applied fraction is unknown here).

    Returns
    -------
    alpha_hat, beta_hat : float
    flags : LimitFlags
    """
    est, flags = adaptation_update(config, Estimates(alpha_hat, beta_hat), law_result, dt,
                                   0.0 if saturated else 1.0)  # fmt: skip
    return est.alpha, est.beta, flags
