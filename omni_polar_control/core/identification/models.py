"""The models fitted to the window equations, and their free-run simulation.

Per wheel, Eq. 11 with a friction term (`fit_wheel`)::

    omega' = alpha U - beta omega - f0 - fc sign(omega)

with the friction chosen among none, constant ``f0``, Coulomb ``fc`` and
both by a Bayesian information criterion (the windows overlap, so it counts
``n / (2 m)`` independent ones). Coulomb friction and a constant term are
told apart only by a wheel that turned both ways.

The lumped wheel-space model of a coupled platform (`fit_lumped`)::

    omega' = A omega + B (U - nu sign(omega)) + c0 + kappa xi(omega)

with 3x3 ``A`` (damping), ``B`` (input), per-wheel Coulomb friction ``nu``
(as the voltage it takes at its own wheel) and the rigid
body's velocity-product term ``xi = -R P(0)^-T (-r v_b, r u_b, 0)`` of the
body twist ``(u_b, v_b, r) = R P(0)^-1 omega``, whose coefficient is
``kappa = m / lambda_t`` (`omni_polar_control.core.identification.body`). On
independent drives ``A`` and ``B`` come out diagonal.

Their free-run simulation is in `omni_polar_control.core.identification.free_run`.
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.identification.stats import estimates, least_squares, robust_rows
from omni_polar_control.core.kinematics import p_matrix


class FrictionModel(enum.Enum):
    """Which friction term of Eq. 11 a wheel's fit kept."""

    NONE = "none"
    CONSTANT = "constant"   # f0: a constant term of either sign (Eq. 11 as printed)
    COULOMB = "coulomb"     # fc sign(omega): against the motion
    BOTH = "both"


_COLUMNS = {FrictionModel.NONE: (), FrictionModel.CONSTANT: ("f0",),
            FrictionModel.COULOMB: ("fc",), FrictionModel.BOTH: ("f0", "fc")}


@dataclass
class WheelFit:
    """Eq. 11 of one wheel.

    Attributes
    ----------
    alpha, beta : Estimate
        [rad/(s² V)], [1/s].
    f0, fc : Estimate or None
        Constant and Coulomb friction [rad/s²] (None: not in the chosen model).
    friction : FrictionModel
    bic : dict of FrictionModel to float
        The criterion of every candidate (the lowest was kept).
    n_windows : int
    both_ways : bool
        The wheel turned both ways in the windows used.
    check : dict or None
        ``method`` (the other estimator, ``ls`` or ``iv``) and its ``alpha``, ``beta``.
    """

    alpha: object
    beta: object
    f0: object = None
    fc: object = None
    friction: FrictionModel = FrictionModel.NONE
    bic: dict = field(default_factory=dict)
    n_windows: int = 0
    both_ways: bool = False
    check: dict | None = None

    def params(self):
        """Return ``(alpha, beta, f0, fc)`` as floats (0 for an absent friction term)."""
        return (self.alpha.value, self.beta.value, self.f0.value if self.f0 else 0.0,
                self.fc.value if self.fc else 0.0)


def _wheel_design(win, i, model, rows, instrument=False):
    """Columns ``[-speed, volts, -phi (f0), -sign phi (fc)]`` of wheel ``i``'s rows."""
    speed = win.speed_lag[rows, i] if instrument else win.speed[rows, i]
    volts = win.injected[rows, i] if instrument else win.volts[rows, i]
    cols = [-speed, volts]
    for name in _COLUMNS[model]:
        cols.append(-win.phi[rows] if name == "f0" else -win.sign[rows, i] * win.phi[rows])
    return np.column_stack(cols)


def fit_wheel(win, i, models=tuple(FrictionModel), estimator="ls"):
    """Fit Eq. 11 of wheel ``i`` (0-based) to the windows where it moved; return `WheelFit`.

    The friction model is chosen on the least-squares fits. ``estimator``:
    ``ls`` (least squares) or ``iv`` (instruments: the injected voltage for
    the voltage, the speed of a window ``2 m + 1`` readings earlier for the
    speed); the other one's ``alpha``, ``beta`` go into ``WheelFit.check``.

    Raises
    ------
    ValueError
        If fewer than 50 windows have the wheel moving one way throughout, or
        ``iv`` without an injected signal.
    """
    if estimator not in ("ls", "iv"):
        raise ValueError(f"estimator must be ls or iv, got {estimator!r}")
    if estimator == "iv" and win.injected is None:
        raise ValueError("estimator iv needs the injected signal (the excitation topic)")
    rows = np.flatnonzero(win.moving[:, i] & win.ok)
    if rows.size < 50:
        raise ValueError(f"wheel {i + 1} moved steadily in only {rows.size} windows")
    both = bool(np.any(win.sign[rows, i] > 0) and np.any(win.sign[rows, i] < 0))
    if not both:  # Coulomb and a constant term are the same column then: keep the constant
        models = tuple(m for m in models if m in (FrictionModel.NONE, FrictionModel.CONSTANT))
    widest = FrictionModel.BOTH if both else FrictionModel.CONSTANT
    rows = rows[robust_rows(_wheel_design(win, i, widest, rows), win.y[rows, i], win.k[rows],
                            2 * win.m)]
    n_eff = max(rows.size / (2.0 * win.m), 2.0)
    y, k, lags = win.y[rows, i], win.k[rows], 2 * win.m
    best, fits = None, {}
    for model in models:
        x = _wheel_design(win, i, model, rows)
        theta, cov, e = least_squares(x, y, k, lags)
        bic = n_eff * math.log(float(np.mean(e * e))) + x.shape[1] * math.log(n_eff)
        fits[model] = (theta, cov, bic)
        if best is None or bic < fits[best][2]:
            best = model
    results = {"ls": estimates(*fits[best][:2])}
    if win.injected is not None:
        x = _wheel_design(win, i, best, rows)
        z = _wheel_design(win, i, best, rows, instrument=True)
        results["iv"] = estimates(*least_squares(x, y, k, lags, z=z)[:2])
    est = results[estimator]
    out = WheelFit(alpha=est[1], beta=est[0], friction=best, n_windows=int(rows.size),
                   bic={m.value: f[2] for m, f in fits.items()}, both_ways=both)
    for name, e in zip(_COLUMNS[best], est[2:]):
        setattr(out, name, e)
    other = "iv" if estimator == "ls" else "ls"
    if other in results:
        out.check = {"method": other, "alpha": results[other][1], "beta": results[other][0]}
    return out


def wheel_one_step(win, i, fit):
    """Return ``(y, predicted)`` of wheel ``i``'s moving windows under ``fit`` (validation)."""
    rows = np.flatnonzero(win.moving[:, i] & win.ok)
    x = _wheel_design(win, i, fit.friction, rows)
    theta = [fit.beta.value, fit.alpha.value] + [getattr(fit, n).value
                                                 for n in _COLUMNS[fit.friction]]
    return win.y[rows, i], x @ np.array(theta)


def coriolis(v, geometry, p_inv=None):
    """Return ``xi(omega)`` for wheel speeds ``v`` [rad/s], shape (..., 3), in rad/s².

    ``kappa xi`` is the body's velocity-product term seen at the wheels
    (``kappa = m / lambda_t`` [-]); ``p_inv`` is ``P(0)^-1`` if at hand.
    """
    if p_inv is None:
        p_inv = np.linalg.inv(p_matrix(0.0, geometry.L))
    flat = np.reshape(v, (-1, 3))
    nu = geometry.R * flat @ p_inv.T                    # body twist (u, v, r)
    c_hat = np.column_stack([-nu[:, 2] * nu[:, 1], nu[:, 2] * nu[:, 0], np.zeros(len(nu))])
    return (-geometry.R * c_hat @ p_inv).reshape(np.shape(v))


@dataclass
class LumpedFit:
    """The wheel-space model of the coupled platform (see the module docstring).

    Attributes
    ----------
    a, b : numpy.ndarray, shape (3, 3)
        Damping [1/s] and input [rad/(s² V)] matrices.
    nu : numpy.ndarray, shape (3,)
        Coulomb friction of each wheel as the voltage it takes [V]: ``C = -B diag(nu)``.
    c0 : numpy.ndarray, shape (3,)
        Constant terms [rad/s²].
    kappa : float
        Coefficient of ``xi`` [-].
    theta, cov : numpy.ndarray
        The 25 parameters (``a`` and ``b`` row-major, ``nu``, ``c0``, ``kappa``) and
        their covariance.
    n_windows : int
    """

    a: np.ndarray
    b: np.ndarray
    nu: np.ndarray
    c0: np.ndarray
    kappa: float
    theta: np.ndarray
    cov: np.ndarray
    n_windows: int

    @property
    def c(self):
        """The Coulomb matrix ``C = -B diag(nu)`` [rad/s²], shape (3, 3)."""
        return -self.b * self.nu[None, :]

    def diagonal(self):
        """Return ``(alpha_i, beta_i)``: wheel i's own voltage and speed, ``B_ii``, ``-A_ii``."""
        return np.diag(self.b).copy(), -np.diag(self.a).copy()


def unpack_lumped(theta):
    """Return ``(a, b, nu, c0, kappa)`` of the 25 lumped parameters."""
    return (theta[0:9].reshape(3, 3), theta[9:18].reshape(3, 3), theta[18:21],
            theta[21:24], float(theta[24]))


def fit_lumped(win, geometry, iterations=6):
    """Fit the lumped model to the windows where all three wheels moved; return `LumpedFit`.

    The Coulomb friction enters as ``C = -B diag(nu)`` (a friction torque is
    a voltage offset at its own wheel's input, coupled like the input): in
    runs where the three wheels mostly share a sign a free ``C`` could not be
    told apart wheel by wheel. The model is then bilinear; Gauss-Newton from
    ``nu = 0`` converges in a few steps (friction is a small term).

    Raises
    ------
    ValueError
        If fewer than 100 windows have all three wheels moving.
    """
    rows = np.flatnonzero(np.all(win.moving, axis=1) & win.ok)
    if rows.size < 100:
        raise ValueError(f"all three wheels moved steadily in only {rows.size} windows")
    # Outliers by a linear pass (free Coulomb columns): a window goes if any wheel's does.
    keep = np.ones(rows.size, dtype=bool)
    for i in range(3):
        x = np.column_stack([win.speed[rows], win.volts[rows],
                             win.sign[rows] * win.phi[rows, None], win.phi[rows]])
        keep &= robust_rows(x, win.y[rows, i], win.k[rows], 2 * win.m)
    rows = rows[keep]
    n = rows.size
    speed, volts, phi = win.speed[rows], win.volts[rows], win.phi[rows]
    sphi = win.sign[rows] * phi[:, None]                      # int sign(omega_j) phi
    xi = win.integrate(coriolis(win.v_int, geometry))[rows]
    y = win.y[rows].T.reshape(-1)
    k = np.concatenate([win.k[rows]] * 3)
    theta = np.zeros(25)
    for _ in range(iterations):
        a, b, nu, c0, kappa = unpack_lumped(theta)
        jac = np.zeros((3 * n, 25))
        for i in range(3):
            r = slice(i * n, (i + 1) * n)
            jac[r, 3 * i:3 * i + 3] = speed
            jac[r, 9 + 3 * i:9 + 3 * i + 3] = volts - sphi * nu[None, :]
            jac[r, 18:21] = -sphi * b[i][None, :]
            jac[r, 21 + i] = phi
            jac[r, 24] = xi[:, i]
        # The model is J theta - (the bilinear part counted twice): y_lin = y + b nu terms.
        bilinear = np.concatenate([(sphi * (b[i] * nu)[None, :]).sum(axis=1)
                                   for i in range(3)])
        step_theta, cov, _ = least_squares(jac, y - bilinear, k, 2 * win.m)
        if np.allclose(step_theta, theta, rtol=1e-9, atol=1e-12):
            theta = step_theta
            break
        theta = step_theta
    a, b, nu, c0, kappa = unpack_lumped(theta)
    return LumpedFit(a=a, b=b, nu=nu, c0=c0, kappa=kappa, theta=theta, cov=cov,
                     n_windows=int(n))


def lumped_one_step(win, fit, geometry):
    """Return ``(y, predicted)``, shape (n, 3), of the all-moving windows under ``fit``."""
    rows = np.flatnonzero(np.all(win.moving, axis=1) & win.ok)
    sphi = win.sign[rows] * win.phi[rows, None]
    xi = win.integrate(coriolis(win.v_int, geometry))[rows]
    pred = win.speed[rows] @ fit.a.T + (win.volts[rows] - sphi * fit.nu) @ fit.b.T \
        + win.phi[rows, None] * fit.c0 + fit.kappa * xi
    return win.y[rows], pred
