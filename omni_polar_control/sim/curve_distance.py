"""Distance from points to a polar curve ``r = f(φ)``: the path-error metric's geometry.

`distance_to_curve` is what `omni_polar_control.sim.analysis.metrics` reports
as the path error; `curve_arrays` evaluates any curve on an array of angles
(also used to draw the reference curve).
"""

import numpy as np


def curve_arrays(curve, phi):
    """Return ``(f, f', f'')`` of ``curve`` on an array of angles ``phi`` [rad].

    The curve's own vectorised ``evaluate`` when it has one, else ``f``,
    ``df`` and ``ddf`` called point by point; each array has ``phi``'s shape.
    """
    ev = getattr(curve, "evaluate", None)
    if ev is not None:
        return ev(phi)
    flat = phi.ravel()
    f = np.array([curve.f(p) for p in flat]).reshape(phi.shape)
    df = np.array([curve.df(p) for p in flat]).reshape(phi.shape)
    ddf = np.array([curve.ddf(p) for p in flat]).reshape(phi.shape)
    return f, df, ddf


def distance_to_curve(curve, xy, phi_guess, window=0.6, samples=25, newton_steps=4):
    """Return the distance [m] from each point to the curve ``r = f(φ)``, locally.

    For each point, the curve is sampled over ``φ_guess ± window`` and the
    best sample is refined by Newton's method on ``d/dφ |c(φ) − p|² = 0``
    (steps clamped to the grid spacing, kept only where they reduce the
    distance).

    Parameters
    ----------
    curve : Curve
    xy : numpy.ndarray, shape (n, 2)
        Points [m].
    phi_guess : numpy.ndarray, shape (n,)
        Curve parameter near which to look [rad] (the robot's polar angle or
        the path parameter).

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    xy = np.asarray(xy, dtype=float)
    guess = np.asarray(phi_guess, dtype=float)
    if xy.size == 0:
        return np.zeros(0)
    offsets = np.linspace(-window, window, samples)
    grid = guess[:, None] + offsets[None, :]
    f, _, _ = curve_arrays(curve, grid)
    d2 = (f * np.cos(grid) - xy[:, :1]) ** 2 + (f * np.sin(grid) - xy[:, 1:]) ** 2
    best = np.nanargmin(np.where(np.isfinite(d2), d2, np.inf), axis=1)
    rows = np.arange(len(guess))
    phi = grid[rows, best]
    dist2 = d2[rows, best]
    step_max = offsets[1] - offsets[0]
    for _ in range(newton_steps):
        f, df, ddf = curve_arrays(curve, phi)
        c, s = np.cos(phi), np.sin(phi)
        ex, ey = f * c - xy[:, 0], f * s - xy[:, 1]
        tx, ty = df * c - f * s, df * s + f * c
        ax, ay = (ddf - f) * c - 2 * df * s, (ddf - f) * s + 2 * df * c
        g = ex * tx + ey * ty
        gp = tx * tx + ty * ty + ex * ax + ey * ay
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(gp > 0, -g / gp, 0.0)
        step = np.clip(np.nan_to_num(step), -step_max, step_max)
        cand = phi + step
        fc, _, _ = curve_arrays(curve, cand)
        d2c = (fc * np.cos(cand) - xy[:, 0]) ** 2 + (fc * np.sin(cand) - xy[:, 1]) ** 2
        better = np.isfinite(d2c) & (d2c < dist2)
        phi = np.where(better, cand, phi)
        dist2 = np.where(better, d2c, dist2)
    return np.sqrt(dist2)
