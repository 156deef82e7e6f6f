"""Theorem 1's robustness condition ``k2 >= k_max / alpha`` for a configuration.

`robustness_check` bounds ``||T^-1 f||_inf`` for a disturbance
``|f_i| <= f_bound`` down to a smallest radius and says whether the
configured ``k2`` meets the condition, and from which radius on it does.
"""

import math
import warnings
from dataclasses import dataclass

from omni_polar_control.core.errors import require_range


@dataclass(frozen=True)
class RobustnessReport:
    """Theorem 1's condition ``k2 >= k_max / alpha`` over ``r >= r_min``.

    Attributes
    ----------
    f_bound : float
        ``|f_i| <= f_bound`` [rad/s^2], independent signs.
    r_min : float
        Smallest radius considered [m].
    alpha : float
        The ``alpha`` used [rad/(s^2 V)].
    k_max : float
        ``max ||T^-1 f||_inf`` over ``r >= r_min``, every ``delta`` and sign.
    k_required : float
        ``k_max / alpha``: the smallest ``k2`` that meets the condition.
    k2 : float
        The configured ``k2``.
    satisfied : bool
        ``k2 >= k_required``.
    worst_row : int
        Row of ``T^-1`` giving ``k_max`` (0 = r, 1 = phi, 2 = theta).
    r_holds_from : float
        Smallest ``r`` [m] from which the condition holds (inf if never).
    """

    f_bound: float
    r_min: float
    alpha: float
    k_max: float
    k_required: float
    k2: float
    satisfied: bool
    worst_row: int
    r_holds_from: float


def robustness_check(config, f_bound, r_min, *, alpha=None, warn=False):
    """Evaluate ``k2 >= k_max / alpha`` for ``|f_i| <= f_bound`` and ``r >= r_min``.

    ``||T^-1 f||_inf`` is largest with each ``f_i = +-f_bound`` matching the signs
    of a row: ``f_bound`` times the row's 1-norm. Over ``delta`` the sums of
    ``|s_i|`` and ``|c_i|`` (three sines / cosines 120 deg apart in modulus)
    reach 2 at most, so the rows give ``(4/3) f``, ``4 f / (3 r)`` and ``f / L``;
    the ``phi`` row is worst at ``r = r_min``.

    Parameters
    ----------
    config : ControllerConfig
    f_bound : float
        [rad/s^2] >= 0.
    r_min : float
        [m] > 0.
    alpha : float or None
        The true (or worst-case) ``alpha``; None = ``config.alpha_nominal``.
    warn : bool
        If True and the condition fails, issue a `RuntimeWarning`.

    Returns
    -------
    RobustnessReport
    """
    f = require_range("f_bound", f_bound, 0.0)
    r_min = require_range("r_min", r_min, 0.0, low_open=True)
    a = config.alpha_nominal if alpha is None else alpha
    a = require_range("alpha", a, 0.0, low_open=True)
    rows = (4.0 / 3.0 * f, 4.0 * f / (3.0 * r_min), f / config.geometry.L)
    worst = max(range(3), key=lambda i: rows[i])
    k_max = rows[worst]
    k_req = k_max / a
    k2 = float(config.k2)
    if max(rows[0], rows[2]) / a > k2:
        r_from = math.inf
    elif f == 0.0:
        r_from = 0.0
    else:
        r_from = 4.0 * f / (3.0 * a * k2) if k2 > 0 else math.inf
    report = RobustnessReport(f, r_min, a, k_max, k_req, k2, k2 >= k_req, worst, r_from)
    if warn and not report.satisfied:
        warnings.warn(
            f"k2 = {k2} < k_max/alpha = {k_req:.3g} for |f_i| <= {f} at r >= {r_min} m "
            f"(condition holds from r = {r_from:.3g} m)",
            RuntimeWarning,
            stacklevel=2,
        )
    return report
