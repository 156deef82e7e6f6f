"""The runs of ``bench_plants.py``: one case, the sweep's random platforms, estimate summaries.

A case is a plain tuple (picklable, for the worker pool); `run_case` turns it
into one `simulate` call and returns only the figures the tables need (no
arrays cross the process boundary).
"""

import hashlib
import math
from dataclasses import replace

import numpy as np

from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate

#: Body mass the controllers are configured for [kg] (the robot description's).
NOMINAL_MASS_KG = 12.0
#: Heavier body, hidden from the controllers [kg].
HEAVY_MASS_KG = 20.0
#: Estimate name -> the `ControllerConfig` fields of its projection bounds, and whether
#: they act only with ``projection`` on (``f_hat`` is always kept in its box).
ESTIMATE_BOUNDS = {"alpha_hat": ("alpha_min", "alpha_max", True),
                   "beta_hat": ("beta_min", "beta_max", True),
                   "f_hat": ("f_min", "f_max", False)}
#: A run whose true position RMS exceeds this has lost the reference [m].
LOST_M = 0.05


def controller_config(preset):
    """Return the configuration every controller runs with: the preset, nothing retuned."""
    return ControllerConfig.preset(Preset(preset))


def options(platform=None, seed=0):
    """Return the realism of every run: quantized encoders, a one-sample delay."""
    return SimOptions(real_encoders=True, delay_steps=1, platform=platform, seed=seed)


def nominal_platform(mass=NOMINAL_MASS_KG):
    """Return the robot description's platform (`PlatformParams` defaults) with body ``mass``.

    The yaw inertia scales with the mass (same shape): 20 kg is a heavier robot,
    not a denser one at the rim.
    """
    base = PlatformParams(geometry=controller_config("practical").geometry)
    return base if mass == base.body_mass else base.with_mass(mass)


def random_platform(rng):
    """Draw one platform of the sweep (see ``bench_plants.py``'s docstring).

    The gearmotor is drawn first (J in [0.02, 0.08] kg·m², with the motor
    constants whose lifted wheel answers with alpha = beta = 0.4, as the
    description's are), then every constant is perturbed on its own: k_t,
    k_e, R_a by a factor in [0.7, 1.3], viscous and Coulomb friction in
    [0.5, 1.5], each wheel's spread in [0.9, 1.1]; body mass in [6, 25] kg
    (yaw inertia scaled with it).

    Parameters
    ----------
    rng : numpy.random.Generator

    Returns
    -------
    PlatformParams
    """
    u = rng.uniform
    geometry = controller_config("practical").geometry
    base = PlatformParams.from_free_wheel(0.4, 0.4, wheel_inertia=u(0.02, 0.08),
                                          geometry=geometry)
    base = base.with_mass(u(6.0, 25.0))
    return replace(base,
                   torque_constant=base.torque_constant * u(0.7, 1.3),
                   emf_constant=base.emf_constant * u(0.7, 1.3),
                   armature_resistance=base.armature_resistance * u(0.7, 1.3),
                   viscous_friction=base.viscous_friction * u(0.5, 1.5),
                   coulomb_friction=base.coulomb_friction * u(0.5, 1.5),
                   wheel_spread=tuple(float(s) for s in u(0.9, 1.1, size=3)))


def sweep_platforms(n, seed):
    """Return ``n`` random platforms, the same for every controller (one generator, ``seed``)."""
    rng = np.random.default_rng(seed)
    return [random_platform(rng) for _ in range(n)]


def estimate_changes(t, estimates, last_s):
    """Return ``{name: (final, final - value last_s before the end)}`` of each estimate.

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Period starts [s].
    estimates : dict of str to numpy.ndarray, shape (n,)
    last_s : float
        Window at the end [s].
    """
    if len(t) == 0:
        return {}
    dt = t[1] - t[0] if len(t) > 1 else 0.0
    start = int(np.searchsorted(t, t[-1] + dt - last_s - 1e-9))
    return {k: (float(v[-1]), float(v[-1] - v[start])) for k, v in estimates.items()}


def longest_true_run(mask):
    """Return the length of the longest stretch of True in a boolean array (samples)."""
    best = cur = 0
    for value in mask:
        cur = cur + 1 if value else 0
        best = max(best, cur)
    return best


def parked(estimates, config, dt, bounds=None):
    """Return, per bounded estimate, how it sat at its projection bounds.

    Parameters
    ----------
    estimates : dict of str to numpy.ndarray, shape (n,)
    config : ControllerConfig
        The bounds of the scalar laws' estimates (`ESTIMATE_BOUNDS`).
    dt : float
        Control period [s].
    bounds : dict of str to (float, float) or None
        ``{name: (low, high)}`` the controller states itself (its
        ``estimate_bounds()``, e.g. the platform law's physical estimates);
        these win over `ESTIMATE_BOUNDS`.

    Returns
    -------
    dict of str to (bool, bool, float, float)
        ``(touched, at the end, longest stretch [s], total time [s])`` at a
        bound (the projection clips to the bound exactly: equality counts).
    """
    own = bounds or {}
    out = {}
    for name, series in estimates.items():
        if name in own:
            lo, hi = own[name]
        else:
            fields = ESTIMATE_BOUNDS.get(name)
            if fields is None or (fields[2] and not config.projection):
                continue
            lo, hi = getattr(config, fields[0]), getattr(config, fields[1])
        at = (series <= lo) | (series >= hi)
        out[name] = (bool(at.any()), bool(at[-1]) if len(at) else False,
                     longest_true_run(at) * dt, float(np.sum(at)) * dt)
    return out


def run_case(case):
    """Run one case and return ``(case, figures)``.

    Parameters
    ----------
    case : tuple
        ``(controller, preset, plant, scenario, platform or None, duration_s,
        settle_s, last_s, label)``: names as strings (`ControllerKind`,
        `Preset`, `PlantKind` values, a scenario name); ``platform`` None =
        the plant's default; ``label`` is the caller's key.

    Returns
    -------
    tuple
        ``case`` and a dict of the `metrics` the tables use, ``estimates``
        (`estimate_changes`), ``parked`` (`parked`) and ``wall_s``.
    """
    controller, preset, plant, scenario, platform, duration, settle, last_s, _ = case
    config = controller_config(preset)
    sc = SCENARIOS[scenario].with_changes(duration_s=duration, settle_time_s=settle,
                                          plant_kind=PlantKind(plant))
    kind = ControllerKind(controller)
    law = make_controller(kind, config)
    res = simulate(sc, kind, config, options(platform), controller=law)
    keep = ("rms_position_error_m", "rms_position_error_measured_m", "odometry_drift_final_m",
            "odometry_drift_rms_m", "mean_speed_scale", "rms_voltage_v",
            "voltage_saturated_fraction", "diverged", "stopped_early", "n_steps")
    m = {k: res.metrics[k] for k in keep}
    m["estimates"] = estimate_changes(res.t, res.estimates, last_s)
    own = getattr(law, "estimate_bounds", None)
    m["parked"] = parked(res.estimates, config, 1.0 / sc.rate_hz,
                         own() if own is not None else None)
    m["wall_s"] = res.wall_time_s
    m["lost"] = not res.metrics["rms_position_error_m"] < LOST_M  # NaN counts as lost
    m["hash"] = arrays_hash(res)
    return case, m


def arrays_hash(res):
    """Return a short SHA-256 of a run's time series: the same hash, the same numbers.

    Covers the true and measured pose, the reference, the wheel speeds, both
    voltages and every estimate, as raw float64 bytes: a refactoring that is
    meant to change nothing shows here to the last bit.
    """
    h = hashlib.sha256()
    for name in ("t", "z", "z_meas", "z_d", "omega", "omega_meas", "voltage", "voltage_cmd"):
        h.update(np.ascontiguousarray(getattr(res, name), dtype=np.float64).tobytes())
    for name in sorted(res.estimates):
        h.update(name.encode())
        h.update(np.ascontiguousarray(res.estimates[name], dtype=np.float64).tobytes())
    return h.hexdigest()[:16]


def lifted_wheel_range(platforms):
    """Return ``((alpha_lo, alpha_hi), (beta_lo, beta_hi))`` of the platforms' lifted wheels."""
    ab = np.array([p.free_wheel_alpha_beta() for p in platforms])
    return (float(ab[:, 0].min()), float(ab[:, 0].max())), \
        (float(ab[:, 1].min()), float(ab[:, 1].max()))


def finite_or_nan(values):
    """Return the finite values of a list (NaN and inf dropped) as an array."""
    arr = np.asarray(values, dtype=float)
    return arr[np.isfinite(arr)] if arr.size else arr


def fmt(x, digits=3):
    """Format a float for a table cell ('–' for NaN)."""
    return "–" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}g}"
