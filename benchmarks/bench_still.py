"""Benchmark holding still: how quiet each controller keeps the motors at rest.

Run from the repository root::

    python benchmarks/bench_still.py             # writes its section of docs/results.md
    python benchmarks/bench_still.py --no-doc    # print only

Regulation at the start pose of the robot scenarios (r = 0.2 m, φ = 0,
θ = π/2), the robot starting at rest 3 mm, 0.01 rad and 0.02 rad off it: it
moves there in the first seconds, then every volt is what holding costs plus
the noise the controller makes. 100 Hz, 24 V, quantized encoders (300 pulses × 4 × gear 20
per wheel turn) with dead reckoning, a one-sample delay, as ``bench_plants.py``.
Plants: ``rigid_body`` (the robot description's platform), ``eq11`` with
Coulomb friction and stiction (a drive that sticks: the case where a
flickering encoder count turns into a voltage spike) and ``eq11`` as printed
(a constant load f the controller must hold against). Over the last
``--window`` seconds of ``--duration``:

step p99
    99th percentile of ``max_i |U_i(k) - U_i(k-1)|`` over the frames [V].
U RMS
    RMS of all three applied voltages [V].
mean abs(U)
    What holding costs: against the printed model's constant load a drive
    needs a steady voltage, which the RMS counts as well as the noise.
estimates' move
    Largest relative change of an estimate over the window [%] (of its value).

Done when (the platform controller's issue): step p99 <= 0.3 V, U RMS <= 0.5 V,
estimates move < 1 %.
"""

import argparse
import math
import pathlib
import sys

import numpy as np

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

TARGET = ("Done when: step p99 <= 0.3 V, U RMS <= 0.5 V, estimates move < 1 % "
          "(rigid_body and eq11, real encoders).")
POSE = (0.2, 0.0, math.pi / 2)
#: Where the robot starts, off the goal [m, rad, rad]: it must move there and then hold,
#: and the last encoder count it settles on is where a flickering count shows.
START_OFFSET = (0.003, 0.01, 0.02)


def hold_scenario(duration_s, settle_s):
    """Return a regulation `Scenario` that starts on its goal."""
    from omni_polar_control.core.reference.references import RegulationReference
    from omni_polar_control.core.types import ReferenceKind
    from omni_polar_control.sim.scenarios import ROBOT_VOLTAGE, Scenario

    goal = np.array(POSE)
    return Scenario("hold-still", ReferenceKind.REGULATION,
                    lambda: RegulationReference(goal), None, goal + START_OFFSET, rate_hz=100.0,
                    duration_s=duration_s, settle_time_s=settle_s,
                    voltage_limit=ROBOT_VOLTAGE, description="hold the start pose")


def quietness(result, window_s, rate_hz):
    """Return ``(step p99, U RMS, mean abs(U) [V], largest estimate move [%])`` in the window."""
    n = int(round(window_s * rate_hz))
    u = np.asarray(result.voltage)[-n:]
    step = np.max(np.abs(np.diff(u, axis=0)), axis=1)
    move = 0.0
    for series in result.estimates.values():
        s = np.asarray(series)[-n:]
        if s.size and np.all(np.isfinite(s)):
            ref = max(abs(float(s[0])), 1e-12)
            move = max(move, float(np.max(np.abs(s - s[0]))) / ref * 100.0)
    return (float(np.percentile(step, 99)), float(np.sqrt(np.mean(u * u))),
            float(np.mean(np.abs(np.mean(u, axis=0)))), move)


def run(controller, plant, duration_s, window_s, friction="coulomb"):
    """Run one case; return its figures as a dict."""
    from dataclasses import replace

    from plant_runs import controller_config, nominal_platform, options

    from omni_polar_control.core.controllers import ControllerKind
    from omni_polar_control.plants.base import PlantKind
    from omni_polar_control.plants.eq11 import Friction
    from omni_polar_control.sim.simulate import simulate

    opts = replace(options(platform=nominal_platform()), plant_kind=PlantKind(plant))
    if plant == "eq11":
        opts = replace(opts, friction=Friction(friction))
    sc = hold_scenario(duration_s, duration_s - window_s)
    res = simulate(sc, ControllerKind(controller), controller_config("practical"), opts)
    p99, rms, mean_u, move = quietness(res, window_s, sc.rate_hz)
    name = plant if plant != "eq11" else f"eq11 ({friction})"
    return {"controller": controller, "plant": name, "p99": p99, "rms": rms, "mean_u": mean_u,
            "move": move,
            "pos_mm": float(res.metrics.get("rms_position_error_measured_m", math.nan)) * 1e3}


def table(rows):
    lines = ["| controller | plant | step p99 [V] | U RMS [V] | mean abs(U) [V] "
             "| estimates' move [%] | pos RMS measured [mm] | meets the goal |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = r["p99"] <= 0.3 and r["rms"] <= 0.5 and r["move"] < 1.0
        lines.append(f"| {r['controller']} | {r['plant']} | {r['p99']:.3f} | {r['rms']:.3f} "
                     f"| {r['mean_u']:.3f} | {r['move']:.2f} | {r['pos_mm']:.4f} "
                     f"| {'yes' if ok else 'no'} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--duration", type=float, default=20.0, help="run length [s]")
    p.add_argument("--window", type=float, default=15.0, help="judged window at the end [s]")
    p.add_argument("--controllers", nargs="+",
                   default=["platform", "adaptive", "robust", "cartesian_pi"])
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if not 0 < args.window < args.duration:
        p.error(f"--window must be in (0, --duration), got {args.window}")
    cases = [("rigid_body", "coulomb"), ("eq11", "coulomb"), ("eq11", "constant")]
    rows = [run(c, plant, args.duration, args.window, friction)
            for plant, friction in cases for c in args.controllers]
    out = table(rows)
    print(out)
    if not args.no_doc:
        from tools.results_doc import write_section

        text = "\n".join([
            "## Holding still: voltage noise at rest", "",
            "Written by `benchmarks/bench_still.py` (do not edit by hand; run it again). "
            f"Regulation at the start pose, robot on it and at rest; {args.duration:g} s at "
            "100 Hz, 24 V, quantized encoders, one-sample delay; the robot starts 3 mm, "
            "0.01 rad, 0.02 rad off the goal; judged over the last "
            f"{args.window:g} s. `eq11 (coulomb)`: Coulomb friction with stiction; "
            "`eq11 (constant)`: the printed model's constant load. " + TARGET,
            "", out])
        path = write_section(REPO / "docs" / "results.md", "holding-still", text)
        print(f"\nwrote section holding-still of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
