"""Commissioning pays: the robust law with identified, true and nominal drive parameters.

Run: ``python benchmarks/bench_identify.py [--seeds 1 2 3] [--out docs/results.md]``.

Per seed, a rigid-body platform with hidden parameters 25-50 % away from the
defaults (`omni_polar_control.sim.excite_run.hidden_platform`) is excited
offline for 60 s (the excitation controller with its fixed amplitudes,
24000-count encoders, 100 Hz),
`identify` fits it given the true motor constants, and its YAML overlay is
read back. Then the robust law (Eq. 20, practical preset, fixed gains, no
adaptation) tracks the robot ellipse on that platform (quantised encoders,
one-sample delay) three times, with the ``alpha``, ``beta`` of

- the identified overlay (means of the lumped model's own-wheel values),
- the truth (the same own-wheel values of the true lumped model,
  `excite_run.lumped_truth`),
- the nominal robot description (``alpha = beta = 0.4``, config/platform.yaml),

and the position RMS (true pose, after the settle time) is compared. It
writes its section of docs/results.md.
"""

import argparse
import pathlib
import sys
import time

import numpy as np

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.identification.adaptive import AmplitudeConfig
from omni_polar_control.core.identification.excitation import ExcitationConfig
from omni_polar_control.core.identification.overlay import description_overlay
from omni_polar_control.core.identification.result import identify
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.rigid_body import RigidBodyPlant
from omni_polar_control.sim.excite_run import (
    hidden_platform,
    lumped_truth,
    run_excitation,
    stated_constants,
)
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from tools.results_doc import write_section  # noqa: E402

SECTION = "bench-identify"
SCENARIO = "ellipse-robot"
NOMINAL = (0.4, 0.4)   # config/platform.yaml: robot.drive.alpha_nominal, beta_nominal


def _rms(params, alpha, beta):
    cfg = ControllerConfig.preset(Preset.PRACTICAL, alpha_nominal=alpha, beta_nominal=beta)
    opts = SimOptions(plant_kind=PlantKind.RIGID_BODY, platform=params, real_encoders=True,
                      delay_steps=1)
    res = simulate(SCENARIOS[SCENARIO], ControllerKind.ROBUST, cfg, opts)
    return float(res.metrics["rms_position_error_m"])


def run_seed(seed, duration_s=60.0):
    """Identify one hidden platform and track with the three parameter sets; return a dict."""
    params = hidden_platform(seed)
    t0 = time.perf_counter()
    # The fixed amplitudes (no break-away staircase, no probes), as docs/results.md measured.
    ex = ExcitationConfig(duration_s=duration_s, amplitude=AmplitudeConfig(adaptive=False))
    rec = run_excitation(RigidBodyPlant(params), ex, params.geometry)
    res = identify(rec, params.geometry, stated_constants(params))
    overlay = description_overlay(res).values()   # the rows the YAML holds, as written
    fit_s = time.perf_counter() - t0
    a_true, b_true = lumped_truth(params)
    truth = (float(np.mean(np.diag(b_true))), float(-np.mean(np.diag(a_true))))
    # A row the nodes would refuse is left out: the description's own value stays.
    ident = (overlay.get("robot.drive.alpha_nominal", NOMINAL[0]),
             overlay.get("robot.drive.beta_nominal", NOMINAL[1]))
    return {
        "seed": seed, "params": params, "result": res, "fit_s": fit_s,
        "sets": {"identified": ident, "true": truth, "nominal": NOMINAL},
        "rms": {name: _rms(params, *ab) for name, ab in
                (("identified", ident), ("true", truth), ("nominal", NOMINAL))},
    }


def _pct(x, ref):
    return 100.0 * (x / ref - 1.0)


def section(rows):
    """Return the Markdown of the results section for ``rows`` (from `run_seed`)."""
    lines = [
        "## Commissioning: identified against true and nominal drive parameters",
        "",
        "`benchmarks/bench_identify.py`: per seed a rigid-body platform with hidden "
        "parameters 25-50 % off the defaults, 60 s of offline excitation (24000-count "
        "encoders, 100 Hz), `identify` given the true motor constants; then the robust "
        "law (Eq. 20, practical preset, fixed gains, no adaptation) on the robot "
        f"ellipse (`{SCENARIO}`, quantised encoders, one-sample delay) with the alpha, "
        "beta of the identified overlay, of the truth (own-wheel values of the true "
        "lumped model) and of the nominal description (0.4, 0.4). Position RMS on the "
        "true pose after the settle time.",
        "",
        "| seed | mass [kg] true / identified | yaw inertia [kg m²] true / identified | "
        "alpha true / identified | beta true / identified | RMS identified [mm] | "
        "RMS true [mm] | RMS nominal [mm] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        p, b, s, rms = r["params"], r["result"].body, r["sets"], r["rms"]
        lines.append(
            f"| {r['seed']} | {p.body_mass:.2f} / {b.body_mass.value:.2f} "
            f"({_pct(b.body_mass.value, p.body_mass):+.1f} %) | {p.yaw_inertia:.3f} / "
            f"{b.yaw_inertia.value:.3f} ({_pct(b.yaw_inertia.value, p.yaw_inertia):+.1f} %) | "
            f"{s['true'][0]:.4f} / {s['identified'][0]:.4f} | {s['true'][1]:.4f} / "
            f"{s['identified'][1]:.4f} | {1e3 * rms['identified']:.3f} | "
            f"{1e3 * rms['true']:.3f} | {1e3 * rms['nominal']:.3f} |")
    lines.append("")
    for r in rows:
        rms = r["rms"]
        ok = abs(rms["identified"] - rms["true"]) <= max(0.2 * rms["true"], 5e-5)
        lines.append(
            f"- seed {r['seed']}: identified vs true {_pct(rms['identified'], rms['true']):+.1f} "
            f"% ({'within' if ok else 'outside'} max(20 %, 0.05 mm)); nominal vs true "
            f"{_pct(rms['nominal'], rms['true']):+.1f} %; excitation and fit {r['fit_s']:.1f} s.")
    lines += ["", "Regenerate: `python benchmarks/bench_identify.py` (about a minute)."]
    return "\n".join(lines) + "\n"


def main(argv=None):
    """Run the seeds, print the table, write the results section."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    p.add_argument("--out", type=pathlib.Path,
                   default=pathlib.Path(__file__).resolve().parents[1] / "docs" / "results.md")
    p.add_argument("--no-write", action="store_true", help="print only")
    args = p.parse_args(argv)
    rows = [run_seed(s) for s in args.seeds]
    text = section(rows)
    print(text)
    if not args.no_write:
        print(f"wrote {write_section(args.out, SECTION, text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
