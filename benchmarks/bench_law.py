"""Time one evaluation of the control laws: plain floats vs numpy matrices, and a step.

Run: ``python benchmarks/bench_law.py [--doc LABEL]``. Prints microseconds per call for

- ``law.adaptive_robust`` (plain floats, closed-form T, T^-1; what the core uses);
- a numpy version of the same law (3x3 matrices from `kinematics`, ``@``);
- the float law's cost of building the result arrays (``np.array`` x 7);
- a full ``controller.step`` of the adaptive, Cartesian PI and platform
  controllers (practical preset) on one fixed input, and its ratio to the
  adaptive law's;
- the platform controller's step over the inputs of a recorded closed-loop run
  (``ellipse-robot`` on ``rigid_body``, quantized encoders, one-sample delay):
  the realistic mix of its branches (learning, holding, limits).

``--doc LABEL`` also writes the step costs into section `SECTION` of
docs/results.md as the row ``LABEL`` (e.g. ``before`` and ``after`` a change):
the rows of other labels, or of another Python, already there are kept, so one
section holds both. The code measured is the ``omni_polar_control`` that is
imported, and its row names that checkout's commit: with ``PYTHONPATH``
pointing at a checkout of the commit before a change this script measures
that code and writes into this repository's results. Without ``--doc`` it only
prints.
"""

import argparse
import datetime
import math
import os
import pathlib
import platform
import subprocess
import sys
import time
import timeit

import numpy as np

import omni_polar_control
from omni_polar_control.core import kinematics as km
from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.paper import law
from omni_polar_control.core.types import Measurement, ReferenceSample

REPO = pathlib.Path(__file__).resolve().parents[1]
SECTION = "law-step-cost"
STEP_KINDS = (ControllerKind.ADAPTIVE, ControllerKind.CARTESIAN_PI, ControllerKind.PLATFORM)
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


class _Recorder:
    """A controller that records every ``reset`` and ``step`` it is given."""

    def __init__(self, inner):
        self._inner = inner
        self.calls = []

    def reset(self, measurement, keep_estimates=False):
        self.calls.append((measurement, None, keep_estimates))
        self._inner.reset(measurement, keep_estimates)

    def step(self, measurement, reference, dt):
        self.calls.append((measurement, reference, dt))
        return self._inner.step(measurement, reference, dt)


def recorded_run_us(jitters=(0.0,), repeat=3):
    """Return the platform step's cost over a recorded closed-loop run [us/step], and its length.

    The run is simulated once with the inputs recorded; each repeat replays them
    through a fresh controller (its resets included) and the best is kept, once
    per entry of ``jitters`` (relative standard deviation by which each step's
    ``dt`` varies, as the graph's read stamps vary it: its law takes ``dt`` from
    them, so what depends on ``dt`` is computed again every step).
    """
    from omni_polar_control.plants.base import PlantKind
    from omni_polar_control.plants.platform import PlatformParams
    from omni_polar_control.sim.scenarios import SCENARIOS
    from omni_polar_control.sim.simulate import SimOptions, simulate

    cfg = ControllerConfig.preset(Preset.PRACTICAL)
    kind = ControllerKind.PLATFORM
    rec = _Recorder(make_controller(kind, cfg))
    sc = SCENARIOS["ellipse-robot"].with_changes(plant_kind=PlantKind.RIGID_BODY)
    opts = SimOptions(real_encoders=True, delay_steps=1,
                      platform=PlatformParams(geometry=cfg.geometry))
    simulate(sc, kind, cfg, opts, controller=rec)
    steps = sum(1 for c in rec.calls if c[1] is not None)
    costs = []
    for jitter in jitters:
        rng = np.random.default_rng(0)
        calls = [(m, r, a if r is None else a * (1.0 + jitter * rng.standard_normal()))
                 for m, r, a in rec.calls]
        best = math.inf
        for _ in range(repeat):
            ctl = make_controller(kind, cfg)
            start = time.perf_counter()
            for meas, ref, arg in calls:
                if ref is None:
                    ctl.reset(meas, arg)
                else:
                    ctl.step(meas, ref, arg)
            best = min(best, time.perf_counter() - start)
        costs.append(best / steps * 1e6)
    return costs, steps


def _commit():
    """Return the short commit of the code measured ("+" if its package differs), or "?".

    The checkout is the one the imported ``omni_polar_control`` comes from; only the
    package counts as the code (the results file this script writes does not).
    """
    package = pathlib.Path(omni_polar_control.__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=package, check=True,
                              capture_output=True, text=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "."],
                               cwd=package, check=True, capture_output=True, text=True).stdout
        return head + ("+" if dirty.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


def _row(label, steps_us, run_us, stamped_us):
    adaptive = steps_us[ControllerKind.ADAPTIVE]
    plat = steps_us[ControllerKind.PLATFORM]
    load = os.getloadavg()[0]
    day = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d")
    return (f"| {label} | {_commit()} | {platform.python_version()} | {day} | {adaptive:.1f} | "
            f"{steps_us[ControllerKind.CARTESIAN_PI]:.1f} | {plat:.1f} | "
            f"{plat / adaptive:.2f} | {run_us:.1f} | {load:.2f} | {stamped_us:.1f} |")


HEAD = ("| code | commit | python | date | adaptive step [us] | cartesian_pi step [us] "
        "| platform step [us] | platform / adaptive | platform, recorded run [us/step] "
        "| load avg | platform, recorded run, dt from stamps [us/step] |")


def _key(row):
    cells = [c.strip() for c in row.split("|")]
    return cells[1], cells[3]


def _order(row):
    """Order rows by Python, then before ahead of after (other labels last, by name)."""
    label, python = _key(row)
    rank = {"before": 0, "after": 1}.get(label, 2)
    return tuple(int(p) for p in python.split(".") if p.isdigit()), rank, label


def write_doc(label, row):
    """Put ``row`` into section `SECTION` of docs/results.md, keeping other labels' rows.

    A row is known by its label and its Python (the first and third cells); rows
    of an older layout (without the Python) are dropped.
    """
    sys.path.insert(0, str(REPO))
    from tools.results_doc import get_section, write_section

    path = REPO / "docs" / "results.md"
    old = get_section(path.read_text(encoding="utf-8"), SECTION) if path.exists() else None
    key = _key(row)
    width = row.count("|")
    rows = [ln + " – |" if ln.count("|") == width - 1 else ln  # rows before that column
            for ln in (old or "").splitlines()
            if ln.startswith("| ") and not ln.startswith(("| code ", "|---"))]
    rows = [ln for ln in rows if ln.count("|") == width and _key(ln) != key]
    text = "\n".join([
        "## Cost of one control step", "",
        "Written by `benchmarks/bench_law.py --doc LABEL` (do not edit by hand; run it "
        "again on the code of each row). Best of 5 timings of `controller.step` "
        "(practical preset, one fixed input, 100 Hz period), and of the platform law over "
        "the recorded inputs of a closed-loop `ellipse-robot` run on `rigid_body` "
        "(quantized encoders, one-sample delay; best of 3 replays), the last column with "
        "each step's dt varied by 3 % as the graph's read stamps vary it. The step runs on the "
        "graph's sample-to-voltage path. Figures from runs under the heavy-run lock.", "",
        HEAD, "|---" * (width - 1) + "|", *sorted(rows + [row], key=_order)])
    return write_section(path, SECTION, text)


def main(argv=None):
    """Time the laws and steps, print the figures, write the section with ``--doc``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--doc", metavar="LABEL", default=None,
                   help="write the step costs into docs/results.md as the row LABEL")
    cli = p.parse_args(argv)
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
    steps_us = {}
    for kind in STEP_KINDS:
        ctl = make_controller(kind, ControllerConfig.preset(Preset.PRACTICAL, soft_start_time_s=0))
        ctl.reset(meas)
        steps_us[kind] = per_call_us(lambda ctl=ctl: ctl.step(meas, ref, 0.01), n // 4)
        ratio = steps_us[kind] / steps_us[ControllerKind.ADAPTIVE]
        print(f"controller.step {kind.name:<13}: {steps_us[kind]:7.2f} us/call "
              f"({ratio:.2f} x adaptive)")
    (run_us, stamped_us), run_steps = recorded_run_us(jitters=(0.0, 0.03))
    print(f"controller.step PLATFORM over a recorded run ({run_steps} steps): "
          f"{run_us:7.2f} us/step")
    print(f"  the same, dt varied by 3 % (the graph's stamps): {stamped_us:7.2f} us/step")
    if cli.doc is not None:
        print(f"wrote {write_doc(cli.doc, _row(cli.doc, steps_us, run_us, stamped_us))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
