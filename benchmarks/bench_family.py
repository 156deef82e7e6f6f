"""Controllers on the plant family, on Dask: the law on robots unlike its own models.

Run from the repository root: ``python benchmarks/bench_family.py [--draws 24]
[--seed 2029] [--duration 90] [--scheduler tcp://HOST:PORT] [--out
docs/results.md] [--no-write]``; ``--seed S --draw I`` reruns one draw (a
row of the table), written nowhere. Long: 24 draws x 2 scenarios x 3
controllers of 90 s, half of them on the multibody plant.

Each draw (`omni_polar_control.plants.family`, ``PlantFamily(seed).draw(i)``,
around the robot description; even draws rigid_body, odd ones mujoco) runs
``ellipse-robot`` and ``limacon-x10`` with the platform law, the adaptive law
and the PI baseline (``cartesian_pi``), every one in the practical preset as it
is (configured for the nominal robot: it is never told the draw): 100 Hz, 24 V,
24000-count encoders with dead reckoning, the draw's read→write timing
(delay, jitter, stalls). Per law and run, against PI on the same draw
(`family_runs.pair_rows`): PI's position RMS over the law's, on the measured
and on the true pose (from the scenario's settle time on; > 1 = the law is
better); the law's U RMS over PI's; the share of readings with any wheel at the
voltage limit; growth (U RMS over the last 20 s over that of the 20 s after
the settle time); each estimate's mean over the second half over the draw's
truth (``m̂`` / body mass, ``Î_z`` / yaw inertia); the estimates that touched
a projection bound.

Runs on Dask distributed: by default a LocalCluster of this machine's cores
(``--workers`` to change); ``--scheduler tcp://HOST:PORT`` uses an existing
cluster (its workers need ``omni_polar_control`` importable; the benchmark's
own modules travel with the tasks). A progress bar counts the runs.
"""

import argparse
import math
import os
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

import family_runs  # noqa: E402
import plant_runs  # noqa: E402
from family_runs import BASELINE, cases, pair_rows, run_case  # noqa: E402
from plant_runs import fmt  # noqa: E402

from omni_polar_control.plants.family import FAMILY_SEED  # noqa: E402
from tools.results_doc import write_section  # noqa: E402

SECTION = "family-benchmark"
SCENARIOS = ("ellipse-robot", "limacon-x10")
CONTROLLERS = ("platform", "adaptive", BASELINE)
SYMBOL = {"mass_hat": "m̂", "yaw_inertia_hat": "Î_z"}


def run_all(case_list, scheduler=None, workers=None, progress=True, cluster_kw=None,
            fn=run_case, modules=(), desc="family", on_result=None):
    """Run ``fn`` on each of ``case_list`` on Dask; return the results in the cases' order.

    Parameters
    ----------
    case_list : list of tuple
        `family_runs.cases` (or ``fn``'s cases).
    scheduler : str or None
        ``tcp://HOST:PORT`` of an existing cluster; None = a LocalCluster.
    workers : int or None
        LocalCluster workers (None: ``os.cpu_count()``), one thread each.
    progress : bool
        A tqdm bar over the finished runs (on stderr).
    cluster_kw : dict or None
        More LocalCluster arguments (tests: ``processes=False``).
    fn : callable
        Run on each case (default `family_runs.run_case`).
    modules : tuple of module
        More of benchmarks/' modules ``fn`` needs, sent by value like these two.
    desc : str
        The progress bar's label.
    on_result : callable or None
        Called with each result as it comes (in the order the runs finish): a
        long benchmark keeps what it has if it is stopped.
    """
    import cloudpickle
    from distributed import Client, LocalCluster, as_completed

    # The workers need not see benchmarks/: these two modules travel by value.
    for module in (family_runs, plant_runs, *modules):
        cloudpickle.register_pickle_by_value(module)
    cluster = None
    if scheduler is None:
        kw = {"n_workers": workers or os.cpu_count() or 1, "threads_per_worker": 1,
              "dashboard_address": None, **(cluster_kw or {})}
        if kw.get("processes", True):
            kw.setdefault("host", "127.0.0.1")  # loopback only (in-process workers need none)
        cluster = LocalCluster(**kw)
    try:
        with Client(scheduler or cluster) as client:
            futures = client.map(fn, case_list, pure=False)
            done = as_completed(futures)
            if progress:
                from tqdm import tqdm

                done = tqdm(done, total=len(futures), unit="run", desc=desc)
            for future in done:
                if on_result is not None:
                    on_result(future.result())
            return client.gather(futures)
    finally:
        if cluster is not None:
            cluster.close()


def _est_cell(rows, name):
    vals = [r["estimates"][name] for r in rows if name in r["estimates"]]
    if not vals:
        return "–"
    far = max(rows, key=lambda r: abs(np.log(r["estimates"].get(name, 1.0))))
    return (f"{np.median(vals):.2f} / {far['estimates'][name]:.2f} "
            f"(s {far['seed']} d {far['draw']})")


def summary_lines(rows):
    """Return the Markdown of the worst / median table, one line per scenario and law."""
    out = ["| scenario | law | runs | PI/law RMS measured: median / worst | PI/law RMS true: "
           "median / worst | U RMS / PI's: median / worst | saturated: median / worst "
           "| growth: median / worst | m̂ / truth: median / farthest | Î_z / truth: median / "
           "farthest | runs with an estimate at a bound | diverged |",
           "|" + "---|" * 12]

    def worst(key, low):  # low: the smallest value is the worst (a ratio); NaN is worst
        def badness(r):
            v = r[key]
            return math.inf if not np.isfinite(v) else (-v if low else v)

        r = max(group, key=badness)
        return f"{np.nanmedian([g[key] for g in group]):.3g} / {r[key]:.3g} " \
               f"(s {r['seed']} d {r['draw']})"

    for scenario in SCENARIOS:
        for ctl in CONTROLLERS:
            group = [r for r in rows if r["scenario"] == scenario and r["controller"] == ctl]
            if not group:
                continue
            out.append(f"| {scenario} | {ctl} | {len(group)} | {worst('ratio_measured', True)} "
                       f"| {worst('ratio_true', True)} | {worst('u_ratio', False)} "
                       f"| {worst('saturated', False)} | {worst('growth', False)} "
                       f"| {_est_cell(group, 'mass_hat')} | {_est_cell(group, 'yaw_inertia_hat')} "
                       f"| {sum(bool(r['at_bound']) for r in group)} "
                       f"| {sum(r['diverged'] for r in group)} |")
    return out


def run_lines(rows):
    """Return the Markdown of every run (seed and draw: ``--seed S --draw I`` reruns it)."""
    out = ["| seed | draw | plant | scenario | law | PI/law measured | PI/law true "
           "| U / PI's | saturated | growth | estimates / truth | at a bound |",
           "|" + "---|" * 12]
    for r in rows:
        est = ", ".join(f"{SYMBOL.get(k, k)} {v:.2f}" for k, v in r["estimates"].items())
        out.append(f"| {r['seed']} | {r['draw']} | {r['kind']} | {r['scenario']} "
                   f"| {r['controller']} | {fmt(r['ratio_measured'])} | {fmt(r['ratio_true'])} "
                   f"| {fmt(r['u_ratio'])} | {r['saturated']:.1%} | {fmt(r['growth'])} "
                   f"| {est or '–'} | {', '.join(r['at_bound']) or '–'} |")
    return out


def section(rows, args, n_runs, wall):
    """Return the whole results section (Markdown)."""
    return "\n".join([
        "## Controllers on the plant family", "",
        "Written by `benchmarks/bench_family.py` (its docstring has the set-up; the "
        "family's ranges are in `omni_polar_control/plants/family.py` and "
        f"docs/theory.md). Seed {args.seed}, {args.draws} draws, {args.duration:g} s each, "
        "the practical preset as it is. Ratios are PI's over the law's (> 1: the law is "
        "better); \"worst\" is the smallest ratio, the largest share, growth or voltage; "
        "\"farthest\" the estimate farthest from its truth; (s S d I) names the run: "
        "`bench_family.py --seed S --draw I` reruns it.", "",
        *summary_lines(rows), "",
        "### Every run", "", *run_lines(rows), "",
        f"{n_runs} runs, {wall:.0f} s wall.",
    ])


def main(argv=None):
    """Run the family, print the tables, write the results section."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--draws", type=int, default=24, help="draws 0..N-1")
    ap.add_argument("--draw", type=int, default=None, help="only this draw (no write)")
    ap.add_argument("--seed", type=int, default=FAMILY_SEED)
    ap.add_argument("--duration", type=float, default=90.0, help="[s] per run")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    ap.add_argument("--controllers", nargs="+", default=list(CONTROLLERS),
                    help="laws to run (PI, the baseline, is always added)")
    ap.add_argument("--scheduler", default=None, help="tcp://HOST:PORT of a Dask cluster")
    ap.add_argument("--workers", type=int, default=None, help="LocalCluster workers")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--no-write", action="store_true")
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    draws = [args.draw] if args.draw is not None else list(range(args.draws))
    if args.draw is not None:
        args.draws = 1
    controllers = list(dict.fromkeys([*args.controllers, BASELINE]))
    case_list = cases(args.seed, draws, args.scenarios, controllers, args.duration)
    t0 = time.perf_counter()
    results = run_all(case_list, args.scheduler, args.workers, not args.no_progress)
    rows = pair_rows(results)
    text = section(rows, args, len(case_list), time.perf_counter() - t0)
    print(text)
    if not (args.no_write or args.draw is not None):
        print(f"wrote {write_section(args.out, SECTION, text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
