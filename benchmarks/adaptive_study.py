"""Regenerate docs/adaptive.md: the sampled adaptive law's remedies, measured one by one.

Run from the repository root:
``python benchmarks/adaptive_study.py [--jobs 2] [--out docs/adaptive.md]``.
Deterministic (constant disturbance, fixed seeds). Takes a few minutes on 2 cores.
The cases are in ``adaptive_study_cases.py``, the page's text in
``adaptive_study_page.py``; this file runs the simulations.
"""

import argparse
import math
import multiprocessing
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))

from adaptive_study_cases import (  # noqa: E402
    CASES,
    EDGE,
    FINAL,
    REMEDIES,
    A,
    R,
    epsilon_jobs,
    job_key,
    sweep_jobs,
    table_jobs,
)
from adaptive_study_page import epsilon_lines, page  # noqa: E402

from omni_polar_control.core.controllers import ControllerConfig, Preset  # noqa: E402
from omni_polar_control.sim.scenarios import SCENARIOS  # noqa: E402
from omni_polar_control.sim.simulate import SimOptions, simulate  # noqa: E402


def _options(realism):
    if realism is None:
        return None
    return SimOptions(real_encoders=True, delay_steps=1,
                      encoder_phase=0.0 if realism == EDGE else 0.5)


def _run(job):
    scenario, kind, preset, overrides, realism, rate, duration = job
    sc = SCENARIOS[scenario]
    changes = {}
    if rate is not None:
        changes["rate_hz"] = rate
    if duration is not None:
        changes["duration_s"] = duration
    if changes:
        sc = sc.with_changes(**changes)
    cfg = ControllerConfig.preset(preset, **overrides)
    res = simulate(sc, kind, cfg, _options(realism))
    m = dict(res.metrics)
    f_hat = res.estimates.get("f_hat")
    m["f_hat_final"] = float(f_hat[-1]) if f_hat is not None and len(f_hat) else math.nan
    import numpy as np

    # Voltage chatter: the step of U from one period to the next, after the settle time.
    du = np.abs(np.diff(res.voltage[res.t >= res.settle_time_s], axis=0))
    m["voltage_step_mean_v"] = float(du.mean()) if du.size else math.nan
    m["voltage_step_p99_v"] = float(np.percentile(du, 99)) if du.size else math.nan
    if scenario == "rose-1/3-jump":
        sel = (res.t >= 30.0) & (res.t < 36.0)
        zd = res.z_d[sel]
        dx = res.xy[sel, 0] - zd[:, 0] * _cos(zd[:, 1])
        dy = res.xy[sel, 1] - zd[:, 0] * _sin(zd[:, 1])
        m["jump_window_rms_m"] = float(math.sqrt(sum(dx * dx + dy * dy) / max(1, len(dx))))
    return job, m


def _cos(x):
    import numpy as np

    return np.cos(x)


def _sin(x):
    import numpy as np

    return np.sin(x)


def main(argv=None):
    """Run every case and write the Markdown page."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default="docs/adaptive.md")
    args = ap.parse_args(argv)
    t0 = time.time()
    remedy = [(sc, kind, Preset.PRACTICAL, ov, realism, None, None)
              for _label, kind, ov in REMEDIES for sc, realism in CASES]
    tjobs = table_jobs()
    sjobs = sweep_jobs()
    ejobs = epsilon_jobs()
    all_jobs = remedy + tjobs + sjobs + ejobs
    unique = list({job_key(j): j for j in all_jobs}.values())
    with multiprocessing.Pool(args.jobs) as pool:
        done = dict((job_key(j), m) for j, m in pool.imap_unordered(_run, unique, chunksize=1))
    results = {}
    for (label, _kind, _ov), block in zip(REMEDIES, _chunks(remedy, len(CASES))):
        for job in block:
            results[("remedy", label, job[0], job[4])] = done[job_key(job)]
    for job in tjobs + sjobs + ejobs:
        results[job_key(job)] = done[job_key(job)]
    wall = time.time() - t0  # the page quotes the pool's time (the edge runs are extra)
    edge = {k: _run(("payload", k, Preset.PRACTICAL, FINAL, EDGE, None, None))[1]
            for k in (A, R)}
    text = page(results, tjobs, sjobs, wall, len(unique), edge)
    text += "\n" + "\n".join(epsilon_lines(results)) + "\n"
    pathlib.Path(args.out).write_text(text, encoding="utf-8")
    print(f"wrote {args.out} ({len(unique)} runs, {time.time() - t0:.0f} s)")


def _chunks(seq, n):
    return [seq[i:i + n] for i in range(0, len(seq), n)]


if __name__ == "__main__":
    main()
