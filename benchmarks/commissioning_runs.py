"""The runs of ``bench_commissioning.py``: one family draw commissioned and tracked.

A case is a plain tuple ``(seed, draw, duration_s, excite_s)``, optionally
with a fifth item, ``((name, value), ...)`` of `AmplitudeConfig` to change
(a test's shorter staircase and probes), picklable for the Dask workers;
`run_draw` returns only figures (no arrays leave the worker). One draw,
offline, as the graph would do it:

1. **excite**: the excitation controller the node runs (`ExcitationController`,
   ``controller: excite`` with its defaults: the break-away staircase, the
   amplitude probes, ``excite_s`` of signal) on the draw's plant, 24000-count
   encoders, the pose dead-reckoned, the draw's read→write timing replayed
   (`excite_run.run_excitation`): the `Recording` a bag gives;
2. **identify**: `identify` given the draw's mean motor constants, as a
   datasheet gives them (`datasheet`), its two overlays checked and judged
   as ``identify`` does (`omni_polar_control.cli.identify.overlays`, `judge`);
   the description overlay written as YAML and read back;
3. **track**: the default law (``platform``, practical preset) on
   ``ellipse-robot`` and ``limacon-x10`` (`family_runs.run_member`: the family
   benchmark's runs) with the robot description the overlay makes, against
   the same law with the nominal description. A refused run writes no file:
   the law keeps the nominal description.
"""

import math
import time
from dataclasses import replace

import numpy as np
import yaml
from family_runs import PRESET, family, run_member
from plant_runs import controller_config

from omni_polar_control.cli.identify import overlays
from omni_polar_control.core.controllers import ControllerKind
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.identification.adaptive import AmplitudeConfig
from omni_polar_control.core.identification.body import MotorConstants
from omni_polar_control.core.identification.excitation import ExcitationConfig
from omni_polar_control.core.identification.fit import RecordingError
from omni_polar_control.core.identification.output import yaml_text
from omni_polar_control.core.identification.result import identify
from omni_polar_control.core.identification.verdict import Verdict, judge, refused
from omni_polar_control.core.kinematics import p_matrix
from omni_polar_control.core.params.robot_description import platform_fields
from omni_polar_control.core.platform.config import PlatformLawConfig
from omni_polar_control.core.platform.model import PlatformModel
from omni_polar_control.sim.excite_run import PRELUDE_MAX_S, run_excitation

SCENARIOS = ("ellipse-robot", "limacon-x10")
LAW = ControllerKind.PLATFORM.value
RATE_HZ = 100.0


def datasheet(p):
    """Return the `MotorConstants` a datasheet states for a draw: the wheels' means.

    Gear ratio and armature resistance as drawn (one value for the three);
    torque constant, back-EMF constant and wheel inertia the mean over the
    wheels of the drawn ones (``k_t`` times each wheel's gain factor and
    spread, ``k_e`` times its back-EMF factor, ``J`` times its inertia factor).
    """
    gain = np.mean([p.wheel_factor("gain", i) for i in range(3)])
    return MotorConstants(p.gear_ratio, p.torque_constant * float(gain), p.armature_resistance,
                          p.wheel_inertia * float(np.mean(p.inertia_factors)),
                          emf_constant=p.emf_constant * float(np.mean(p.emf_factors)))


def _drives(p):
    """Return per-wheel ``(gain [N m/V], damping [N m s/rad], J [kg m²])`` of a draw."""
    n, r_a = p.gear_ratio, p.armature_resistance
    gain = np.array([n * p.torque_constant * p.wheel_factor("gain", i) / r_a for i in range(3)])
    damp = np.array([gain[i] * n * p.emf_constant * p.emf_factors[i]
                     + p.viscous_friction * p.wheel_factor("viscous", i) for i in range(3)])
    return gain, damp, p.wheel_inertia * np.asarray(p.inertia_factors, dtype=float)


def lifted_wheels(p):
    """Return each wheel's lifted Eq. 11 ``(alpha (3,) [rad/(s² V)], beta (3,) [1/s])``."""
    gain, damp, j = _drives(p)
    return gain / j, damp / j


def own_wheel_truth(p):
    """Return the true lumped model's own-wheel ``(B_ii, -A_ii)`` (3,) each, wheels gripping.

    ``M_w = diag(J_i) + R² P(0)^-T M_b P(0)^-1`` (centre of mass where drawn),
    ``B = M_w^-1 diag(g_i)``, ``A = -M_w^-1 diag(d_i)``: what identify's
    coupled model estimates on the floor (its ``alpha``, ``beta`` per wheel).
    """
    gain, damp, j = _drives(p)
    m, (rx, ry) = p.body_mass, p.com_offset
    body = np.array([[m, 0.0, -m * ry], [0.0, m, m * rx],
                     [-m * ry, m * rx, p.yaw_inertia + m * (rx * rx + ry * ry)]])
    p_inv = np.linalg.inv(p_matrix(0.0, p.geometry.L))
    m_w = np.diag(j) + p.geometry.R ** 2 * p_inv.T @ body @ p_inv
    b = np.linalg.solve(m_w, np.diag(gain))
    a = -np.linalg.solve(m_w, np.diag(damp))
    return np.diag(b).copy(), -np.diag(a).copy()


def written_rows(overlay):
    """Return ``{name: value}`` of the description overlay as its YAML reads back."""
    data = yaml.safe_load(yaml_text(overlay, [], "bench_commissioning")) or {}
    return dict((data.get("/**") or {}).get("ros__parameters") or {})


def law_config(rows):
    """Return the platform law's `ControllerConfig` for the description ``rows`` overlaid.

    As ``controller_node`` builds it: the practical preset, the platform model
    `PlatformModel.from_fields` of the description (defaults where a row is
    not given), the law's own settings unchanged.
    """
    cfg = controller_config(PRESET)
    pc = cfg.platform if cfg.platform is not None else PlatformLawConfig()
    model = PlatformModel.from_fields(**platform_fields(rows))
    return replace(cfg, platform=replace(pc, model=model).validate()).validate()


def _rel(x, truth):
    return float(x) / float(truth) - 1.0


def _identify(member, excite_s, amplitude=()):
    """Excite and identify ``member``; return ``(verdict, reasons, result, rows, info)``.

    ``excite_s`` [s] of signal; ``amplitude``: ``(name, value)`` pairs of
    `AmplitudeConfig` to change (none: the node's defaults).
    """
    p = member.platform
    cfg = ExcitationConfig(duration_s=excite_s, amplitude=AmplitudeConfig(**dict(amplitude)))
    timing = None if member.timing is None else \
        member.timing.traces(RATE_HZ, PRELUDE_MAX_S + excite_s)
    rec = run_excitation(member.make_plant(), cfg, p.geometry, rate_hz=RATE_HZ, timing=timing)
    try:
        result = identify(rec, p.geometry, datasheet(p))
    except (RecordingError, ValueError) as exc:
        j = refused(str(exc))
        return j.verdict, list(j.reasons), None, {}, {"excite_s": float(rec.duration)}
    files = overlays(result)
    j = judge(result, [files["description"], files["sim"]])
    rows = {} if j.verdict is Verdict.REFUSED else written_rows(files["description"])
    info = {"excite_s": float(rec.duration), "coupled": bool(result.coupled),
            "left_out": [r.name for r, _ in files["description"].left_out]}
    return j.verdict, list(j.reasons), result, rows, info


def run_draw(case):
    """Commission one draw and track with and without its overlay; return ``(case, figures)``.

    Figures: ``kind``; ``verdict`` (``trusted``, ``not trusted``, ``refused``)
    and its ``reasons``; ``alpha_err``, ``beta_err`` (3 each: the written
    per-wheel value over the wheel's lifted value, minus 1) and
    ``alpha_own_err``, ``beta_own_err`` (the same over the true lumped
    model's own-wheel values, `own_wheel_truth`); ``mass_err``,
    ``yaw_inertia_err`` (relative; NaN without a body fit); ``rows`` (the
    overlay's rows as read back); ``runs`` (``{scenario: {"nominal" |
    "overlay": family_runs.run_member figures}}``); ``excite_s``, ``wall_s``;
    ``node_refused`` (why) if the law would not build on the overlay (then its
    runs are nominal's).
    """
    seed, draw, duration, excite_s, *amplitude = case
    t0 = time.perf_counter()
    member = family(seed).draw(draw)
    p = member.platform
    verdict, reasons, result, rows, info = _identify(member, excite_s, *amplitude)
    nan3 = [math.nan] * 3
    out = {"kind": member.kind.value, "verdict": verdict.value, "reasons": reasons,
           "alpha_err": nan3, "beta_err": nan3, "alpha_own_err": nan3, "beta_own_err": nan3,
           "mass_err": math.nan, "yaw_inertia_err": math.nan, "rows": rows, **info}
    if result is not None:
        lift_a, lift_b = lifted_wheels(p)
        own_a, own_b = own_wheel_truth(p)
        out.update(alpha_err=[_rel(a, t) for a, t in zip(result.alpha, lift_a)],
                   beta_err=[_rel(b, t) for b, t in zip(result.beta, lift_b)],
                   alpha_own_err=[_rel(a, t) for a, t in zip(result.alpha, own_a)],
                   beta_own_err=[_rel(b, t) for b, t in zip(result.beta, own_b)])
        if result.body is not None:
            out.update(mass_err=_rel(result.body.body_mass.value, p.body_mass),
                       yaw_inertia_err=_rel(result.body.yaw_inertia.value, p.yaw_inertia))
    try:
        overlay_cfg = law_config(rows)
    except ParameterError as exc:   # the node would not start: it runs nothing, nominal here
        out["node_refused"] = str(exc)
        overlay_cfg = law_config({})
    out["runs"] = {sc: {"nominal": run_member(member, sc, LAW, duration),
                        "overlay": run_member(member, sc, LAW, duration, overlay_cfg)}
                   for sc in SCENARIOS}
    out["wall_s"] = time.perf_counter() - t0
    return case, out


def cases(seed, draws, duration, excite_s):
    """Return one case per draw, in pairs: each mujoco draw before the rigid_body one below it.

    The pairs keep the draws that finish first (`bench_commissioning.py
    --json`, a run stopped early) of both plants.
    """
    return sorted([(seed, d, duration, excite_s) for d in draws],
                  key=lambda c: (c[1] // 2, c[1] % 2 == 0))
