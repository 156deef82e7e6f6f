"""Free-run simulation of the identified models: the validation and its figure.

`simulate_wheels` runs Eq. 11 per wheel, `simulate_lumped` the lumped
wheel-space model, each from the measured voltages (held over each
interval, as the DAC holds them) and the first measured speed alone; each
returns the mean simulated speed of every interval (what ``Delta q / h``
measures). `nrmse_percent` is the error in % of the measured signal.
"""

import numpy as np

from omni_polar_control.core.identification.models import coriolis
from omni_polar_control.core.kinematics import p_matrix


def _interval_volts(rec, shift):
    n = len(rec.volts)
    return rec.volts[np.clip(np.arange(1, n) - shift, 0, n - 1)]


def simulate_wheels(rec, fits, shift=0, substeps=5):
    """Run each wheel's Eq. 11 free from its first interval's speed; return (N - 1, 3).

    The result is the mean simulated speed of each interval (what ``Delta q / h``
    measures), with stiction: a wheel that stops stays stopped while
    ``|alpha U - f0| <= fc``.
    """
    u = _interval_volts(rec, shift)
    h = np.diff(rec.t)
    alpha, beta, f0, fc = (np.array(v) for v in zip(*(f.params() for f in fits)))
    w = np.diff(rec.angle[:2], axis=0)[0] / h[0]
    out = np.empty((len(h), 3))
    for j in range(len(h)):
        hs = h[j] / substeps
        e = np.exp(-beta * hs)
        g = np.where(beta > 1e-9, -np.expm1(-beta * hs) / np.where(beta > 1e-9, beta, 1.0), hs)
        drive = alpha * u[j] - f0
        acc = 0.0
        for _ in range(substeps):
            s = np.sign(w)
            start = np.where(s == 0.0, np.sign(drive) * (np.abs(drive) > fc), s)
            nxt = w * e + g * (drive - fc * start)
            stop = (s != 0.0) & (np.sign(nxt) != s)
            nxt = np.where(stop | ((s == 0.0) & (start == 0.0)), 0.0, nxt)
            acc = acc + 0.5 * (w + nxt)
            w = nxt
        out[j] = acc / substeps
    return out


def simulate_lumped(rec, fit, geometry, shift=0, substeps=10):
    """Run the lumped model free from the first interval's speed; return (N - 1, 3) means."""
    u = _interval_volts(rec, shift)
    h = np.diff(rec.t)
    w = np.diff(rec.angle[:2], axis=0)[0] / h[0]
    out = np.empty((len(h), 3))
    p_inv = np.linalg.inv(p_matrix(0.0, geometry.L))
    c_mat = fit.c
    for j in range(len(h)):
        hs = h[j] / substeps
        forced = fit.b @ u[j] + fit.c0
        acc = np.zeros(3)
        for _ in range(substeps):
            dw = fit.a @ w + forced + c_mat @ np.sign(w) \
                + fit.kappa * coriolis(w, geometry, p_inv)
            nxt = w + hs * dw
            acc += 0.5 * (w + nxt)
            w = nxt
        out[j] = acc / substeps
    return out


def nrmse_percent(measured, simulated):
    """Return ``100 rms(measured - simulated) / rms(measured)`` per column, shape (3,)."""
    err = np.sqrt(np.mean((measured - simulated) ** 2, axis=0))
    return 100.0 * err / np.sqrt(np.mean(measured ** 2, axis=0)).clip(1e-12)
