"""The update of the adaptive law's estimates, as one small replaceable step.

`adaptation_step` is what `AdaptiveController` calls once per period:

1. a *rule* (selected by ``ControllerConfig.adaptation_rule``) maps the law's
   evaluation to the rates ``(alpha_hat', beta_hat')``;
2. anti-windup: with ``config.anti_windup`` the rates are zeroed while ``U``
   is saturated (the law's rates assume the computed ``U`` is applied; while it
   is not, they integrate a mismatch that is not a parameter error);
3. explicit Euler over ``dt`` (the controller's period; adequate because the
   rates are evaluated once per sample anyway, and what a digital controller does);
4. projection into ``[alpha_min, alpha_max]``, ``[beta_min, beta_max]`` with
   ``config.projection`` (for a box, clipping after the Euler step is the
   discrete projection), flagging ``ALPHA_PROJECTED`` / ``BETA_PROJECTED``.

A modified law (leakage, dead zone, normalisation, ...) is a new
`AdaptationRule` member plus a function ``rule(config, alpha_hat, beta_hat,
law_result) -> (alpha_dot, beta_dot)`` registered in ``RULES``.
"""

from omni_polar_control.presets import AdaptationRule
from omni_polar_control.types import LimitFlags


def gradient_rule(config, alpha_hat, beta_hat, law_result):
    """Return the printed rates of Eqs. 33, 34 as computed by the law.

    Parameters
    ----------
    config : ControllerConfig
    alpha_hat, beta_hat : float
        Current estimates.
    law_result : LawResult
        This period's evaluation (``eta``, ``pose_error``, ``omega_star``, ...).

    Returns
    -------
    alpha_dot, beta_dot : float
    """
    return law_result.alpha_hat_dot, law_result.beta_hat_dot


RULES = {AdaptationRule.GRADIENT: gradient_rule}


def adaptation_step(config, alpha_hat, beta_hat, law_result, dt, saturated):
    """Advance the estimates by one period.

    Parameters
    ----------
    config : ControllerConfig
    alpha_hat, beta_hat : float
        Estimates used in this period's law.
    law_result : LawResult
        This period's evaluation.
    dt : float
        Period [s], >= 0.
    saturated : bool
        True if the voltage limit acted this period.

    Returns
    -------
    alpha_hat, beta_hat : float
        Estimates for the next period.
    flags : LimitFlags
        ``ALPHA_PROJECTED`` / ``BETA_PROJECTED`` if projection acted.
    """
    alpha_dot, beta_dot = RULES[config.adaptation_rule](config, alpha_hat, beta_hat, law_result)
    if config.anti_windup and saturated:
        alpha_dot = beta_dot = 0.0
    a = alpha_hat + dt * alpha_dot
    b = beta_hat + dt * beta_dot
    flags = LimitFlags.NONE
    if config.projection:
        if a < config.alpha_min or a > config.alpha_max:
            a = min(max(a, config.alpha_min), config.alpha_max)
            flags |= LimitFlags.ALPHA_PROJECTED
        if b < config.beta_min or b > config.beta_max:
            b = min(max(b, config.beta_min), config.beta_max)
            flags |= LimitFlags.BETA_PROJECTED
    return a, b, flags
