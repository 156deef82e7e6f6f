"""What `identify` writes: a robot description overlay (YAML), a summary, a JSON record.

The YAML is in the form of ``config/platform.yaml``: a ``/**`` section with
``robot.*`` rows, which bringup overlays on the robot description and the
node file when it comes last (``--params platform.yaml robot.yaml
identified.yaml``: a later file wins). What it sets:

- ``robot.drive.alpha_nominal``, ``robot.drive.beta_nominal``: the means of
  the per-wheel values. Every law here has one alpha and one beta (the
  kinematic, robust, adaptive and Cartesian PI laws, and the ``sim`` plant's
  ``sim.alpha = sim.beta = -1``); they take the mean. The per-wheel values,
  their intervals and the fit quality are in the file's comments and the JSON.
- with stated motor constants, the physical rows the rigid-body and
  multibody plants read (body mass, yaw inertia, viscous and Coulomb
  friction), and the stated constants themselves (marked as assumed);
- ``hardware_node``'s ``sim.f`` per wheel and ``sim.coulomb_friction``: the
  friction the ``sim`` backend's Eq. 11 plant has per wheel.
"""

import datetime
import json
import math

import numpy as np

from omni_polar_control.core.identification.models import FrictionModel

_ROW_OF = {"gear_ratio": "robot.gear_ratio",
           "torque_constant": "robot.motor.torque_constant_nm_per_a",
           "emf_constant": "robot.motor.emf_constant_v_s_per_rad",
           "armature_resistance": "robot.motor.armature_resistance_ohm",
           "wheel_inertia": "robot.wheel_inertia_kg_m2"}


def _g(x):
    """Return ``x`` as YAML reads back a float (always a '.', 6 digits)."""
    s = f"{float(x):.6g}"
    mant, e, exp = s.partition("e")
    if "." not in mant and mant.lstrip("-").isdigit():
        mant += ".0"
    return mant + e + exp


def sim_friction(result):
    """Return ``(f per wheel [rad/s²], coulomb: bool)`` for the ``sim`` plant.

    Coulomb or constant as most wheels' Eq. 11 fits chose; with the drive
    parameters from the lumped model, its values: ``B_ii nu_i`` (the Coulomb
    voltage seen through the wheel's own input) or ``-c0_i``.
    """
    coulomb = sum(w.friction in (FrictionModel.COULOMB, FrictionModel.BOTH)
                  for w in result.wheels) >= 2
    if result.coupled:
        lf = result.lumped
        f = np.diag(lf.b) * lf.nu if coulomb else -lf.c0
        return f.tolist(), coulomb
    f = []
    for w in result.wheels:
        part = w.fc if coulomb else w.f0
        f.append(part.value if part is not None else 0.0)
    return f, coulomb


def wheel_lines(result):
    """Return one line per wheel: alpha, beta, friction, with their 95 % intervals."""
    out = []
    for i, w in enumerate(result.wheels):
        fr = [f"f0 {w.f0:.4g}" if w.f0 else "", f"fc {w.fc:.4g}" if w.fc else ""]
        fr = ", ".join(x for x in fr if x) or "none"
        out.append(f"wheel {i + 1}: alpha {w.alpha:.4g} rad/(s^2 V), beta {w.beta:.4g} 1/s, "
                   f"friction {w.friction.value}: {fr} rad/s^2")
    return out


def summary_lines(result):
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
                     f"Coulomb {b.coulomb_friction:.3g} N m, spread "
                     + " ".join(f"{s.value:.3f}" for s in b.spread))
        lines.append("assumed (stated, not identified): "
                     + ", ".join(f"{k} {_g(v)}" for k, v in b.assumed.items()))
    lines += [f"WARNING: {w}" for w in result.warnings]
    return lines


def _matrix(a):
    return "[" + "; ".join(" ".join(f"{v:+.4g}" for v in row) for row in a) + "]"


def yaml_text(result, source=""):
    """Return the robot description overlay (see the module docstring)."""
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC")
    head = [f"Identified by `identify` from {source or 'a recording'} on {stamp}.",
            "Overlay it last: bringup --params platform.yaml robot.yaml THIS (later wins).", ""]
    lines = ["# " + s if s else "#" for s in head + summary_lines(result)]
    lines += ["/**:", "  ros__parameters:",
              f"    robot.drive.alpha_nominal: {_g(float(np.mean(result.alpha)))}"
              "   # mean of the wheels [rad/(s^2 V)]",
              f"    robot.drive.beta_nominal: {_g(float(np.mean(result.beta)))}"
              "    # mean of the wheels [1/s]"]
    b = result.body
    if b is not None:
        lines += [f"    robot.body_mass_kg: {_g(b.body_mass.value)}",
                  f"    robot.yaw_inertia_kg_m2: {_g(b.yaw_inertia.value)}",
                  "    robot.friction.viscous_nm_s_per_rad: "
                  f"{_g(max(b.viscous_friction.value, 0.0))}",
                  f"    robot.friction.coulomb_nm: {_g(max(b.coulomb_friction.value, 0.0))}",
                  "    # assumed: stated by the user (volts and wheel speeds cannot separate the",
                  "    # mass from these)"]
        lines += [f"    {_ROW_OF[k]}: {_g(v)}" for k, v in b.assumed.items()]
    f, coulomb = sim_friction(result)
    lines += ["hardware_node:", "  ros__parameters:",
              f"    sim.f: [{', '.join(_g(v) for v in f)}]   # per wheel [rad/s^2]",
              f"    sim.coulomb_friction: {'true' if coulomb else 'false'}", ""]
    return "\n".join(lines)


def _est(e):
    return None if e is None else {"value": e.value, "half_width_95": e.half_width}


def to_dict(result):
    """Return every number of ``result`` as plain JSON-able data."""
    out = {"info": {k: list(v) if isinstance(v, tuple) else v for k, v in result.info.items()},
           "shift": result.shift, "window_half_width": result.m,
           "coupled": result.coupled, "alpha": result.alpha.tolist(),
           "beta": result.beta.tolist(), "quality": result.quality,
           "warnings": list(result.warnings), "wheels": []}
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
                       "mass_from_kappa": b.mass_from_kappa, "assumed": b.assumed}
    return json.loads(json.dumps(out, default=_plain))


def _plain(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    raise TypeError(f"not JSON-able: {x!r}")
