"""`identify`: a `Recording` in, every model fitted, checked on held-back data, out.

Steps: check the recording; hold back the last ``validation_share`` of it;
choose how the voltages line up with the readings (the ``shift`` with the
smaller residual, `Windows`); fit Eq. 11 per wheel and the lumped model on
the first part; with stated `MotorConstants`, the body's mass and yaw
inertia; then, on the held-back part, the one-step error (a window's speed
change predicted from measured speeds and volts) and the free-run error (the
model run from the measured volts alone), each in % of the measured signal.

Which per-wheel ``alpha``, ``beta`` the robot description gets: the lumped
model's own-wheel values ``B_ii``, ``-A_ii`` (wheel i's response to its own
voltage and speed, the other wheels' part in ``B``, ``A`` counted apart) when
that model runs free on the held-back part at least as well as Eq. 11 per
wheel, else the Eq. 11 fits'. On independent drives the two agree; on one
rigid body Eq. 11 per wheel mixes the other wheels' voltages into each
``alpha`` (by how much depends on the signal, not on the robot). A law with
one ``alpha`` and one ``beta`` takes their means.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.identification.body import body_from_lumped
from omni_polar_control.core.identification.fit import RecordingError, Windows, check_recording
from omni_polar_control.core.identification.free_run import (
    nrmse_percent,
    simulate_lumped,
    simulate_wheels,
)
from omni_polar_control.core.identification.models import (
    fit_lumped,
    fit_wheel,
    lumped_one_step,
    wheel_one_step,
)
from omni_polar_control.core.identification.stats import Z95

COUPLED_GAIN = 1.0     # lumped free-run error at most this share of the per-wheel one: use it
POOR_RELATIVE = 0.10   # a 95 % half-width above 10 % of the value: "poorly excited"
POOR_FREE_RUN = 15.0   # [%] free-run error above this on the held-back part: warn


@dataclass
class IdentificationResult:
    """Everything `identify` found.

    Attributes
    ----------
    wheels : list of WheelFit
        Eq. 11 per wheel.
    lumped : LumpedFit or None
    body : BodyFit or None
        Only with stated motor constants.
    alpha, beta : numpy.ndarray, shape (3,)
        Per-wheel values for the robot description (see the module docstring).
    coupled : bool
        ``alpha``, ``beta`` are the lumped model's (it ran free as well as Eq. 11 or better).
    shift, m : int
        Voltage alignment and window half-width used (`Windows`).
    quality : dict
        ``{"wheels" | "lumped": {"one_step_pct": [3], "free_run_pct": [3]}}``.
    validation : dict
        ``t`` (n,), ``measured``, ``wheels`` and ``lumped`` (n, 3) speeds [rad/s] of
        the held-back part (interval means), for the figure.
    warnings : list of str
    info : dict
        Readings, duration, rate, estimation and validation spans [s].
    """

    wheels: list
    lumped: object
    body: object
    alpha: np.ndarray
    beta: np.ndarray
    coupled: bool
    shift: int
    m: int
    quality: dict
    validation: dict
    warnings: list = field(default_factory=list)
    info: dict = field(default_factory=dict)


def _fit_wheels(win, estimator="ls"):
    try:
        return [fit_wheel(win, i, estimator=estimator) for i in range(3)]
    except ValueError as exc:
        raise RecordingError("not excited", f"{exc}: drive the wheels both ways, away from "
                             "standstill (longer run or larger amplitude)") from None


def _choose_shift(rec, m):
    """Return the voltage alignment (0 or 1) whose per-wheel fits leave less residual."""
    best, best_cost = 0, math.inf
    for shift in (0, 1):
        win = Windows(rec, m, shift)
        cost = 0.0
        for i, fit in enumerate(_fit_wheels(win)):
            y, pred = wheel_one_step(win, i, fit)
            cost += float(np.mean((y - pred) ** 2))
        if cost < best_cost:
            best, best_cost = shift, cost
    return best


def identify(rec, geometry, constants=None, validation_share=0.25, window_s=0.05, shift=None,
             min_duration_s=10.0, estimator="ls"):
    """Identify the drives (and, with ``constants``, the body) from ``rec``.

    Parameters
    ----------
    rec : Recording
    geometry : Geometry
        The robot's L, R [m].
    constants : MotorConstants or None
        Stated motor constants (needed for mass and yaw inertia).
    validation_share : float
        Share of the run, at its end, held back for validation, in (0, 0.5].
    window_s : float
        Half-width of the hat [s] (rounded to whole readings, at least one).
    shift : int or None
        Voltage alignment (`Windows`); None = chosen by fit.
    min_duration_s : float
        Shortest run accepted [s].
    estimator : str
        ``ls`` or ``iv`` for the per-wheel fits (`fit_wheel`); the lumped
        model is always fitted by least squares.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    RecordingError
        For a recording that cannot be identified from (`check_recording`), or
        one whose wheels did not move steadily long enough.
    """
    if not 0.0 < validation_share <= 0.5:
        raise ValueError(f"validation_share must be in (0, 0.5], got {validation_share}")
    check_recording(rec, min_duration_s)
    n = len(rec.t)
    split = int(round(n * (1.0 - validation_share)))
    est, val = rec.part(0, split), rec.part(split - 1, n)
    h = float(np.median(np.diff(rec.t)))
    m = max(1, int(round(window_s / h)))
    if shift is None:
        shift = _choose_shift(est, m)
    win = Windows(est, m, shift)
    if estimator == "iv" and rec.injected is None:
        raise RecordingError("no injected signal", "the iv estimator needs the excitation "
                             "topic in the bag (bringup --excite --record)")
    wheels = _fit_wheels(win, estimator)
    warnings = []
    lumped = body = None
    try:
        lumped = fit_lumped(win, geometry)
    except ValueError as exc:
        warnings.append(f"lumped model not fitted: {exc}")
    if constants is not None and lumped is not None:
        body = body_from_lumped(lumped, constants, geometry)
    quality, validation = _validate(val, m, shift, wheels, lumped, geometry)
    coupled = lumped is not None and float(np.mean(quality["lumped"]["free_run_pct"])) \
        <= COUPLED_GAIN * float(np.mean(quality["wheels"]["free_run_pct"]))
    if coupled:
        alpha, beta = lumped.diagonal()
    else:
        alpha = np.array([w.alpha.value for w in wheels])
        beta = np.array([w.beta.value for w in wheels])
    warnings += _warnings(rec, wheels, lumped, body, quality, coupled)
    info = {"readings": n, "duration_s": rec.duration, "rate_hz": 1.0 / h,
            "estimation_s": (0.0, float(rec.t[split - 1] - rec.t[0])),
            "validation_s": (float(rec.t[split - 1] - rec.t[0]), rec.duration),
            "injected": rec.injected is not None, "estimator": estimator}
    return IdentificationResult(wheels, lumped, body, alpha, beta, coupled, shift, m, quality,
                                validation, warnings, info)


def _validate(val, m, shift, wheels, lumped, geometry):
    """One-step and free-run errors on the held-back part, and its speeds for the figure."""
    win = Windows(val, m, shift)
    measured = np.diff(val.angle, axis=0) / np.diff(val.t)[:, None]
    one = []
    for i, fit in enumerate(wheels):
        y, pred = wheel_one_step(win, i, fit)
        one.append(float(nrmse_percent(y[:, None], pred[:, None])[0]) if y.size else math.nan)
    sim_w = simulate_wheels(val, wheels, shift)
    quality = {"wheels": {"one_step_pct": one,
                          "free_run_pct": nrmse_percent(measured, sim_w).tolist()}}
    t_mid = 0.5 * (val.t[1:] + val.t[:-1])
    validation = {"t": t_mid, "measured": measured, "wheels": sim_w, "lumped": None}
    if lumped is not None:
        sim_l = simulate_lumped(val, lumped, geometry, shift)
        y, pred = lumped_one_step(win, lumped, geometry)
        one_l = nrmse_percent(y, pred).tolist() if len(y) else [math.nan] * 3
        quality["lumped"] = {"one_step_pct": one_l,
                             "free_run_pct": nrmse_percent(measured, sim_l).tolist()}
        validation["lumped"] = sim_l
    return quality, validation


def _warnings(rec, wheels, lumped, body, quality, coupled):
    out = []
    for i, w in enumerate(wheels):
        name = f"wheel {i + 1}"
        if not w.both_ways:
            out.append(f"{name} turned one way only: Coulomb friction and a constant term "
                       "cannot be told apart (fitted: a constant term)")
        if coupled:
            continue  # Eq. 11 alone is not this robot's model: its intervals say little
        for label, e in (("alpha", w.alpha), ("beta", w.beta), ("f0", w.f0), ("fc", w.fc)):
            if e is not None and e.relative > POOR_RELATIVE:
                out.append(f"{name}: {label} poorly excited (95 % interval "
                           f"+-{100 * e.relative:.0f} % of the value)")
        if w.check is not None:
            for label in ("alpha", "beta"):
                a, b = getattr(w, label), w.check[label]
                if abs(a.value - b.value) > math.hypot(a.half_width, b.half_width):
                    out.append(f"{name}: {label} {a.value:.4g} and {b.value:.4g} by "
                               f"{w.check['method']} disagree beyond their intervals: the "
                               "feedback may bias least squares (try the other estimator)")
    if rec.injected is None:
        out.append("no injected signal in the recording: the instrumental-variable check "
                   "was not run")
    key = "lumped" if coupled else "wheels"
    worst = max(quality[key]["free_run_pct"])
    if worst > POOR_FREE_RUN:
        out.append(f"the {key} model explains the held-back part poorly (free-run error "
                   f"{worst:.0f} %)")
    if coupled:
        sd = np.sqrt(np.clip(np.diag(lumped.cov), 0.0, None)) * Z95
        for i in range(3):
            for label, value, hw in (("alpha", lumped.b[i, i], sd[9 + 4 * i]),
                                     ("beta", -lumped.a[i, i], sd[4 * i])):
                if hw > POOR_RELATIVE * abs(value):
                    out.append(f"wheel {i + 1}: {label} of the lumped model poorly excited "
                               f"(95 % interval +-{100 * hw / abs(value):.0f} % of the value)")
        diag = float(np.mean(np.abs(np.diag(lumped.b))))
        off = float(np.max(np.abs(lumped.b - np.diag(np.diag(lumped.b)))))
        if body is None and off > 0.05 * diag:
            out.append(f"the wheels are coupled (one body: off-diagonal input up to "
                       f"{100 * off / diag:.0f} % of the diagonal): state the motor constants "
                       "to get its mass and yaw inertia")
    if body is not None:
        for label, e in (("body mass", body.body_mass), ("yaw inertia", body.yaw_inertia)):
            if e.relative > POOR_RELATIVE:
                out.append(f"{label} poorly excited (95 % interval +-{100 * e.relative:.0f} %)")
        m = body.body_mass.value
        if m > 0 and abs(body.mass_from_kappa - m) > 0.3 * m:
            out.append(f"the body's velocity-product term implies {body.mass_from_kappa:.1f} kg "
                       f"against {m:.1f} kg from the input matrix: check the stated motor "
                       "constants and the wheel inertia")
    return out
