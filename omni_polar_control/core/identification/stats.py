"""The statistics of the identification: least squares with overlapping windows, intervals.

`least_squares` solves the window equations (or by instruments) with a
covariance that allows for the overlap of neighbouring windows (Newey-West,
Bartlett weights up to ``lags`` windows apart: windows whose centres are
closer than that share readings, so their errors are correlated).
`robust_rows` leaves out gross outliers first; `estimates` and
`delta_method` turn a covariance into 95 % intervals.
"""

import math
from dataclasses import dataclass

import numpy as np

Z95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution
OUTLIER = 6.0           # residuals beyond this many robust standard deviations: left out


@dataclass(frozen=True)
class Estimate:
    """A value with its 95 % confidence half-width."""

    value: float
    half_width: float

    @property
    def relative(self):
        """Half-width over the magnitude of the value (inf for 0)."""
        return self.half_width / abs(self.value) if self.value else math.inf

    def __format__(self, spec):
        spec = spec or ".4g"
        return f"{self.value:{spec}} +- {self.half_width:{spec}}"



def least_squares(x, y, k, lags, z=None):
    """Solve ``y = x theta`` (or by instruments ``z``) with a window-overlap covariance.

    Parameters
    ----------
    x : numpy.ndarray, shape (n, p)
    y : numpy.ndarray, shape (n,)
    k : numpy.ndarray of int, shape (n,)
        Centre reading of each row (rows whose centres are closer than
        ``lags`` share noise).
    lags : int
    z : numpy.ndarray, shape (n, p), or None
        Instruments (None: plain least squares, ``z = x``).

    Returns
    -------
    theta : numpy.ndarray, shape (p,)
    cov : numpy.ndarray, shape (p, p)
    residual : numpy.ndarray, shape (n,)
    """
    z = x if z is None else z
    scale = np.sqrt(np.sum(x * x, axis=0))
    scale[scale == 0.0] = 1.0
    xs, zs = x / scale, z / np.sqrt(np.sum(z * z, axis=0)).clip(1e-300)
    a = zs.T @ xs
    theta_s = np.linalg.solve(a, zs.T @ y) if z is not x else \
        np.linalg.lstsq(xs, y, rcond=None)[0]
    e = y - xs @ theta_s
    g = zs * e[:, None]
    full = np.zeros((int(k.max() - k.min()) + 1, x.shape[1]))
    np.add.at(full, k - k.min(), g)
    s = full.T @ full
    for lag in range(1, lags + 1):
        c = full[lag:].T @ full[:-lag]
        s += (1.0 - lag / (lags + 1.0)) * (c + c.T)
    a_inv = np.linalg.pinv(a)
    cov_s = a_inv @ s @ a_inv.T
    return theta_s / scale, cov_s / np.outer(scale, scale), e


def robust_rows(x, y, k, lags, z=None):
    """Return the rows to fit: all but residuals beyond `OUTLIER` robust deviations.

    One least-squares pass; the deviation is ``1.4826 median |e - median e|``.
    A glitch (a counter misread, a stalled process) then costs its windows,
    not the fit.
    """
    e = least_squares(x, y, k, lags, z)[2]
    dev = 1.4826 * float(np.median(np.abs(e - np.median(e))))
    return np.abs(e - np.median(e)) <= OUTLIER * dev if dev > 0.0 else np.ones(len(y), bool)


def estimates(theta, cov):
    """Return `Estimate` objects for each entry of ``theta`` with covariance ``cov``."""
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    return [Estimate(float(v), float(Z95 * s)) for v, s in zip(theta, sd)]


def delta_method(func, theta, cov, step=1e-6):
    """Return `Estimate` objects of ``func(theta)`` (a vector) by a numerical Jacobian."""
    theta = np.asarray(theta, dtype=float)
    f0 = np.asarray(func(theta), dtype=float)
    jac = np.empty((f0.size, theta.size))
    for i in range(theta.size):
        d = step * max(abs(theta[i]), 1e-3)
        tp = theta.copy()
        tp[i] += d
        jac[:, i] = (np.asarray(func(tp), dtype=float) - f0) / d
    return estimates(f0, jac @ cov @ jac.T)
