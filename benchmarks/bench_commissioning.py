"""Commissioning on the plant family, on Dask: excite, identify, and what the overlay buys.

Run from the repository root: ``python benchmarks/bench_commissioning.py
[--draws 12] [--seed 2029] [--duration 90] [--excite 60] [--scheduler
tcp://HOST:PORT] [--workers N] [--out docs/results.md] [--no-write]``;
``--seed S --draw I`` reruns one draw (a row of the table), written nowhere;
``--quick``: two draws, short runs, written nowhere (a smoke run).

Each draw of the family (`omni_polar_control.plants.family`, the family
benchmark's, seed 2029 by default: even draws rigid_body, odd ones mujoco) is
commissioned offline as ``bringup --excite`` then ``identify`` would
(`commissioning_runs`: the excitation controller with its defaults on the
draw's plant, encoders and timing; `identify` given the draw's mean motor
constants, as a datasheet states them; the verdict and the description
overlay as ``identify`` writes them), then the default law (``platform``,
practical preset) runs ``ellipse-robot`` and ``limacon-x10`` for
``--duration`` s with that overlay and with the nominal description
(`family_runs.run_member`). Per draw: the verdict; each wheel's written
``alpha``, ``beta`` against its lifted-wheel values (and against the true
own-wheel values of the wheels on the floor); the mass and yaw inertia
errors; the measured-pose position RMS after the settle time with the
overlay and nominal. Judged against `TARGETS`.

Dask as in ``bench_family.py`` (its `run_all`: a LocalCluster of this
machine's cores by default, ``--workers`` to change, ``--scheduler`` for an
existing cluster; a progress bar counts the draws).
"""

import argparse
import json
import math
import os
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import commissioning_runs  # noqa: E402
from bench_family import run_all  # noqa: E402
from commissioning_runs import SCENARIOS, cases, run_draw  # noqa: E402

from omni_polar_control.plants.family import FAMILY_SEED  # noqa: E402
from tools.results_doc import write_section  # noqa: E402

SECTION = "commissioning-family"
#: The targets: trusted share, |drive error|, |mass error|, |yaw inertia error|, and the
#: overlay's measured RMS gain over nominal (worst draw, median).
TARGETS = {"trusted": 0.9, "drive": 0.10, "mass": 0.10, "yaw_inertia": 0.20,
           "gain_worst": 1.0, "gain_median": 1.5}
QUICK = {"draws": 2, "duration": 12.0, "excite": 20.0}


def gain(row, scenario, key="rms_measured_m"):
    """Return nominal RMS over the overlay's on ``scenario`` (> 1: the overlay is better)."""
    run = row["runs"][scenario]
    return run["nominal"][key] / run["overlay"][key]


def _drive_worst(row):
    errs = [*row["alpha_err"], *row["beta_err"]]
    return max(abs(e) for e in errs) if all(np.isfinite(errs)) else math.inf


def _pct(x):
    return "–" if not np.isfinite(x) else f"{100.0 * x:+.1f}"


def _abs(x):
    return "–" if not np.isfinite(x) else f"{100.0 * x:.1f}"


def _name(row):
    return f"(s {row['seed']} d {row['draw']})"


def _worst_row(rows, key):
    return max(rows, key=lambda r: key(r) if np.isfinite(key(r)) else math.inf)


def target_lines(rows):
    """Return the Markdown of the targets table: each target, the figure, met or not."""
    n = len(rows)
    trusted = sum(r["verdict"] == "trusted" for r in rows)
    out = ["| target | measured | met |", "|---|---|---|"]
    nott = sum(r["verdict"] == "not trusted" for r in rows)
    out.append(f"| trusted in ≥ {TARGETS['trusted']:.0%} of draws | {trusted} of {n} "
               f"({trusted / n:.0%}); not trusted {nott}"
               f", refused {sum(r['verdict'] == 'refused' for r in rows)} "
               f"| {'yes' if trusted >= TARGETS['trusted'] * n else 'no'} |")
    for label, key, bound in (
            ("alpha, beta per wheel within 10 % of the lifted wheel's", _drive_worst, "drive"),
            ("mass within 10 %", lambda r: abs(r["mass_err"]), "mass"),
            ("yaw inertia within 20 %", lambda r: abs(r["yaw_inertia_err"]), "yaw_inertia")):
        vals = [key(r) for r in rows]
        w = _worst_row(rows, key)
        ok = sum(v <= TARGETS[bound] for v in vals)
        out.append(f"| {label} | worst {_abs(key(w))} % {_name(w)}, median "
                   f"{_abs(float(np.median(vals)))} % (absolute); within on {ok} of {n} "
                   f"| {'yes' if ok == n else 'no'} |")
    for sc in SCENARIOS:
        g = [gain(r, sc) for r in rows]
        w = min(rows, key=lambda r, sc=sc: gain(r, sc))
        at_least = sum(v >= TARGETS["gain_worst"] for v in g)
        med = float(np.median(g))
        out.append(f"| {sc}: overlay at least as good as nominal on every draw (nominal / overlay "
                   f"measured RMS ≥ 1) | worst {gain(w, sc):.3g}× {_name(w)}; ≥ 1 on "
                   f"{at_least} of {n} | {'yes' if at_least == n else 'no'} |")
        out.append(f"| {sc}: ≥ {TARGETS['gain_median']:g}× better on the median | "
                   f"{med:.3g}× | {'yes' if med >= TARGETS['gain_median'] else 'no'} |")
    return out


def _mm(x):
    return "–" if not np.isfinite(x) else f"{1e3 * x:.2f}"


def draw_lines(rows):
    """Return the Markdown of every draw (seed and draw: ``--seed S --draw I`` reruns it)."""
    head = ("| seed | draw | plant | verdict | alpha err per wheel [%] | beta err per wheel [%] "
            "| alpha, beta vs own-wheel on the floor: worst [%] | mass err [%] "
            "| I_z err [%] | " + " | ".join(f"{sc} RMS nominal / overlay [mm] (gain)"
                                            for sc in SCENARIOS) + " | why not trusted |")
    out = [head, "|" + "---|" * (10 + len(SCENARIOS))]
    for r in rows:
        own = [*r["alpha_own_err"], *r["beta_own_err"]]
        own_w = max(abs(e) for e in own) if all(np.isfinite(own)) else math.nan
        cells = []
        for sc in SCENARIOS:
            run = r["runs"][sc]
            cells.append(f"{_mm(run['nominal']['rms_measured_m'])} / "
                         f"{_mm(run['overlay']['rms_measured_m'])} ({gain(r, sc):.3g}×)")
        why = "; ".join(r["reasons"][:2]) + (" …" if len(r["reasons"]) > 2 else "")
        out.append(f"| {r['seed']} | {r['draw']} | {r['kind']} | {r['verdict']} "
                   f"| {' '.join(_pct(e) for e in r['alpha_err'])} "
                   f"| {' '.join(_pct(e) for e in r['beta_err'])} | {_pct(own_w)} "
                   f"| {_pct(r['mass_err'])} | {_pct(r['yaw_inertia_err'])} "
                   f"| {' | '.join(cells)} | {why or '–'} |")
    return out


def rows_of(results):
    """Return one row per draw (the figures of `run_draw` with ``seed`` and ``draw``), by draw."""
    return sorted(({"seed": c[0], "draw": c[1], **m} for c, m in results),
                  key=lambda r: (r["seed"], r["draw"]))


def section(rows, args, wall, wall_unit="s wall"):
    """Return the whole results section (Markdown)."""
    return "\n".join([
        "## Commissioning on the plant family: excite, identify, the overlay against nominal",
        "",
        "Written by `benchmarks/bench_commissioning.py` (its docstring has the set-up). Seed "
        f"{args.seed}, {len(rows)} draws (even rigid_body, odd mujoco), {args.excite:g} s of "
        "excitation signal after the staircase and probes (defaults: 12 V, adaptive), "
        "`identify` given the draw's mean motor constants; the platform law "
        f"(practical preset) {args.duration:g} s on each scenario with the overlay and with "
        "the nominal description. Errors are identified / truth − 1; alpha, beta are the "
        "written per-wheel values against each wheel's lifted-wheel values (and, as a "
        "check, against the true own-wheel values of the wheels on the floor, what the "
        "coupled model estimates); gain = nominal / overlay measured-pose RMS after the "
        "settle time (> 1: the overlay is better); (s S d I) names the draw: "
        "`bench_commissioning.py --seed S --draw I` reruns it.", "",
        *target_lines(rows), "",
        "### Every draw", "", *draw_lines(rows), "",
        f"{len(rows)} draws, {wall:.0f} {wall_unit}.",
    ])


def main(argv=None):
    """Commission the draws, print the tables, write the results section."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=12, help="draws 0..N-1")
    ap.add_argument("--draw", type=int, nargs="+", default=None,
                    help="only these draws (no write)")
    ap.add_argument("--seed", type=int, default=FAMILY_SEED)
    ap.add_argument("--duration", type=float, default=90.0, help="[s] per law run")
    ap.add_argument("--excite", type=float, default=60.0,
                    help="[s] of excitation signal (excite.duration_s)")
    ap.add_argument("--quick", action="store_true",
                    help=f"smoke run: {QUICK['draws']} draws, short runs, no write")
    ap.add_argument("--scheduler", default=None, help="tcp://HOST:PORT of a Dask cluster")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--json", default=None,
                    help="also write every draw's figures here, one JSON line per draw as "
                         "it finishes")
    ap.add_argument("--from-json", default=None,
                    help="no runs: the tables of the draws of a --json file (written to "
                         "--out unless --no-write)")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if args.quick:
        args.draws, args.duration, args.excite = QUICK["draws"], QUICK["duration"], \
            QUICK["excite"]
    draws = list(args.draw) if args.draw is not None else list(range(args.draws))
    t0 = time.perf_counter()
    if args.from_json:
        lines = pathlib.Path(args.from_json).read_text().splitlines()
        rows = rows_of(tuple(json.loads(s)) for s in lines if s.strip())
        text = section(rows, args, sum(r["wall_s"] for r in rows), "s of worker time")
        print(text)
        if not args.no_write:
            print(f"wrote {write_section(args.out, SECTION, text)}")
        return 0
    keep = None
    if args.json:
        path = pathlib.Path(args.json)
        path.write_text("")

        def keep(result):
            with path.open("a") as f:
                f.write(json.dumps(result, default=str) + "\n")

    results = run_all(cases(args.seed, draws, args.duration, args.excite), args.scheduler,
                      args.workers, not args.no_progress, fn=run_draw,
                      modules=(commissioning_runs,), desc="commissioning", on_result=keep)
    rows = rows_of(results)
    text = section(rows, args, time.perf_counter() - t0)
    print(text)
    if not (args.no_write or args.quick or args.draw is not None):
        print(f"wrote {write_section(args.out, SECTION, text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
