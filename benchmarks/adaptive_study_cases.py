"""The adaptive study's cases: the remedies, scenarios and jobs it runs.

A job is ``(scenario, kind, preset, overrides, realism, rate, duration)``;
`job_key` makes it hashable. ``realism`` is None (ideal sensing), `REAL` or
`EDGE`. `benchmarks/adaptive_study.py` runs the jobs and
`benchmarks/adaptive_study_page.py` writes their page.
"""

from omni_polar_control.core.controllers import ControllerKind, Preset
from omni_polar_control.core.paper.adaptation_options import (
    AdaptationRule,
    EstimateWindup,
    Leakage,
)
from omni_polar_control.sim.scenarios import SCENARIOS

A, R, PI = ControllerKind.ADAPTIVE, ControllerKind.ROBUST, ControllerKind.CARTESIAN_PI
REAL = "real"  # real encoders (r_g = 20, starting mid-count) and a one-sample delay
EDGE = "edge"  # the same with the wheels starting exactly on a count edge (worst case)

#: The sampled-adaptation remedies switched off: the practical preset before them.
OLD = dict(normalisation=0.0, lambda_beta=2.0, lambda_f=0.0, adaptation_error_limit=None,
           speed_scale_time_constant=0.0, speed_voltage_margin=1.0)
FINAL = {}  # the PRACTICAL preset as it is now
SLOW = dict(speed_scale_time_constant=0.1, speed_voltage_margin=0.8)

#: The measurement cases of the remedy table: (scenario, realism).
CASES = [("payload", None), ("payload", REAL), ("limacon-x10", None),
         ("limacon-x10-payload", None), ("limacon-x10-payload", REAL)]

#: (label, controller, overrides of PRACTICAL). Each row changes one thing.
REMEDIES = [
    ("practical before the remedies (gradient, λ = 2, projection, freeze)", A, OLD),
    ("+ discrete-time (implicit) update", A, dict(OLD, adaptation_rule=AdaptationRule.DISCRETE)),
    ("+ normalised gradient μ = 1", A, dict(OLD, normalisation=1.0)),
    ("+ normalised gradient μ = 3", A, dict(OLD, normalisation=3.0)),
    ("+ normalised gradient μ = 10", A, dict(OLD, normalisation=10.0)),
    ("+ f̂ (λ_f = 2)", A, dict(OLD, lambda_f=2.0)),
    ("+ f̂ + μ = 3", A, dict(OLD, lambda_f=2.0, normalisation=3.0)),
    ("+ f̂ + μ = 3 + smoothed slowdown (0.1 s, 80 %)", A,
     dict(OLD, lambda_f=2.0, normalisation=3.0, **SLOW)),
    ("  … + σ-modification σ = 0.01", A, dict(OLD, lambda_f=2.0, normalisation=3.0,
                                              leakage=Leakage.SIGMA, leakage_gain=0.01, **SLOW)),
    ("  … + e-modification 0.3", A, dict(OLD, lambda_f=2.0, normalisation=3.0,
                                         leakage=Leakage.E_MODIFICATION, leakage_gain=0.3,
                                         **SLOW)),
    ("  … + dead zone 0.05 on η", A, dict(OLD, lambda_f=2.0, normalisation=3.0, dead_zone=0.05,
                                          **SLOW)),
    ("  … + anti-windup SCALE (not FREEZE)", A,
     dict(OLD, lambda_f=2.0, normalisation=3.0, estimate_windup=EstimateWindup.SCALE, **SLOW)),
    ("  … + no anti-windup", A, dict(OLD, lambda_f=2.0, normalisation=3.0, anti_windup=False,
                                     **SLOW)),
    ("  … + hold while position error > 5 cm", A,
     dict(OLD, lambda_f=2.0, normalisation=3.0, adaptation_error_limit=0.05, **SLOW)),
    ("**final** (… + λ_β = 6, λ_f = 10)", A, FINAL),
    ("final with discrete-time update", A, dict(adaptation_rule=AdaptationRule.DISCRETE)),
    ("final without f̂", A, dict(lambda_f=0.0)),
    ("final without normalisation", A, dict(normalisation=0.0)),
    ("final without smoothed slowdown", A, dict(speed_scale_time_constant=0.0,
                                                speed_voltage_margin=1.0)),
    ("final with boundary layer ε = 0.02", A, dict(boundary_layer=0.02)),
    ("final with boundary layer ε = 0.2", A, dict(boundary_layer=0.2)),
    ("final with k1 = 6 (both laws would change)", A, dict(k1=6.0)),
    ("robust, practical before the remedies", R, OLD),
    ("robust, final practical", R, FINAL),
    ("robust, final practical, k1 = 6", R, dict(k1=6.0)),
    ("Cartesian PI, practical before the remedies (the baseline)", PI, OLD),
    ("Cartesian PI, final practical (smoothed slowdown)", PI, FINAL),
]

#: Scenarios of the results table (motors can run them at 24 V) and their rates.
TABLE_SCENARIOS = ["payload", "limacon-x10", "limacon-x10-payload", "ellipse-robot",
                   "limacon-robot", "rose-1/3-jump"]
#: Scenarios the stability sweep runs (everything the motors can run at 24 V).
SWEEP_SCENARIOS = ["payload", "limacon-x10", "limacon-x10-payload", "ellipse-robot",
                   "limacon-robot", "rose-1/3", "rose-4", "rose-1/3-jump"]
INIT_ERRORS = [(1.5, 1.5), (0.5, 0.5), (1.5, 0.5), (0.5, 1.5)]


def table_jobs():
    """Return the jobs of the results table."""
    jobs = []
    for sc in TABLE_SCENARIOS:
        rates = [None] if sc == "rose-1/3-jump" else [100.0, 200.0]
        for rate in rates:
            for kind in (R, A, PI):
                for preset in (Preset.PAPER, Preset.PRACTICAL):
                    jobs.append((sc, kind, preset, {}, None, rate, None))
        if sc in ("payload", "limacon-x10", "limacon-x10-payload"):
            for kind in (R, A, PI):
                jobs.append((sc, kind, Preset.PRACTICAL, {}, REAL, 100.0, None))
    jobs.append(("rose-1/3-jump", R, Preset.PRACTICAL, {}, None, 100.0, None))
    jobs.append(("rose-1/3-jump", A, Preset.PRACTICAL, {}, None, 100.0, None))
    return jobs


def sweep_jobs():
    """Return the jobs of the stability sweep."""
    jobs = []
    for sc in SWEEP_SCENARIOS:
        true_a, true_b = SCENARIOS[sc].plant.alpha, SCENARIOS[sc].plant.beta
        for rate in (100.0, 200.0):
            for fa, fb in INIT_ERRORS:
                ov = dict(alpha_hat_initial=fa * true_a, beta_hat_initial=fb * true_b)
                jobs.append((sc, A, Preset.PRACTICAL, ov, None, rate, None))
    return jobs


EPSILONS = ((0.05, {}), (0.02, {"boundary_layer": 0.02}))  # 0.05 is the preset's own


def epsilon_jobs():
    """Both polar laws at the same boundary layers on `payload`, ideal and real sensing."""
    return [("payload", kind, Preset.PRACTICAL, ov, realism, None, None)
            for _eps, ov in EPSILONS for kind in (R, A) for realism in (None, REAL)]


def job_key(job):
    """Return a hashable key of ``job`` (its overrides sorted, enums by value)."""
    sc, kind, preset, ov, realism, rate, duration = job
    return (sc, kind.value, preset.value, tuple(sorted((k, repr(v)) for k, v in ov.items())),
            realism, rate, duration)
