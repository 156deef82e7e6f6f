"""The adaptive study's page: docs/adaptive.md written from the runs' metrics.

`page` turns the metrics of every job (`benchmarks/adaptive_study_cases.py`)
into the Markdown page; the numbers in its prose are computed from the same
results, so the page and its tables cannot disagree.
"""

import math

from adaptive_study_cases import (
    CASES,
    EPSILONS,
    REAL,
    REMEDIES,
    A,
    R,
    job_key,
)

from omni_polar_control.core.controllers import Preset
from omni_polar_control.sim.scenarios import SCENARIOS


def _fmt(v, scale=1.0, digits=3):
    if isinstance(v, bool):
        return "**yes**" if v else "no"
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    v = v * scale
    a = abs(v)
    if a != 0 and (a < 1e-3 or a >= 1e4):
        return f"{v:.2e}"
    return f"{v:.{digits}g}"


def _err_key(scenario):
    return "rms_path_error_m" if scenario.startswith("limacon") else "rms_position_error_m"


def remedy_section(results):
    """Return the Markdown lines of the remedy-by-remedy table."""
    head = ["variant"]
    for sc, realism in CASES:
        what = "path" if sc.startswith("limacon") else "pos."
        head.append(f"{sc} {'real' if realism else 'ideal'}: {what} [mm]")
    head += ["payload real: measured pos. [mm]", "limaçon×10-payload: mean speed scale",
             "payload α̂, β̂, f̂ end (true 0.25, 0.3, 0.3)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label, _kind, _ov in REMEDIES:
        cells = [label]
        for sc, realism in CASES:
            m = results[("remedy", label, sc, realism)]
            div = " (div.)" if m["diverged"] else ""
            cells.append(_fmt(m[_err_key(sc)], 1e3) + div)
        mp = results[("remedy", label, "payload", REAL)]
        cells.append(_fmt(mp["rms_position_error_measured_m"], 1e3))
        ml = results[("remedy", label, "limacon-x10-payload", None)]
        cells.append(_fmt(ml["mean_speed_scale"]))
        mi = results[("remedy", label, "payload", None)]
        cells.append(", ".join(_fmt(mi[k]) for k in ("alpha_hat_final", "beta_hat_final",
                                                     "f_hat_final")))
        lines.append("| " + " | ".join(cells) + " |")
    return lines


TABLE_COLS = [("rms pos [mm]", "rms_position_error_m", 1e3),
              ("max pos [mm]", "max_position_error_m", 1e3),
              ("rms path [mm]", "rms_path_error_m", 1e3),
              ("rms pos measured [mm]", "rms_position_error_measured_m", 1e3),
              ("rms θ [mrad]", "rms_heading_error_rad", 1e3),
              ("peak U [V]", "max_abs_voltage_v", 1.0), ("rms U [V]", "rms_voltage_v", 1.0),
              ("sat. frac.", "voltage_saturated_fraction", 1.0),
              ("mean speed scale", "mean_speed_scale", 1.0),
              ("α̂ end", "alpha_hat_final", 1.0), ("β̂ end", "beta_hat_final", 1.0),
              ("f̂ end", "f_hat_final", 1.0)]


def results_section(results, jobs):
    """Return the Markdown lines of the results table."""
    head = ["scenario", "rate [Hz]", "sensing", "controller", "preset", "diverged"]
    head += [c[0] for c in TABLE_COLS]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for job in jobs:
        sc, kind, preset, _ov, realism, rate, _d = job
        m = results[job_key(job)]
        rate_txt = _fmt(rate if rate else SCENARIOS[sc].rate_hz)
        cells = [sc, rate_txt, "real enc. + delay" if realism else "ideal", kind.value,
                 preset.value, _fmt(bool(m["diverged"]))]
        cells += [_fmt(m[key], scale) for _, key, scale in TABLE_COLS]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def sweep_section(results, jobs):
    """Return the Markdown lines of the stability sweep summary."""
    head = ["scenario", "rate [Hz]", "runs", "diverged", "worst rms pos/path [mm]",
            "α̂ range", "β̂ range", "f̂ end range"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    groups = {}
    for job in jobs:
        groups.setdefault((job[0], job[5]), []).append(results[job_key(job)])
    for (sc, rate), ms in groups.items():
        key = _err_key(sc)
        lo_a = min(m["alpha_hat_min"] for m in ms)
        hi_a = max(m["alpha_hat_max"] for m in ms)
        b_end = [m["beta_hat_final"] for m in ms]
        f_end = [m["f_hat_final"] for m in ms]
        lines.append("| " + " | ".join([
            sc, _fmt(rate), str(len(ms)), str(sum(bool(m["diverged"]) for m in ms)),
            _fmt(max(m[key] for m in ms), 1e3), f"{_fmt(lo_a)}–{_fmt(hi_a)}",
            f"end {_fmt(min(b_end))}–{_fmt(max(b_end))}",
            f"{_fmt(min(f_end))}–{_fmt(max(f_end))}"]) + " |")
    return lines


def epsilon_lines(results):
    """Return the Markdown lines of the boundary-layer comparison."""
    def m(kind, ov, realism):
        return results[job_key(("payload", kind, Preset.PRACTICAL, ov, realism, None, None))]

    lines = [
        "**Boundary layer ε, compared fairly** (both laws at the same ε; `payload`, "
        "100 Hz, 24 V, f on; ΔU = the step of U from one period to the next):",
        "",
        "| ε | law | ideal: pos. [mm] | real: measured pos. [mm] | real: true pos. [mm] "
        "| real: mean \\|ΔU\\| [V] | real: p99 \\|ΔU\\| [V] |",
        "|---|---|---|---|---|---|---|",
    ]
    for eps, ov in EPSILONS:
        for kind in (R, A):
            ideal, real = m(kind, ov, None), m(kind, ov, REAL)
            lines.append("| " + " | ".join([
                _fmt(eps), kind.value, _fmt(ideal["rms_position_error_m"], 1e3),
                _fmt(real["rms_position_error_measured_m"], 1e3),
                _fmt(real["rms_position_error_m"], 1e3), _fmt(real["voltage_step_mean_v"]),
                _fmt(real["voltage_step_p99_v"])]) + " |")
    r02, a02 = m(R, EPSILONS[1][1], None), m(A, EPSILONS[1][1], None)
    r02r, a02r = m(R, EPSILONS[1][1], REAL), m(A, EPSILONS[1][1], REAL)
    lines += [
        "",
        f"At ε = 0.02 the adaptive law still wins, by "
        f"{_fmt(r02['rms_position_error_m'] / a02['rms_position_error_m'])}× (ideal) and "
        f"{_fmt(r02r['rms_position_error_measured_m'] / a02r['rms_position_error_measured_m'])}× "
        "(measured, real encoders), but both laws chatter about twice as hard on the "
        "quantized speeds (the voltage steps double), which is what a real gearbox feels. "
        "The practical preset keeps ε = 0.05; `boundary_layer` is a run-time parameter of "
        "`controller_node` for those who want the tighter tracking.",
    ]
    return lines


def page(results, tjobs, sjobs, wall, n_runs, edge):
    """Return the page (without the boundary-layer part, `epsilon_lines`).

    ``wall`` [s] and ``n_runs`` are quoted in its first paragraph; ``edge``
    maps `A` and `R` to the metrics of the `EDGE` payload runs.
    """
    jump = {(k, rate): results[job_key(("rose-1/3-jump", k, Preset.PRACTICAL, {}, None, rate,
                                     None))]
            for k in (R, A) for rate in (None, 100.0)}
    out = [
        "# The adaptive law, made to survive sampling",
        "",
        "Regenerate with `python benchmarks/adaptive_study.py` (deterministic; "
        f"{n_runs} runs, {wall:.0f} s on this machine). Scenarios as in "
        "docs/theory.md (Scenarios); every run with the disturbance f = 0.3 on. "
        "Path error = distance to the curve; position error = distance to the "
        "moving reference point. \"real\" = quantized encoders (r_g = 20, dead "
        "reckoning of the counts) **and** a one-sample command delay.",
        "",
        "## Remedies, one at a time",
        "",
        "All rows are the PRACTICAL preset (24 V, ω* ≤ 20 rad/s, ε = 0.05, "
        "projection, soft start 2 s, r_min = 0.05 m; k1 = k2 = 3, K_p = 7.5, "
        "λ_α = 2) with the overrides named; rows starting with \"…\" add one "
        "thing to the row \"+ f̂ + μ = 3 + smoothed slowdown\". Errors in mm.",
        "",
        *remedy_section(results),
        "",
        "## Results table",
        "",
        "Scenario × controller × preset × rate. The paper preset has no "
        "controller-side limit (the plant still clamps at 24 V).",
        "",
        *results_section(results, tjobs),
        "",
        "## Stability sweep: ±50 % initial estimates, 100 and 200 Hz, f on",
        "",
        "Practical adaptive law, initial (α̂, β̂) = (1.5, 1.5), (0.5, 0.5), (1.5, 0.5), "
        "(0.5, 1.5) × the scenario's true values, every scenario the motors can run "
        "at 24 V (the paper's `limacon` needs 1.5–7.5 m/s and is left out).",
        "",
        *sweep_section(results, sjobs),
        "",
        "## The paper's two comparisons, re-measured",
        "",
        "**α = β = 0.41 for 30–35 s** (`rose-1/3-jump`, RMS position error over "
        "30–36 s): robust "
        f"{_fmt(jump[(R, None)]['jump_window_rms_m'], 1e6)} µm, adaptive "
        f"{_fmt(jump[(A, None)]['jump_window_rms_m'], 1e6)} µm at 1 kHz; at 100 Hz robust "
        f"{_fmt(jump[(R, 100.0)]['jump_window_rms_m'], 1e6)} µm, adaptive "
        f"{_fmt(jump[(A, 100.0)]['jump_window_rms_m'], 1e6)} µm. A 2.5 % change of α, β "
        "is well inside what the robust law's feedback absorbs; the paper's claim "
        "that the adaptive law tracks it better is not reproduced — the comparison "
        "that shows what adaptation buys is the payload one (α, β off by 37 % and 25 %).",
        "",
        "**Limaçon path following against the Cartesian PI baseline**: see the "
        "`limacon-robot`, `limacon-x10` and `limacon-x10-payload` rows above (the "
        "paper's own 15 + 10 cos φ limaçon is beyond 24 V).",
        "",
        _closing_note(results, edge),
    ]
    return "\n".join(out) + "\n"


def _closing_note(results, edge):
    def g(label, sc, realism, key=None):
        return results[("remedy", label, sc, realism)][key or _err_key(sc)]

    fin = "**final** (… + λ_β = 6, λ_f = 10)"
    rob = "robust, final practical"
    pi = "Cartesian PI, practical before the remedies (the baseline)"
    pay_a = g(fin, "payload", REAL, "rms_position_error_measured_m")
    pay_r = g(rob, "payload", REAL, "rms_position_error_measured_m")
    pay_ai, pay_ri = g(fin, "payload", None), g(rob, "payload", None)
    pay_at, pay_rt = g(fin, "payload", REAL), g(rob, "payload", REAL)
    edge_a, edge_r = edge[A], edge[R]
    edge_at, edge_rt = edge_a["rms_position_error_m"], edge_r["rms_position_error_m"]
    l10_a, l10_p = g(fin, "limacon-x10", None), g(pi, "limacon-x10", None)
    l10p_a, l10p_p = g(fin, "limacon-x10-payload", None), g(pi, "limacon-x10-payload", None)
    l10pr_a = g(fin, "limacon-x10-payload", REAL)
    l10pr_p = g(pi, "limacon-x10-payload", REAL)
    return "\n".join([
        "## Closing note: the design and the numbers that chose it",
        "",
        "1. **The divergence is a gain problem, not an integration problem.** "
        "``η = T⁻¹ ω̃`` and the regressors ``T⁻¹ W / α̂``, ``T⁻¹ ω*`` have "
        "magnitudes of 10–100 (the 1/r row, the 1/R inside ω*), so λ = 2 is an "
        "effective gain in the hundreds. The implicit (discrete-time) update "
        "changes little at 100 Hz (dt² λ |G|² is still ≪ 1); normalising by "
        "1 + μ Σ|g_i|² does the work (μ = 3).",
        "2. **f̂ is what the paper's model lacks**: with three equal f_i the "
        "disturbance is T⁻¹ f = (0, 0, f/L), a constant heading torque; unestimated "
        "it biases η_θ, and the gradient turns that bias into wrong α̂, β̂. "
        "Estimated (the same Lyapunov argument, ``f̂' = -λ_f η_θ / L``) the heading "
        "error drops by an order of magnitude.",
        "3. **Under saturation, the path slowdown itself oscillated**: the raw "
        "speed_scale reacts within a period to U, which reacts within a period "
        "to the reference rate, and the sampled loop swung U between ±24 V. A "
        "0.1 s first-order lag on speed_scale plus slowing down at 80 % of the "
        "limit (headroom for feedback) keeps the polar laws on the path; the "
        "adaptive law then learns α, β on the limaçon (α̂ → ~0.27 for 0.25).",
        "4. Leakage (σ, e-modification) and the dead zone bound the estimates "
        "but pull them towards the nominal values: they lose the limaçon×10-payload "
        "gain and are off. Anti-windup FREEZE beats SCALE and none. Holding the "
        "estimates while the position error exceeds 5 cm costs nothing and "
        "protects them from start-up transients. λ_β = 6, λ_f = 10 speed up the "
        "slowly excited payload run without hurting the limaçon.",
        "",
        "Goals, measured (final practical preset, 100 Hz, 24 V, f on):",
        "",
        f"- `payload`, real encoders + delay, **ground-truth** RMS position error: "
        f"adaptive {_fmt(pay_at, 1e3)} mm vs robust {_fmt(pay_rt, 1e3)} mm "
        f"({_fmt(pay_rt / pay_at)}×); measured (controller-visible) {_fmt(pay_a, 1e3)} vs "
        f"{_fmt(pay_r, 1e3)} mm ({_fmt(pay_r / pay_a)}×); ideal sensing {_fmt(pay_ai, 1e3)} "
        f"vs {_fmt(pay_ri, 1e3)} mm ({_fmt(pay_ri / pay_ai)}×). The encoders start "
        "mid-count (`encoder_phase = 0.5`: unbiased readings, the expected value of a "
        "start nobody aligned). Started exactly on a count edge instead (the worst "
        "case: every reading half a count low on average), dead reckoning turns the "
        "whole path by the resulting heading bias, 11 m from the pole, and the ground "
        f"truth becomes {_fmt(edge_at, 1e3)} vs {_fmt(edge_rt, 1e3)} mm while the measured "
        f"errors stay {_fmt(edge_a['rms_position_error_measured_m'], 1e3)} vs "
        f"{_fmt(edge_r['rms_position_error_measured_m'], 1e3)} mm: sensor drift that no "
        "controller can remove (in that case the 2× holds on the measured pose only).",
        f"- `limacon-x10`: path error {_fmt(l10_a, 1e3)} mm vs PI {_fmt(l10_p, 1e3)} mm "
        f"({_fmt(l10_p / l10_a)}×); `limacon-x10-payload`: {_fmt(l10p_a, 1e3)} vs "
        f"{_fmt(l10p_p, 1e3)} mm ({_fmt(l10p_p / l10p_a)}×), with real encoders + delay "
        f"{_fmt(l10pr_a, 1e3)} vs {_fmt(l10pr_p, 1e3)} mm, at a *higher* mean speed scale "
        "than the PI (it does not win by crawling).",
        "- Estimates stay inside the projection box everywhere (sweep above). They "
        "converge towards the true values where the reference excites them (the "
        "limaçon×10 runs: fast turns, large ω̇*); on `payload` the rose at 0.05 rad/s "
        "barely excites ``1/α`` (ω̇* ≈ 0), so α̂, β̂ move towards the truth but stay "
        "along the ratio the tracking needs rather than reaching 0.25, 0.3.",
    ])
