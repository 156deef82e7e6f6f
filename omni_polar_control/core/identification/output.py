"""What `identify` writes: two overlays (YAML), a summary, a JSON record.

Both YAMLs are in the form of ``config/platform.yaml``; bringup overlays them
when they come last (a later file wins). Each holds only what passed the
nodes' own checks (`omni_polar_control.core.identification.overlay`); a
value left out is named in a comment, and the verdict
(`omni_polar_control.core.identification.verdict`) heads both.

- ``params.yaml``, the description overlay: a ``/**`` section with
  ``robot.*`` rows. ``robot.drive.alpha_nominal`` / ``beta_nominal`` are the
  means of the per-wheel values (the kinematic, robust, adaptive and
  Cartesian PI laws have one alpha and one beta). With stated motor
  constants, also every row the platform law (the default) reads: body mass,
  yaw inertia, viscous friction, the stated constants (marked as assumed),
  and the Coulomb friction the rigid-body and multibody plants read; rows
  with per-wheel values get the wheels' mean, the wheels listed in comments.
  Without them the platform law reads none of its rows, and the summary
  says so.
- ``params.sim.yaml``, the simulator overlay: ``hardware_node``'s
  ``sim.plant: eq11`` with that plant's rows (``sim.alpha``, ``sim.beta``,
  ``sim.f`` per wheel, ``sim.coulomb_friction``).
"""

import datetime
import json
import math

import numpy as np

from omni_polar_control.core.identification.overlay import PLATFORM_LAW_ROWS, g6

_g = g6


def wheel_lines(result):
    """Return one line per wheel: alpha, beta, friction, with their 95 % intervals."""
    out = []
    for i, w in enumerate(result.wheels):
        fr = [f"f0 {w.f0:.4g}" if w.f0 else "", f"fc {w.fc:.4g}" if w.fc else ""]
        fr = ", ".join(x for x in fr if x) or "none"
        out.append(f"wheel {i + 1}: alpha {w.alpha:.4g} rad/(s^2 V), beta {w.beta:.4g} 1/s, "
                   f"friction {w.friction.value}: {fr} rad/s^2")
    return out


def law_lines(description):
    """Return what the platform law (the default) gets from the description `Overlay`."""
    names = description.values()
    got = [n for n in PLATFORM_LAW_ROWS if n in names]
    if not got:
        return ["the default law (controller: platform) reads none of these rows: it takes its "
                "drive from robot.motor.*, robot.gear_ratio, robot.wheel_inertia_kg_m2 and the "
                "body rows, not robot.drive.*; this overlay changes nothing for it (state the "
                "motor constants: --gear-ratio, --torque-constant, --armature-resistance, "
                "--wheel-inertia)"]
    rest = [n for n in PLATFORM_LAW_ROWS if n not in names and n != "robot.com_offset_m"]
    return [f"the default law (controller: platform) reads {len(got)} of its "
            f"{len(PLATFORM_LAW_ROWS)} rows from this overlay; the description's own "
            "robot.com_offset_m stays (not identified)"
            + (f", and so do {', '.join(rest)} (left out)" if rest else "")]


def summary_lines(result, judgement=None, description=None):
    """Return the human-readable summary (the YAML's comments, the command's output)."""
    q, info = result.quality, result.info
    lines = [f"{info['readings']} readings over {info['duration_s']:.1f} s at "
             f"{info['rate_hz']:.0f} Hz; fitted on {info['estimation_s'][0]:.1f}-"
             f"{info['estimation_s'][1]:.1f} s, validated on {info['validation_s'][0]:.1f}-"
             f"{info['validation_s'][1]:.1f} s of the run; window +-{result.m} readings, "
             f"voltage shift {result.shift}, estimator {info.get('estimator', 'ls')}",
             "Eq. 11 per wheel (95 % intervals):"]
    lines += ["  " + s for s in wheel_lines(result)]
    for key, label in (("wheels", "Eq. 11 per wheel"), ("lumped", "lumped wheel-space model")):
        if key in q:
            lines.append(f"fit quality, {label}: one-step "
                         + " ".join(f"{v:.1f}" for v in q[key]["one_step_pct"])
                         + " %, free-run " + " ".join(f"{v:.1f}" for v in q[key]["free_run_pct"])
                         + " % of the measured signal (held-back part)")
    if result.lumped is not None:
        lf = result.lumped
        lines.append("lumped model omega' = A omega + B (U - nu sign omega) + c0 + kappa xi:")
        lines.append("  B [rad/(s^2 V)] = " + _matrix(lf.b))
        lines.append("  A [1/s]         = " + _matrix(lf.a))
        lines.append("  nu [V] = " + " ".join(_g(v) for v in lf.nu)
                     + f", kappa = {lf.kappa:.4g}")
    lines.append(f"drive parameters from the {'lumped' if result.coupled else 'Eq. 11'} "
                 "model: alpha " + " ".join(f"{v:.4g}" for v in result.alpha)
                 + ", beta " + " ".join(f"{v:.4g}" for v in result.beta)
                 + "; one-alpha laws use the means")
    if result.body is not None:
        b = result.body
        lines.append(f"body (given the stated constants): mass {b.body_mass:.4g} kg, yaw inertia "
                     f"{b.yaw_inertia:.4g} kg m^2, viscous {b.viscous_friction:.3g} N m s/rad, "
                     f"Coulomb {b.coulomb_friction:.3g} N m (means of the wheels)")
        lines.append("  per wheel: spread " + " ".join(f"{s.value:.3f}" for s in b.spread)
                     + ", viscous " + " ".join(f"{e.value:.3g}" for e in b.viscous_per_wheel)
                     + ", Coulomb " + " ".join(f"{e.value:.3g}" for e in b.coulomb_per_wheel))
        lines.append("assumed (stated, not identified): "
                     + ", ".join(f"{k} {_g(v)}" for k, v in b.assumed.items()))
    if description is not None:
        lines += law_lines(description)
    lines += [f"WARNING: {w}" for w in result.warnings]
    if judgement is not None:
        lines += verdict_lines(judgement)
    return lines


def verdict_lines(judgement):
    """Return the verdict and its reasons, as the summary ends."""
    v = judgement.verdict.value
    head = {"trusted": "VERDICT: trusted", "not trusted": "VERDICT: NOT TRUSTED (files "
            "written; see docs/identification.md, \"The YAML\", for what to do)",
            "refused": "VERDICT: refused: nothing usable was written"}[v]
    return [head + f" (free-run bound {judgement.max_free_run_pct:g} %, interval bound "
            f"{judgement.max_interval_pct:g} %)"] + [f"  - {r}" for r in judgement.reasons]


def _matrix(a):
    return "[" + "; ".join(" ".join(f"{v:+.4g}" for v in row) for row in a) + "]"


def _value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return v
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_g(x) for x in v) + "]"
    return _g(v)


def yaml_text(overlay, lines, source="", use=""):
    """Return the YAML of a checked `Overlay`, headed by the summary ``lines``.

    ``use`` says where the file goes on bringup's command line.
    """
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = [f"Identified by `identify` from {source or 'a recording'} on {stamp}.", use, ""]
    out = ["# " + s if s else "#" for s in head + lines]
    out += [f"{overlay.section}:", "  ros__parameters:"]
    for row in overlay.rows:
        note = row.note
        if row.per_wheel:
            note += ("; " if note else "") + "wheels " + " ".join(_g(v) for v in row.per_wheel)
        out.append(f"    {row.name}: {_value(row.value)}" + (f"   # {note}" if note else ""))
    for row, why in overlay.left_out:
        out.append(f"    # LEFT OUT {row.name}: {_value(row.value)} ({why})")
    return "\n".join(out + [""])


def _est(e):
    return None if e is None else {"value": e.value, "half_width_95": e.half_width}


def _overlay_dict(ov):
    return {"section": ov.section, "rows": ov.values(),
            "per_wheel": {r.name: list(r.per_wheel) for r in ov.rows if r.per_wheel},
            "left_out": [{"row": r.name, "value": r.value, "reason": why}
                         for r, why in ov.left_out],
            "flagged": list(ov.flagged)}


def to_dict(result, judgement=None, overlays=None):
    """Return every number of ``result`` (and the verdict, the overlays) as JSON-able data.

    ``overlays``: ``{"description" | "sim": Overlay}``.
    """
    out = {"info": {k: list(v) if isinstance(v, tuple) else v for k, v in result.info.items()},
           "shift": result.shift, "window_half_width": result.m,
           "coupled": result.coupled, "alpha": result.alpha.tolist(),
           "beta": result.beta.tolist(), "quality": result.quality,
           "warnings": list(result.warnings), "wheels": []}
    if judgement is not None:
        out["verdict"] = judgement.to_dict()
    if overlays:
        out["overlays"] = {k: _overlay_dict(ov) for k, ov in overlays.items()}
    for w in result.wheels:
        item = {"alpha": _est(w.alpha), "beta": _est(w.beta), "f0": _est(w.f0),
                "fc": _est(w.fc), "friction": w.friction.value, "bic": w.bic,
                "windows": w.n_windows, "both_ways": w.both_ways}
        if w.check is not None:
            item["check"] = {"method": w.check["method"], "alpha": _est(w.check["alpha"]),
                             "beta": _est(w.check["beta"])}
        out["wheels"].append(item)
    if result.lumped is not None:
        lf = result.lumped
        sd = np.sqrt(np.clip(np.diag(lf.cov), 0.0, None)) * 1.959963984540054
        out["lumped"] = {"A": lf.a.tolist(), "B": lf.b.tolist(), "nu": lf.nu.tolist(),
                         "c0": lf.c0.tolist(), "kappa": lf.kappa,
                         "half_width_95": {"A": sd[0:9].reshape(3, 3).tolist(),
                                           "B": sd[9:18].reshape(3, 3).tolist(),
                                           "nu": sd[18:21].tolist()},
                         "windows": lf.n_windows}
    if result.body is not None:
        b = result.body
        out["body"] = {"body_mass": _est(b.body_mass), "yaw_inertia": _est(b.yaw_inertia),
                       "spread": [_est(s) for s in b.spread],
                       "viscous_friction": _est(b.viscous_friction),
                       "coulomb_friction": _est(b.coulomb_friction),
                       "viscous_per_wheel": [_est(e) for e in b.viscous_per_wheel],
                       "coulomb_per_wheel": [_est(e) for e in b.coulomb_per_wheel],
                       "mass_from_kappa": b.mass_from_kappa, "assumed": b.assumed}
    return json.loads(json.dumps(out, default=_plain))


def _plain(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON-able: {x!r}")
