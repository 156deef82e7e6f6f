"""Controllers on the realistic plants: eq11, rigid_body and mujoco, and a random sweep.

Run from the repository root: ``python benchmarks/bench_plants.py [--quick]
[--workers 2] [--out docs/results.md] [--no-write]``. About 2 minutes on 2
cores (``--quick``: every table case for 10 s and a 4-run sweep, written nowhere).

Table: every controller (default: each `ControllerKind` but the kinematic law,
which ignores the drives; so the platform law too; ``--controllers`` names
others) in the practical preset as it is (the PI baseline with its
`ControllerConfig` gains, printed, never retuned) × plant (``eq11``,
``rigid_body``, ``mujoco``) × scenario (``ellipse-robot``, ``limacon-x10``) ×
body mass (12 kg, and 20 kg hidden from the controller, which stays
configured as for 12 kg; on ``eq11`` mass has no meaning and is left out):
100 Hz, 24 V, quantized encoders (24000 counts per wheel turn) with dead
reckoning, a one-sample command delay, 60 s. Position errors are RMS from
20 s on against the reference at the same instant, on the true pose and on
the measured (dead-reckoned) one; ``drift`` is the gap between the two at
the end; voltage RMS from 20 s on, saturated fraction over the whole run;
each estimate's final value and its change over the last 15 s.

Sweep: ``--sweep-runs`` (100) random platforms (`plant_runs.random_platform`)
on ``rigid_body``, ``ellipse-robot``, 30 s (settle 10 s), the same platforms
for every controller: divergences (the simulator's ``diverged``: non-finite,
stopped, a fault, alpha_hat out of range), runs that lost the reference
(true RMS > 5 cm), and estimates parked at a projection bound (runs that
touched one, runs still there at the end, the longest stretch there; the
bounds are the controller's own ``estimate_bounds()`` where it has one, as the
platform law's physical estimates do, else the `ControllerConfig` fields).
"""

import argparse
import multiprocessing
import pathlib
import sys
import time

import numpy as np

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from plant_runs import (  # noqa: E402
    HEAVY_MASS_KG,
    NOMINAL_MASS_KG,
    controller_config,
    finite_or_nan,
    fmt,
    lifted_wheel_range,
    nominal_platform,
    run_case,
    sweep_platforms,
)

from omni_polar_control.core.types import ControllerKind  # noqa: E402
from omni_polar_control.plants.base import PlantKind  # noqa: E402
from tools.results_doc import write_section  # noqa: E402

SECTION = "plant-benchmark"
SCENARIOS = ("ellipse-robot", "limacon-x10")
PLANTS = (PlantKind.EQ11, PlantKind.RIGID_BODY, PlantKind.MUJOCO)
SYMBOL = {"alpha_hat": "α̂", "beta_hat": "β̂", "f_hat": "f̂", "mass_hat": "m̂",
          "yaw_inertia_hat": "Î_z", "viscous_hat": "b̂", "coulomb_hat": "τ̂_c"}
# (duration, settle, last window) of the table and of the sweep [s]; --quick: a smoke.
FULL = {"table": (60.0, 20.0, 15.0), "sweep": (30.0, 10.0, 10.0), "sweep_runs": 100}
QUICK = {"table": (10.0, 4.0, 3.0), "sweep": (6.0, 2.0, 2.0), "sweep_runs": 4}


def table_cases(controllers, preset, timing):
    """Return the table's cases (see the module docstring), slowest plant first."""
    cases = []
    for plant in reversed(PLANTS):  # mujoco first: the pool ends on short runs
        masses = (None,) if plant is PlantKind.EQ11 else (NOMINAL_MASS_KG, HEAVY_MASS_KG)
        for mass in masses:
            platform = None if mass is None else nominal_platform(mass)
            for scenario in SCENARIOS:
                for ctl in controllers:
                    cases.append((ctl, preset, plant.value, scenario, platform, *timing,
                                  ("table", mass)))
    return cases


def sweep_cases(controllers, preset, platforms, timing):
    """Return the sweep's cases: every controller on every random platform."""
    return [(ctl, preset, PlantKind.RIGID_BODY.value, "ellipse-robot", p, *timing,
             ("sweep", i)) for ctl in controllers for i, p in enumerate(platforms)]


def _estimates_cell(est):
    if not est:
        return "–"
    return ", ".join(f"{SYMBOL.get(k, k)} {v:.3g} ({d:+.2g})" for k, (v, d) in est.items())


def table_lines(results, controllers, timing):
    """Return the Markdown of the table, one sub-table per scenario."""
    plants = [k.value for k in PLANTS]

    def order(item):  # eq11, rigid_body, mujoco; 12 kg before 20 kg; controllers as given
        case = item[0]
        return plants.index(case[2]), case[8][1] or 0.0, controllers.index(case[0])

    out = []
    head = ("| controller | plant | mass [kg] | pos RMS true [mm] | pos RMS measured [mm] "
            "| drift at end [mm] | mean speed scale | U RMS [V] | saturated | diverged "
            f"| estimates at end (change over the last {timing[2]:g} s) |")
    for scenario in SCENARIOS:
        out += [f"### {scenario}", "", head, "|" + "---|" * 11]
        for case, m in sorted((r for r in results if r[0][3] == scenario), key=order):
            mass = case[8][1]
            out.append(
                f"| {case[0]} | {case[2]} | {'–' if mass is None else f'{mass:g}'}"
                f"{' (hidden)' if mass == HEAVY_MASS_KG else ''} "
                f"| {fmt(m['rms_position_error_m'] * 1e3)} "
                f"| {fmt(m['rms_position_error_measured_m'] * 1e3)} "
                f"| {fmt(m['odometry_drift_final_m'] * 1e3)} | {m['mean_speed_scale']:.3f} "
                f"| {fmt(m['rms_voltage_v'])} | {m['voltage_saturated_fraction']:.1%} "
                f"| {'yes' if m['diverged'] else 'no'} | {_estimates_cell(m['estimates'])} |")
        out.append("")
    return out


def sweep_lines(results, controllers, platforms, timing):
    """Return the Markdown of the sweep's summary, one row per controller."""
    (a_lo, a_hi), (b_lo, b_hi) = lifted_wheel_range(platforms)
    out = [f"{len(platforms)} random platforms, {timing[0]:g} s each (settle {timing[1]:g} s); "
           f"their lifted wheels span α {a_lo:.2f}–{a_hi:.2f}, β {b_lo:.2f}–{b_hi:.2f}.", "",
           "| controller | runs | diverged | lost (true RMS > 5 cm) | pos RMS true median / "
           "max [mm] | parked at a bound: runs touching / at the end / longest stretch [s] |",
           "|---|---|---|---|---|---|"]
    for ctl in controllers:
        rows = [m for case, m in results if case[0] == ctl]
        rms = finite_or_nan([m["rms_position_error_m"] * 1e3 for m in rows])
        names = []
        for m in rows:
            names.extend(k for k in m["parked"] if k not in names)
        cells = []
        for k in names:
            stats = [m["parked"][k] for m in rows if k in m["parked"]]
            touched = sum(s[0] for s in stats)
            at_end = sum(s[1] for s in stats)
            longest = max((s[2] for s in stats), default=0.0)
            cells.append(f"{SYMBOL.get(k, k)} {touched} / {at_end} / {longest:.1f}")
        med = fmt(float(np.median(rms))) if rms.size else "–"
        worst = fmt(float(np.max(rms))) if rms.size else "–"
        out.append(f"| {ctl} | {len(rows)} | {sum(m['diverged'] for m in rows)} "
                   f"| {sum(m['lost'] for m in rows)} | {med} / {worst} "
                   f"| {'; '.join(cells) or '–'} |")
    return out


def section(table, sweep, controllers, preset, platforms, spec, wall):
    """Return the whole results section (Markdown)."""
    cfg = controller_config(preset)
    p = nominal_platform()
    a, b = p.free_wheel_alpha_beta()
    dur, settle, last_s = spec["table"]
    return "\n".join([
        "## Controllers on the realistic plants", "",
        "Written by `benchmarks/bench_plants.py` (its docstring has the set-up). "
        f"{dur:g} s at 100 Hz, 24 V, quantized encoders and dead reckoning, a one-sample "
        f"delay; errors from {settle:g} s on. Preset `{preset}` for every controller, "
        f"nothing retuned: the PI baseline has K_P = {cfg.pi_kp:g}, K_I = {cfg.pi_ki:g}, "
        f"K_ω = {cfg.pi_kw:g}, K_ωI = {cfg.pi_kwi:g}. The platform (`config/platform.yaml`, "
        f"assumed numbers): {p.body_mass:g} kg, I_z {p.yaw_inertia:g} kg·m², J "
        f"{p.wheel_inertia:g} kg·m², gear {p.gear_ratio:g}, lifted wheel α = {a:.2g}, "
        f"β = {b:.2g}, Coulomb {p.coulomb_friction:g} N·m, μ {p.friction_coefficient:g}. "
        f"\"{HEAVY_MASS_KG:g} kg (hidden)\": that body on the same drives, the "
        "controllers configured as for 12 kg. `eq11` is the paper's plant (no mass). "
        "`pos RMS true` is what a motion-capture system would see, `measured` what "
        "the controller saw; `drift` = the gap between the two poses at the end "
        "(wheel slip that the encoders cannot see).", "",
        *table_lines(table, controllers, spec["table"]),
        "### Sweep: random platforms on rigid_body, ellipse-robot", "",
        *sweep_lines(sweep, controllers, platforms, spec["sweep"]), "",
        f"{len(table) + len(sweep)} runs, {wall:.0f} s wall.",
    ])


def main(argv=None):
    """Run the table and the sweep, print them, write the results section."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="10 s smoke of every case, no write")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--controllers", nargs="+", default=None, metavar="KIND",
                    help="ControllerKind values (default: all but kinematic)")
    ap.add_argument("--preset", default="practical")
    ap.add_argument("--sweep-runs", type=int, default=None)
    ap.add_argument("--seed", type=int, default=2024, help="seed of the sweep's platforms")
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--hash", action="store_true",
                    help="print each case's time-series hash (plant_runs.arrays_hash), no write")
    args = ap.parse_args(argv)
    controllers = args.controllers or [k.value for k in ControllerKind
                                       if k is not ControllerKind.KINEMATIC]
    for name in controllers:
        ControllerKind(name)  # an unknown name fails here, before any run
    spec = dict(QUICK if args.quick else FULL)
    if args.sweep_runs is not None:
        spec["sweep_runs"] = args.sweep_runs
    platforms = sweep_platforms(spec["sweep_runs"], args.seed)
    table = table_cases(controllers, args.preset, spec["table"])
    sweep = sweep_cases(controllers, args.preset, platforms, spec["sweep"])
    t0 = time.perf_counter()
    if args.workers > 1:
        with multiprocessing.Pool(args.workers) as pool:
            results = pool.map(run_case, table + sweep, chunksize=1)
    else:
        results = [run_case(c) for c in table + sweep]
    wall = time.perf_counter() - t0
    text = section(results[:len(table)], results[len(table):], controllers, args.preset,
                   platforms, spec, wall)
    if args.hash:
        for case, m in results:
            print(f"{case[0]} {case[2]} {case[3]} {case[8]} {m['hash']}")
        return 0
    print(text)
    if not (args.quick or args.no_write):
        print(f"wrote {write_section(args.out, SECTION, text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
