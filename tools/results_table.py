"""Write the simulation section of docs/results.md: every scenario x controller x preset.

Run from the repository root: ``python tools/results_table.py [--jobs 2] [--out docs/results.md]``
(``make results``). Deterministic (no random disturbance), so the table only changes when the
code does. It writes only its own section, between ``<!-- BEGIN simulation-results -->`` and
``<!-- END simulation-results -->`` (``tools/results_doc.py``); other sections stay.
"""

import argparse
import math
import multiprocessing
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from omni_polar_control.core.controllers import (  # noqa: E402
    ControllerConfig,
    ControllerKind,
    Preset,
)
from omni_polar_control.sim.scenarios import SCENARIOS  # noqa: E402
from omni_polar_control.sim.simulate import SimOptions, simulate  # noqa: E402
from tools.results_doc import write_section  # noqa: E402

SECTION = "simulation-results"

REALISM_SCENARIOS = ("ellipse-robot", "limacon-robot", "limacon-x10", "limacon-x10-payload",
                     "payload")
COLUMNS = [
    ("controller", None), ("preset", None), ("diverged", None),
    ("rms pos [m]", "rms_position_error_m"), ("max pos [m]", "max_position_error_m"),
    ("rms path [m]", "rms_path_error_m"), ("rms θ [rad]", "rms_heading_error_rad"),
    ("max abs U [V]", "max_abs_voltage_v"), ("rms U [V]", "rms_voltage_v"),
    ("sat. frac.", "voltage_saturated_fraction"), ("α̂ end", "alpha_hat_final"),
    ("β̂ end", "beta_hat_final"), ("mean speed scale", "mean_speed_scale"),
    ("steps", "n_steps"),
]


def _run(job):
    name, kind_value, preset_value, realism = job
    opts = SimOptions(real_encoders=True, delay_steps=1, dac_bits=14) if realism else None
    res = simulate(SCENARIOS[name], ControllerKind(kind_value),
                   ControllerConfig.preset(Preset(preset_value)), opts)
    return job, res.metrics


def _fmt(value):
    if isinstance(value, bool):
        return "**yes**" if value else "no"
    if isinstance(value, int):
        return str(value)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    a = abs(value)
    if a != 0 and (a < 1e-3 or a >= 1e4):
        return f"{value:.2e}"
    return f"{value:.4g}"


def _table(rows):
    head = "| " + " | ".join(c[0] for c in COLUMNS) + " |"
    sep = "|" + "|".join("---" for _ in COLUMNS) + "|"
    lines = [head, sep]
    for (_name, kind, preset, _r), m in rows:
        cells = [kind, preset, _fmt(m["diverged"])]
        cells += [_fmt(m[key]) for _, key in COLUMNS[3:]]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def section_lines(jobs, by_key):
    """Return the section's Markdown lines.

    Parameters
    ----------
    jobs : list of tuple
        ``(scenario, controller, preset, realism)`` in table order.
    by_key : dict
        Job -> its metrics (`analysis.metrics`).

    Returns
    -------
    list of str
    """
    out = [
        "## Simulation results",
        "",
        "Written by `tools/results_table.py` (do not edit by hand; run it again: `make results`).",
        "Every named scenario (docs/theory.md, Scenarios; definitions in",
        "`omni_polar_control/sim/scenarios.py`) with each controller and both presets, on the",
        "ideal plant of the scenario: Eq. 11 drives, `f = 0.3` on every wheel, ideal encoders,",
        "no delay; the plant's voltage clamp is the scenario's (none for the paper's",
        "simulations, 24 V for the robot ones). Errors are measured after each scenario's",
        "settle time; `max |U|` is over the whole run.",
        "`diverged`: a non-finite value, a plant that left all bounds (the run stops), a",
        "controller fault (it fell back to 0 V), or α̂ outside (1e-6, 1e3).",
        "`rms path` is the distance to the curve itself (local minimisation over φ).",
        "Where the paper preset diverges the run stops early (see `steps`).",
        "",
    ]
    for name, sc in SCENARIOS.items():
        lim = "unlimited" if sc.voltage_limit is None else f"{sc.voltage_limit:g} V"
        out += [f"### {name}", "",
                f"{sc.description}. {sc.kind.name.lower().replace('_', ' ')}, "
                f"{sc.rate_hz:g} Hz, {sc.duration_s:g} s, settle {sc.settle_time_s:g} s, "
                f"plant {lim}, start {list(map(float, sc.initial_pose))}. {sc.notes}.", ""]
        rows = [(j, by_key[j]) for j in jobs if j[0] == name and not j[3]]
        out += _table(rows) + [""]
    out += ["### Realism: quantized encoders, one-sample delay, 14-bit DAC (practical preset)",
            "",
            "300 pulses × 4 × r_g = 20 counts per wheel turn, pose by dead reckoning of the",
            "counts, wheel speeds from count differences; commands one period late; the",
            "DAC quantizes ±24 V in 14 bits.", ""]
    for name in REALISM_SCENARIOS:
        out += [f"#### {name}", ""]
        rows = [(j, by_key[j]) for j in jobs if j[0] == name and j[3]]
        out += _table(rows) + [""]
    out += [f"{len(jobs)} runs."]
    return out


def main(argv=None):
    """Run every case and write the section of the Markdown file."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="docs/results.md")
    args = ap.parse_args(argv)
    jobs = [(name, k.value, p.value, False) for name in SCENARIOS
            for k in ControllerKind for p in Preset]
    jobs += [(name, k.value, Preset.PRACTICAL.value, True) for name in REALISM_SCENARIOS
             for k in ControllerKind]
    t0 = time.perf_counter()
    if args.jobs > 1:
        with multiprocessing.Pool(args.jobs) as pool:
            results = pool.map(_run, jobs, chunksize=1)
    else:
        results = [_run(j) for j in jobs]
    wall = time.perf_counter() - t0
    by_key = dict(results)

    path = write_section(args.out, SECTION, "\n".join(section_lines(jobs, by_key)))
    print(f"wrote {path} ({len(jobs)} runs, {wall:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
