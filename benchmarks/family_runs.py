"""The runs of ``bench_family.py``: one plant family draw, one scenario, one controller.

A case is a plain tuple ``(seed, draw, scenario, controller, duration_s)``
(picklable, for the Dask workers); `run_case` returns only figures (no arrays
leave the worker). `pair_rows` puts each law beside PI on the same draw and
scenario.
"""

import math

import numpy as np
from plant_runs import controller_config, nominal_platform, parked

from omni_polar_control.core.controllers import ControllerKind, make_controller
from omni_polar_control.plants.family import PlantFamily
from omni_polar_control.sim.options import family_options
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import simulate

PRESET = "practical"
GROWTH_WINDOW_S = 20.0  # [s] U RMS over the last window against the one after settling
BASELINE = ControllerKind.CARTESIAN_PI.value
#: estimate -> the draw's truth it is judged against.
TRUTH = {"mass_hat": lambda p: p.body_mass, "yaw_inertia_hat": lambda p: p.yaw_inertia}


def family(seed):
    """Return the family of the benchmark: around the description, the controllers' geometry."""
    return PlantFamily(seed, base=nominal_platform())


def _rms(a):
    return float(np.sqrt(np.mean(np.square(a)))) if len(a) else math.nan


def growth_windows(duration, settle):
    """Return ``(first window start, window length)`` [s]: 20 s, shorter on a short run."""
    width = min(GROWTH_WINDOW_S, max(duration - settle, 0.0) / 2.0)
    return settle, width


def voltage_figures(t, volts, settle_time_s, voltage_limit):
    """Return ``{"saturated", "growth"}`` of one run's voltages (the benchmark's figures).

    Parameters
    ----------
    t : array, shape (n,)
        Reading times [s] from the run's start.
    volts : array, shape (n, 3)
        The wheels' voltages [V] at those readings.
    settle_time_s : float
        The scenario's settle time [s]: the first growth window starts there.
    voltage_limit : float
        [V]: a reading with any wheel at it (within 1e-9 V) is saturated.

    Returns
    -------
    dict
        ``saturated``: share of the readings (whole run); ``growth``: U RMS over
        the last window over that of the window after settling (`growth_windows`).
    """
    t, volts = np.asarray(t, float), np.asarray(volts, float)
    start, width = growth_windows(float(t[-1]) if len(t) else 0.0, settle_time_s)
    first = volts[(t >= start) & (t < start + width)]
    last = volts[t >= t[-1] - width + 1e-9] if len(t) else volts
    lim = float(voltage_limit)
    return {"saturated": float(np.mean(np.any(np.abs(volts) >= lim - 1e-9, axis=1))),
            "growth": _rms(last) / _rms(first) if width > 0 else math.nan}


def run_case(case):
    """Run one case; return ``(case, figures)`` (see the module docstring).

    Figures: ``rms_true_m`` / ``rms_measured_m`` (position, from the scenario's
    settle time on), ``u_rms_v`` (from settle on), ``saturated`` (share of
    readings with any wheel at the voltage limit, whole run), ``growth`` (U
    RMS over the last window over that of the window after settling,
    `growth_windows`), ``estimates`` (name -> mean over the second half /
    the draw's truth, `TRUTH`), ``at_bound`` (estimates that touched a
    projection bound), ``diverged``, ``wall_s``.
    """
    seed, draw, scenario, controller, duration = case
    return case, run_member(family(seed).draw(draw), scenario, controller, duration)


def run_member(member, scenario, controller, duration, config=None):
    """Run ``controller`` on a family ``member``; return the figures of `run_case`.

    ``config``: the law's `ControllerConfig` (None: the practical preset as it
    is, configured for the nominal robot); e.g. one whose platform model is a
    commissioned robot's description (``bench_commissioning.py``).
    """
    base = SCENARIOS[scenario]
    # A short run (a smoke) settles over half of it at most: its windows stay non-empty.
    sc = base.with_changes(duration_s=duration, plant_kind=member.kind,
                           settle_time_s=min(base.settle_time_s, 0.5 * duration))
    kind = ControllerKind(controller)
    config = controller_config(PRESET) if config is None else config
    law = make_controller(kind, config)
    res = simulate(sc, kind, config, family_options(member, sc.rate_hz, duration),
                   controller=law)
    t = res.t
    half = t >= 0.5 * duration
    est = {}
    for name, truth in TRUTH.items():
        if name in res.estimates:
            est[name] = float(np.mean(res.estimates[name][half])) / truth(member.platform)
    own = getattr(law, "estimate_bounds", None)
    at = parked(res.estimates, config, 1.0 / sc.rate_hz, own() if own is not None else None)
    m = res.metrics
    return {
        "rms_true_m": m["rms_position_error_m"], "rms_measured_m":
            m["rms_position_error_measured_m"], "u_rms_v": m["rms_voltage_v"],
        **voltage_figures(t, res.voltage, sc.settle_time_s, sc.voltage_limit),
        "estimates": est, "at_bound": sorted(k for k, v in at.items() if v[0]),
        "diverged": bool(m["diverged"]), "wall_s": res.wall_time_s, "kind": member.kind.value,
    }


def cases(seed, draws, scenarios, controllers, duration):
    """Return every case, mujoco draws first (the pool ends on the short runs)."""
    out = [(seed, d, s, c, duration) for d in draws for s in scenarios for c in controllers]
    return sorted(out, key=lambda c: c[1] % 2 == 0)


def pair_rows(results):
    """Return one row per (law, draw, scenario) with PI's run of the same beside it.

    Each row: ``seed, draw, scenario, controller, kind`` and the ratios
    ``ratio_measured`` / ``ratio_true`` (PI's RMS / the law's: > 1 = the law
    is better), ``u_ratio`` (the law's U RMS / PI's), ``saturated``,
    ``growth``, ``estimates``, ``at_bound``, ``diverged``.
    """
    by = {case[:4]: m for case, m in results}
    rows = []
    for (seed, draw, scenario, ctl), m in sorted(by.items()):
        pi = by.get((seed, draw, scenario, BASELINE))
        if ctl == BASELINE or pi is None:
            continue
        rows.append({"seed": seed, "draw": draw, "scenario": scenario, "controller": ctl,
                     "kind": m["kind"],
                     "ratio_measured": pi["rms_measured_m"] / m["rms_measured_m"],
                     "ratio_true": pi["rms_true_m"] / m["rms_true_m"],
                     "u_ratio": m["u_rms_v"] / pi["u_rms_v"], "saturated": m["saturated"],
                     "growth": m["growth"], "estimates": m["estimates"],
                     "at_bound": m["at_bound"], "diverged": m["diverged"]})
    return rows
