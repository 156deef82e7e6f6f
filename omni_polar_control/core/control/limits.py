"""Practical limits shared by every controller: soft start and uniform saturation.

Rules (documented here once, applied by `base.ControllerBase` and the laws):

- **Voltage limit.** If ``max |U_i| > U_max`` the whole vector is scaled by
  ``U_max / max |U_i|``: the wheels keep their ratios, so the platform keeps
  its direction of motion and only slows down (clipping each wheel would
  turn it).
- **omega* limit.** The same uniform scaling of the kinematic command, done
  inside the law (`omni_polar_control.core.paper.law_engine.evaluate`) so ``omega*'`` and the
  backstepping terms stay consistent with the scaled command.
- **speed_scale.** ``min(1, s_omega, s_U)`` with ``s_omega = omega*_max /
  max |omega*_i|`` and ``s_U = U_max / max |U_i|`` (each 1 when its limit did
  not act): the fraction of its speed the reference may keep. A
  path-following reference advances its parameter by that fraction, so it
  slows exactly as much as the wheels had to be slowed.
- **Soft start.** Over ``soft_start_time_s`` after reset the reference is
  ``z0 + w(s) (z_ref - z0)`` with ``s = (t - t0)/T`` and the quintic
  ``w = 10 s^3 - 15 s^4 + 6 s^5`` (``w, w', w''`` are 0 at ``s = 0`` and
  ``w = 1``, ``w' = w'' = 0`` at ``s = 1``), with the exact first and second
  derivatives, so the law starts with zero pose error and the transition
  has continuous velocity and acceleration. Angles blend as the unwrapped
  numbers they are (no re-wrapping), as the law uses them.
- **Smoothed speed_scale** (``speed_scale_time_constant > 0``). The raw
  factor reacts within one period to a ``U`` that itself reacts within one
  period to the reference's rate: sampled, that loop can oscillate
  (``speed_scale`` 1 -> 0.6 -> 1 ... and ``U`` swinging between the limits).
  The published factor is then the raw one passed through a first-order lag
  ``s += (dt / tau) (s_raw - s)`` (``dt / tau`` capped at 1), so the path's
  rate changes smoothly. 0 = the raw factor.
"""

import math

import numpy as np

from omni_polar_control.core.types import ReferenceSample


def quintic_weight(s):
    """Return ``(w, dw/ds, d2w/ds2)`` of the smooth step ``10 s^3 - 15 s^4 + 6 s^5``.

    Clamped: ``(0, 0, 0)`` for ``s <= 0`` and ``(1, 0, 0)`` for ``s >= 1``.
    """
    if s <= 0.0:
        return 0.0, 0.0, 0.0
    if s >= 1.0:
        return 1.0, 0.0, 0.0
    s2 = s * s
    w = s2 * s * (10.0 - 15.0 * s + 6.0 * s2)
    dw = 30.0 * s2 * (1.0 - 2.0 * s + s2)
    ddw = 60.0 * s * (1.0 - 3.0 * s + 2.0 * s2)
    return w, dw, ddw


def soft_start(reference, z0, elapsed, duration):
    """Blend ``reference`` from the pose ``z0`` over ``duration`` seconds.

    Parameters
    ----------
    reference : ReferenceSample
        The real reference at this instant.
    z0 : numpy.ndarray, shape (3,)
        Pose measured at reset [m, rad, rad].
    elapsed : float
        Time since reset [s].
    duration : float
        Soft-start time [s]; <= 0 disables.

    Returns
    -------
    sample : ReferenceSample
        The blended reference (``reference`` itself once the blend is over).
    active : bool
        True while blending.
    """
    if duration <= 0.0 or elapsed >= duration:
        return reference, False
    w, dw, ddw = quintic_weight(elapsed / duration)
    dw /= duration
    ddw /= duration * duration
    with np.errstate(all="ignore"):  # absurd inputs overflow to inf: the law then gives 0 V
        diff = np.asarray(reference.z_d, dtype=float) - z0
        zd = np.asarray(reference.z_d_dot, dtype=float)
        zdd = np.asarray(reference.z_d_ddot, dtype=float)
        blended = ReferenceSample(
            t=reference.t,
            z_d=z0 + w * diff,
            # d/dt [z0 + w (z_ref - z0)] = w' (z_ref - z0) + w z_ref'
            z_d_dot=dw * diff + w * zd,
            z_d_ddot=ddw * diff + 2.0 * dw * zd + w * zdd,
            kind=reference.kind,
            path_parameter=reference.path_parameter,
            feasible=reference.feasible,
        )
    return blended, True


def uniform_factor(values, limit):
    """Return ``(factor, peak)`` of the uniform limit for a 3-sequence of floats.

    ``peak = max |v_i|``; ``factor = limit / peak`` when ``peak > limit``, else 1,
    so ``factor * v`` keeps the direction of ``v`` with ``max |.| <= limit``.

    Parameters
    ----------
    values : sequence of 3 float
    limit : float
        > 0; inf = no limit.

    Returns
    -------
    factor : float
        In ``(0, 1]``; 1 when nothing is scaled.
    peak : float
    """
    v0, v1, v2 = values
    peak = max(abs(v0), abs(v1), abs(v2))
    return (limit / peak if peak > limit else 1.0), peak


def all_finite(*arrays):
    """Return True if every element of every array (or sequence of floats) is finite.

    One ``math.isfinite`` on the sum of everything: a nan or an inf anywhere
    makes the sum non-finite (``inf - inf`` is nan). Finite values whose sum
    overflows (magnitudes near 1e308) also count as non-finite: the safe side,
    since every caller then commands 0 V. For a handful of 3-vectors per
    control step this is several times faster than a test per element.
    """
    total = 0.0
    for a in arrays:
        total += sum(a.ravel().tolist() if isinstance(a, np.ndarray) else a)
    return math.isfinite(total)


def finite_or_zero(x):
    """Return ``x`` as a float array with non-finite entries set to 0."""
    a = np.asarray(x, dtype=float)
    return np.where(np.isfinite(a), a, 0.0)
