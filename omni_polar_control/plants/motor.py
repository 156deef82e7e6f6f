"""The wheel drive model of Eq. 11: ``omega_dot = alpha U - beta omega - f``.

``alpha = k_t / (J R_a r_g)`` [rad/(s² V)], ``beta = k_e k_t / (J R_a) + B / J``
[1/s], ``f = Td / (J r_g)`` [rad/s²] (docs/theory.md, Motors). The plant
that integrates it (exactly, per wheel) is `omni_polar_control.plants.eq11.Eq11Plant`,
driven by both the offline simulator and the ``sim`` hardware backend;
`wheel_acceleration` states the model (tests check the plant against it) and
`ParamSchedule` gives the plant its alpha, beta over time.
"""

import bisect
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range


@dataclass(frozen=True)
class MotorParams:
    """Parameters of the three identical drives.

    Attributes
    ----------
    alpha : float
        Input gain [rad/(s² V)], > 0. Default 0.4 (the paper's).
    beta : float
        Damping [1/s], >= 0. Default 0.4.
    """

    alpha: float = 0.4
    beta: float = 0.4

    def __post_init__(self):
        require_range("alpha", self.alpha, 0.0, low_open=True)
        require_range("beta", self.beta, 0.0)


def wheel_acceleration(omega, u, alpha, beta, f=0.0):
    """Evaluate Eq. 11 for the three wheels.

    Parameters
    ----------
    omega : array_like, shape (3,)
        Wheel speeds [rad/s].
    u : array_like, shape (3,)
        Applied voltages [V].
    alpha, beta : float or array_like, shape (3,)
        Drive parameters [rad/(s² V)], [1/s].
    f : float or array_like, shape (3,)
        Disturbance [rad/s²].

    Returns
    -------
    numpy.ndarray, shape (3,)
        ``omega_dot`` [rad/s²].
    """
    omega = np.asarray(omega, dtype=float)
    return alpha * np.asarray(u, dtype=float) - beta * omega - np.asarray(f, dtype=float)


def steady_speed(u, alpha, beta, f=0.0):
    """Return the steady wheel speed ``(alpha u - f) / beta`` [rad/s] for constant ``u``."""
    if beta <= 0:
        raise ParameterError("beta", beta, "must be > 0 for a steady speed")
    return (alpha * np.asarray(u, dtype=float) - np.asarray(f, dtype=float)) / beta


class ParamSchedule:
    """Piecewise-constant alpha, beta over time (e.g. the paper's 30–35 s jump).

    Parameters
    ----------
    base : MotorParams
        The values outside every interval.
    intervals : sequence of (t_start, t_end, MotorParams)
        Non-overlapping, sorted half-open intervals ``[t_start, t_end)`` [s].
    """

    def __init__(self, base, intervals=()):
        self.base = base
        self.intervals = sorted(intervals, key=lambda iv: iv[0])
        for i, (t0, t1, _) in enumerate(self.intervals):
            if not t1 > t0:
                raise ParameterError(f"intervals[{i}]", (t0, t1), "must have t_end > t_start")
            if i and t0 < self.intervals[i - 1][1]:
                raise ParameterError(f"intervals[{i}]", (t0, t1), "must not overlap")
        self._starts = [iv[0] for iv in self.intervals]

    def at(self, t):
        """Return ``(alpha, beta)`` in force at time ``t`` [s]."""
        i = bisect.bisect_right(self._starts, t) - 1
        if i >= 0 and t < self.intervals[i][1]:
            p = self.intervals[i][2]
        else:
            p = self.base
        return p.alpha, p.beta
