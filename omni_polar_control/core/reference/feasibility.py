"""Can the wheels follow a reference? Rim speeds (Eq. 8) and peak speeds.

`rim_speeds` maps a polar pose rate to the wheel rim speeds ``R ω = T ż``;
the references call `rim_speed_tuple` per sample to mark samples that need a
wheel faster than their limit. `peak_speed`, `peak_wheel_speed` and
`exceeds_wheel_limit` sample a reference over a time span (on a copy: a
path-following reference is stateful) to size a scenario before running it.
"""

import copy
import math

import numpy as np

from omni_polar_control.core.errors import require_range


def rim_speed_tuple(r, phi, theta, dr, dphi, dth, wheel_base):
    """Return `rim_speeds` on floats, as a tuple [m/s] (the references' per-sample check)."""
    d = theta - phi
    s3 = math.pi / 3.0
    return (-math.sin(d) * dr + r * math.cos(d) * dphi + wheel_base * dth,
            -math.sin(s3 - d) * dr - r * math.cos(s3 - d) * dphi + wheel_base * dth,
            math.sin(s3 + d) * dr - r * math.cos(s3 + d) * dphi + wheel_base * dth)


def rim_speeds(z, z_dot, wheel_base=0.23):
    """Return the wheel rim speeds ``R ω = T(r, δ) ż`` [m/s] (Eq. 8).

    Parameters
    ----------
    z, z_dot : array_like, shape (3,)
        Polar pose [m, rad, rad] and its rate.
    wheel_base : float
        ``L`` [m], wheel distance from the centre.

    Returns
    -------
    numpy.ndarray, shape (3,)
    """
    r, phi, theta = (float(v) for v in z)
    dr, dphi, dth = (float(v) for v in z_dot)
    return np.array(rim_speed_tuple(r, phi, theta, dr, dphi, dth, wheel_base))



def _samples(reference, duration, n):
    ref = copy.deepcopy(reference)  # path following is stateful: never touch the caller's
    dt = require_range("duration", duration, 0.0, low_open=True) / n
    out = []
    for i in range(n + 1):
        out.append(ref.sample(i * dt))
        ref.advance(dt, 1.0)
    return out


def peak_speed(reference, duration, n=2000):
    """Return the largest translational speed |ṗ_d| [m/s] the reference asks for.

    Parameters
    ----------
    reference : TrackingReference or PathFollowingReference or RegulationReference
    duration : float
        Time span from t = 0 [s] (at speed scale 1).
    n : int
        Number of intervals sampled.
    """
    best = 0.0
    for s in _samples(reference, duration, n):
        r, dr, dphi = s.z_d[0], s.z_d_dot[0], s.z_d_dot[1]
        best = max(best, math.hypot(dr, r * dphi))
    return best


def peak_wheel_speed(reference, duration, wheel_base=0.23, wheel_radius=0.0508, n=2000):
    """Return the largest wheel speed |ω_i| [rad/s] the reference asks for (``T ż_d / R``)."""
    best = 0.0
    for s in _samples(reference, duration, n):
        best = max(best, float(np.max(np.abs(rim_speeds(s.z_d, s.z_d_dot, wheel_base)))))
    return best / wheel_radius


def exceeds_wheel_limit(reference, duration, omega_max, wheel_base=0.23, wheel_radius=0.0508,
                        n=2000):
    """Return True when the reference needs a wheel faster than ``omega_max`` [rad/s].

    ``omega_max`` is typically ``(α/β) U_max`` (24 rad/s for α = β = 0.4 at 24 V).
    """
    omega_max = require_range("omega_max", omega_max, 0.0, low_open=True)
    return peak_wheel_speed(reference, duration, wheel_base, wheel_radius, n) > omega_max
