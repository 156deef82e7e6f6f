"""Time one evaluation of the adaptive robust law: plain floats vs numpy matrices.

Run: ``python benchmarks/bench_law.py``. Prints microseconds per call for

- ``law.adaptive_robust`` (plain floats, closed-form T, T^-1; what the core uses);
- a numpy version of the same law (3x3 matrices from `kinematics`, ``@``);
- the float law's cost of building the result arrays (``np.array`` x 7);
- a full ``controller.step`` of the adaptive and Cartesian PI controllers
  (practical preset).
"""

import math
import timeit

import numpy as np

from omni_polar_control.core import kinematics as km
from omni_polar_control.core import law
from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.types import Measurement, ReferenceSample

L, R = 0.23, 0.0508
KP = np.array([7.5, 7.5, 7.5])


def numpy_law(z, w, zd, zdd, zddd, a, b, k1, k2, la, lb):
    """Evaluate Eqs. 26, 33, 34 with numpy 3x3 matrices (the comparison version)."""
    z, w, zd, zdd, zddd = (np.asarray(v, dtype=float) for v in (z, w, zd, zdd, zddd))
    d = z[2] - z[1]
    t = km.t_matrix(z[0], d, L)
    ti = km.t_inverse(z[0], d, L)
    ze = z - zd
    v = -KP * ze + zdd
    ws = t @ v / R
    zdot = ti @ (R * w)
    t_d = km.t_dot(z[0], d, zdot[0], zdot[2] - zdot[1], L)
    ti_d = km.t_inverse_dot(z[0], d, zdot[0], zdot[2] - zdot[1], L)
    wsd = (t_d @ v + t @ (-KP * (zdot - zdd) + zddd)) / R
    wt = w - ws
    eta = ti @ wt
    wv = b * ws + wsd - t @ (R * ze + ti_d @ wt)
    u = wv / a - t @ (k1 * eta + k2 * np.sign(eta))
    ad = la / a * (eta @ (ti @ wv))
    bd = -lb * (eta @ (ti @ ws))
    return u, ad, bd, ws, wsd, eta, ze, wt


def per_call_us(fn, number):
    best = min(timeit.repeat(fn, number=number, repeat=5))
    return best / number * 1e6


def main():
    z = np.array([1.3, 0.4, 1.2])
    w = np.array([3.0, -2.0, 1.5])
    zd = np.array([1.2, 0.35, math.pi / 2])
    zdd = np.array([0.01, 0.05, 0.0])
    zddd = np.array([0.0, 0.0, 0.0])
    args = (z, w, zd, zdd, zddd, 0.4, 0.4)
    kw = dict(L=L, R=R, kp=KP, k1=3.0, k2=3.0, lambda_alpha=2.0, lambda_beta=2.0)
    n = 20000
    t_float = per_call_us(lambda: law.adaptive_robust(*args, **kw), n)
    t_numpy = per_call_us(lambda: numpy_law(*args, 3.0, 3.0, 2.0, 2.0), n // 4)
    t_arrays = per_call_us(lambda: [np.array((1.0, 2.0, 3.0)) for _ in range(7)], n)
    print(f"adaptive_robust, plain floats : {t_float:7.2f} us/call")
    print(f"adaptive_robust, numpy 3x3    : {t_numpy:7.2f} us/call")
    print(f"  of which result arrays (x7) : {t_arrays:7.2f} us/call (float version)")
    ref = ReferenceSample(0.0, zd, zdd, zddd)
    meas = Measurement(0.0, z, w)
    for kind in (ControllerKind.ADAPTIVE, ControllerKind.CARTESIAN_PI):
        ctl = make_controller(kind, ControllerConfig.preset(Preset.PRACTICAL, soft_start_time_s=0))
        ctl.reset(meas)
        t_step = per_call_us(lambda ctl=ctl: ctl.step(meas, ref, 0.01), n // 4)
        print(f"controller.step {kind.name:<13}: {t_step:7.2f} us/call")


if __name__ == "__main__":
    main()
