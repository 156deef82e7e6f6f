"""Runs as arrays, their metrics, CSV and figures: shared by the simulator and the bag report.

`SimResult` holds one row per control period. The simulator builds one from
its logged rows; a bag report builds one from recorded arrays with
`SimResult.from_arrays` and gets the same `metrics`, `write_csv` and
`write_figures`. matplotlib is imported inside `write_figures` only (Agg), so
nothing on the control path ever imports it.
"""

import csv
import json
import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.types import LimitFlags, ReferenceKind

#: ``alpha_hat`` at or below this (it crossed zero), or at or above
#: `ALPHA_HAT_CEILING`, counts as divergence of the adaptation.
ALPHA_HAT_FLOOR = 1e-6
ALPHA_HAT_CEILING = 1e3

_VEC3 = ("z", "z_meas", "z_d", "z_d_dot", "omega", "omega_meas", "voltage", "voltage_cmd",
         "omega_star", "eta", "pose_error", "disturbance")
_VEC1 = ("t", "speed_scale", "path_parameter", "alpha_true", "beta_true")


@dataclass
class SimResult:
    """The time series of one run, one row per control period.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Start of each period [s].
    z, z_meas : numpy.ndarray, shape (n, 3)
        True and measured polar pose ``[r, φ, θ]`` [m, rad, rad].
    xy : numpy.ndarray, shape (n, 2)
        True Cartesian position [m] about the polar origin.
    z_d, z_d_dot : numpy.ndarray, shape (n, 3)
        Reference and its rate.
    omega, omega_meas : numpy.ndarray, shape (n, 3)
        True and measured wheel speeds [rad/s].
    voltage, voltage_cmd : numpy.ndarray, shape (n, 3)
        Applied voltage (after delay, DAC, plant clamp) and the controller's [V].
    omega_star, eta, pose_error : numpy.ndarray, shape (n, 3)
        The controller's ``ω*`` [rad/s], ``η`` and ``Z_e`` [m, rad, rad].
    estimates : dict of str to numpy.ndarray, shape (n,)
        Named estimates (``alpha_hat``, ``beta_hat``, ...).
    flags : numpy.ndarray of int, shape (n,)
        `LimitFlags` bits.
    speed_scale, path_parameter : numpy.ndarray, shape (n,)
        Path-following slowdown in [0, 1] and φ_d [rad] (NaN for tracking).
    faults : numpy.ndarray of bool, shape (n,)
        Steps where the controller fell back to 0 V.
    alpha_true, beta_true : numpy.ndarray, shape (n,)
        True drive parameters (NaN when unknown, e.g. on the robot).
    disturbance : numpy.ndarray, shape (n, 3)
        True ``f`` [rad/s²] (NaN when unknown).
    name, controller, preset : str
    kind : ReferenceKind
    curve : Curve or None
        For the distance-to-path metric and the figures.
    rate_hz, settle_time_s, wall_time_s : float
    stopped_early : bool
        The simulator ended the run because the plant diverged.
    fault_count : int
    metrics : dict
    """

    t: np.ndarray
    z: np.ndarray
    z_d: np.ndarray
    voltage: np.ndarray
    xy: np.ndarray = None
    z_meas: np.ndarray = None
    z_d_dot: np.ndarray = None
    omega: np.ndarray = None
    omega_meas: np.ndarray = None
    voltage_cmd: np.ndarray = None
    omega_star: np.ndarray = None
    eta: np.ndarray = None
    pose_error: np.ndarray = None
    estimates: dict = field(default_factory=dict)
    flags: np.ndarray = None
    speed_scale: np.ndarray = None
    path_parameter: np.ndarray = None
    faults: np.ndarray = None
    alpha_true: np.ndarray = None
    beta_true: np.ndarray = None
    disturbance: np.ndarray = None
    name: str = ""
    controller: str = ""
    preset: str = ""
    kind: ReferenceKind = ReferenceKind.TRACKING
    curve: object = None
    rate_hz: float = math.nan
    settle_time_s: float = 0.0
    wall_time_s: float = math.nan
    stopped_early: bool = False
    fault_count: int = 0
    metrics: dict = field(default_factory=dict)

    def __post_init__(self):
        n = len(self.t)
        for name in _VEC3:
            if getattr(self, name) is None:
                setattr(self, name, np.full((n, 3), math.nan))
        for name in _VEC1:
            if getattr(self, name) is None:
                setattr(self, name, np.full(n, 1.0 if name == "speed_scale" else math.nan))
        if self.xy is None:
            self.xy = np.column_stack(
                (self.z[:, 0] * np.cos(self.z[:, 1]), self.z[:, 0] * np.sin(self.z[:, 1]))
            )
        if self.z_meas is None or np.all(np.isnan(self.z_meas)):
            self.z_meas = self.z.copy()
        if self.flags is None:
            self.flags = np.zeros(n, dtype=np.int64)
        if self.faults is None:
            self.faults = np.zeros(n, dtype=bool)

    @classmethod
    def from_arrays(cls, t, z, z_d, voltage, **optional):
        """Build a result from plain arrays (e.g. read from a bag).

        Parameters
        ----------
        t : array_like, shape (n,)
        z, z_d, voltage : array_like, shape (n, 3)
        **optional
            Any other attribute of `SimResult` (arrays are converted; missing
            series become NaN). ``metrics`` is computed unless given.
        """
        arrays = {}
        for key, value in optional.items():
            if key in _VEC3 or key in _VEC1 or key in ("xy", "flags", "faults"):
                value = np.asarray(value)
            elif key == "estimates":
                value = {k: np.asarray(v, dtype=float) for k, v in value.items()}
            arrays[key] = value
        run = cls(np.asarray(t, dtype=float), np.asarray(z, dtype=float),
                  np.asarray(z_d, dtype=float), np.asarray(voltage, dtype=float), **arrays)
        if not run.metrics:
            run.metrics = metrics(run)
        return run

    def estimate(self, name):
        """Return the array of estimate ``name``, creating it (NaN) on first use."""
        arr = self.estimates.get(name)
        if arr is None:
            arr = self.estimates[name] = np.full(len(self.t), math.nan)
        return arr

    def truncate(self, n):
        """Keep the first ``n`` rows (after a run stopped early)."""
        for name in (*_VEC3, *_VEC1, "xy", "flags", "faults"):
            setattr(self, name, getattr(self, name)[:n])
        self.estimates = {k: v[:n] for k, v in self.estimates.items()}


# --- metrics --------------------------------------------------------------------


def _rms(x):
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def _max(x):
    x = np.asarray(x, dtype=float)
    return float(np.max(x)) if x.size else math.nan


def _curve_arrays(curve, phi):
    ev = getattr(curve, "evaluate", None)
    if ev is not None:
        return ev(phi)
    flat = phi.ravel()
    f = np.array([curve.f(p) for p in flat]).reshape(phi.shape)
    df = np.array([curve.df(p) for p in flat]).reshape(phi.shape)
    ddf = np.array([curve.ddf(p) for p in flat]).reshape(phi.shape)
    return f, df, ddf


def distance_to_curve(curve, xy, phi_guess, window=0.6, samples=25, newton_steps=4):
    """Return the distance [m] from each point to the curve ``r = f(φ)``, locally.

    For each point, the curve is sampled over ``φ_guess ± window`` and the
    best sample is refined by Newton's method on ``d/dφ |c(φ) − p|² = 0``
    (steps clamped to the grid spacing, kept only where they reduce the
    distance).

    Parameters
    ----------
    curve : Curve
    xy : numpy.ndarray, shape (n, 2)
        Points [m].
    phi_guess : numpy.ndarray, shape (n,)
        Curve parameter near which to look [rad] (the robot's polar angle or
        the path parameter).

    Returns
    -------
    numpy.ndarray, shape (n,)
    """
    xy = np.asarray(xy, dtype=float)
    guess = np.asarray(phi_guess, dtype=float)
    if xy.size == 0:
        return np.zeros(0)
    offsets = np.linspace(-window, window, samples)
    grid = guess[:, None] + offsets[None, :]
    f, _, _ = _curve_arrays(curve, grid)
    d2 = (f * np.cos(grid) - xy[:, :1]) ** 2 + (f * np.sin(grid) - xy[:, 1:]) ** 2
    best = np.nanargmin(np.where(np.isfinite(d2), d2, np.inf), axis=1)
    rows = np.arange(len(guess))
    phi = grid[rows, best]
    dist2 = d2[rows, best]
    step_max = offsets[1] - offsets[0]
    for _ in range(newton_steps):
        f, df, ddf = _curve_arrays(curve, phi)
        c, s = np.cos(phi), np.sin(phi)
        ex, ey = f * c - xy[:, 0], f * s - xy[:, 1]
        tx, ty = df * c - f * s, df * s + f * c
        ax, ay = (ddf - f) * c - 2 * df * s, (ddf - f) * s + 2 * df * c
        g = ex * tx + ey * ty
        gp = tx * tx + ty * ty + ex * ax + ey * ay
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(gp > 0, -g / gp, 0.0)
        step = np.clip(np.nan_to_num(step), -step_max, step_max)
        cand = phi + step
        fc, _, _ = _curve_arrays(curve, cand)
        d2c = (fc * np.cos(cand) - xy[:, 0]) ** 2 + (fc * np.sin(cand) - xy[:, 1]) ** 2
        better = np.isfinite(d2c) & (d2c < dist2)
        phi = np.where(better, cand, phi)
        dist2 = np.where(better, d2c, dist2)
    return np.sqrt(dist2)


def _finite_series(run):
    series = [run.z, run.voltage] + list(run.estimates.values())
    return all(np.all(np.isfinite(a)) for a in series)


def metrics(run):
    """Return the metrics of a run.

    Errors are measured from ``settle_time_s`` on; voltages' peak over the
    whole run, their RMS after settling.

    Keys
    ----
    settle_time_s, duration_s, n_steps,
    rms_position_error_m, max_position_error_m, final_position_error_m
        Euclidean distance between the true position and the reference point.
    rms_position_error_measured_m
        The same for the measured pose (what the controller saw).
    rms_r_error_m, rms_phi_error_rad, rms_heading_error_rad, max_heading_error_rad
        Components of ``z − z_d`` (angles wrapped to (−π, π]).
    max_abs_voltage_v, rms_voltage_v, voltage_saturated_fraction
    alpha_hat_final, beta_hat_final, alpha_hat_min, alpha_hat_max
        NaN for laws without estimates.
    fault_count, stopped_early, diverged
        ``diverged``: a non-finite value, the run stopped early, a controller
        fault, or ``alpha_hat`` outside ``(ALPHA_HAT_FLOOR, ALPHA_HAT_CEILING)``.
    rms_path_error_m, max_path_error_m
        Distance to the curve itself (not to the moving point), when the run
        has a curve.
    mean_speed_scale, min_speed_scale, path_parameter_advance_rad
        Path following's time scaling (mean speed scale = progress relative
        to the nominal rate for constant φ̇_d).
    wall_time_s, real_time_factor
    """
    t = np.asarray(run.t, dtype=float)
    n = len(t)
    m = {"settle_time_s": float(run.settle_time_s), "n_steps": int(n)}
    m["duration_s"] = float(t[-1] - t[0] + 1.0 / run.rate_hz) if n and run.rate_hz > 0 \
        else (float(t[-1] - t[0]) if n else 0.0)
    win = t >= run.settle_time_s
    zd = run.z_d
    xy_d = np.column_stack((zd[:, 0] * np.cos(zd[:, 1]), zd[:, 0] * np.sin(zd[:, 1])))
    pos_err = np.hypot(run.xy[:, 0] - xy_d[:, 0], run.xy[:, 1] - xy_d[:, 1])
    xy_m = np.column_stack((run.z_meas[:, 0] * np.cos(run.z_meas[:, 1]),
                            run.z_meas[:, 0] * np.sin(run.z_meas[:, 1])))
    pos_err_m = np.hypot(xy_m[:, 0] - xy_d[:, 0], xy_m[:, 1] - xy_d[:, 1])
    m["rms_position_error_m"] = _rms(pos_err[win])
    m["max_position_error_m"] = _max(pos_err[win])
    m["final_position_error_m"] = float(pos_err[-1]) if n else math.nan
    m["rms_position_error_measured_m"] = _rms(pos_err_m[win])
    err = run.z - zd
    err_th = np.remainder(err[:, 2] + math.pi, 2 * math.pi) - math.pi
    m["rms_r_error_m"] = _rms(err[win, 0])
    m["rms_phi_error_rad"] = _rms(err[win, 1])
    m["rms_heading_error_rad"] = _rms(err_th[win])
    m["max_heading_error_rad"] = _max(np.abs(err_th[win]))
    m["max_abs_voltage_v"] = _max(np.abs(run.voltage)) if n else math.nan
    m["rms_voltage_v"] = _rms(run.voltage[win])
    sat = (np.asarray(run.flags, dtype=np.int64) & int(LimitFlags.VOLTAGE_SATURATED)) != 0
    m["voltage_saturated_fraction"] = float(np.mean(sat)) if n else 0.0
    a_hat = run.estimates.get("alpha_hat")
    b_hat = run.estimates.get("beta_hat")
    m["alpha_hat_final"] = float(a_hat[-1]) if a_hat is not None and n else math.nan
    m["beta_hat_final"] = float(b_hat[-1]) if b_hat is not None and n else math.nan
    m["alpha_hat_min"] = float(np.nanmin(a_hat)) if a_hat is not None and n else math.nan
    m["alpha_hat_max"] = float(np.nanmax(a_hat)) if a_hat is not None and n else math.nan
    m["fault_count"] = int(max(run.fault_count, int(np.sum(run.faults))))
    m["stopped_early"] = bool(run.stopped_early)
    alpha_bad = a_hat is not None and n and not (
        ALPHA_HAT_FLOOR < m["alpha_hat_min"] and m["alpha_hat_max"] < ALPHA_HAT_CEILING
    )
    m["diverged"] = bool(not _finite_series(run) or run.stopped_early
                         or m["fault_count"] > 0 or alpha_bad)  # fmt: skip
    if run.curve is not None and n:
        guess = run.z[:, 1]
        dist = distance_to_curve(run.curve, run.xy, guess)
        pp = np.asarray(run.path_parameter, dtype=float)
        if np.all(np.isfinite(pp)):
            dist = np.minimum(dist, distance_to_curve(run.curve, run.xy, pp))
        m["rms_path_error_m"] = _rms(dist[win])
        m["max_path_error_m"] = _max(dist[win])
    else:
        m["rms_path_error_m"] = m["max_path_error_m"] = math.nan
    s = np.asarray(run.speed_scale, dtype=float)
    m["mean_speed_scale"] = float(np.mean(s)) if n else math.nan
    m["min_speed_scale"] = float(np.min(s)) if n else math.nan
    pp = np.asarray(run.path_parameter, dtype=float)
    m["path_parameter_advance_rad"] = float(pp[-1] - pp[0]) if n and np.isfinite(pp[0]) \
        else math.nan
    m["wall_time_s"] = float(run.wall_time_s)
    m["real_time_factor"] = m["duration_s"] / run.wall_time_s \
        if run.wall_time_s and math.isfinite(run.wall_time_s) else math.nan
    return m


def write_metrics(run, path):
    """Write ``run.metrics`` (plus the run's names) as JSON; NaN becomes null."""
    doc = {"scenario": run.name, "controller": run.controller, "preset": run.preset,
           "kind": run.kind.name.lower(), **run.metrics}
    doc = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
           for k, v in doc.items()}
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(doc, fh, indent=2, sort_keys=False)
        fh.write("\n")
    return path


def write_csv(run, path):
    """Write the time series as CSV, one row per period, with a header of names and units."""
    cols = [("t_s", run.t)]

    def add3(prefix, arr, names=("r", "phi", "theta")):
        for i, nm in enumerate(names):
            cols.append((f"{prefix}_{nm}", arr[:, i]))

    add3("z", run.z)
    add3("z_meas", run.z_meas)
    add3("z_d", run.z_d)
    add3("z_d_dot", run.z_d_dot)
    cols += [("x_m", run.xy[:, 0]), ("y_m", run.xy[:, 1])]
    wheels = ("1", "2", "3")
    add3("voltage_v", run.voltage, wheels)
    add3("voltage_cmd_v", run.voltage_cmd, wheels)
    add3("omega", run.omega, wheels)
    add3("omega_meas", run.omega_meas, wheels)
    add3("omega_star", run.omega_star, wheels)
    add3("eta", run.eta, wheels)
    add3("pose_error", run.pose_error)
    for name, arr in run.estimates.items():
        cols.append((name, arr))
    cols += [("alpha_true", run.alpha_true), ("beta_true", run.beta_true),
             ("flags", run.flags), ("fault", run.faults.astype(int)),
             ("speed_scale", run.speed_scale), ("path_parameter", run.path_parameter)]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([c[0] for c in cols])
        data = np.column_stack([np.asarray(c[1], dtype=float) for c in cols])
        for row in data:
            w.writerow([f"{v:.9g}" for v in row])
    return path


def _curve_xy(curve, phi_lo, phi_hi, n=800):
    phi = np.linspace(phi_lo, phi_hi, n)
    f, _, _ = _curve_arrays(curve, phi)
    return f * np.cos(phi), f * np.sin(phi)


def write_figures(run, outdir, fmt="png"):
    """Draw the paper's figures for a run into ``outdir``.

    Files: ``xy.<fmt>`` (path vs reference), ``errors.<fmt>`` (r, φ, θ errors
    over time), ``voltages.<fmt>``, ``estimates.<fmt>`` (α̂, β̂ with the true
    values) and, for path following, ``speed_scale.<fmt>``.

    Returns
    -------
    list of pathlib.Path
    """
    import pathlib

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = pathlib.Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    title = f"{run.name} — {run.controller} ({run.preset})"
    paths = []

    def save(fig, name):
        p = out / f"{name}.{fmt}"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)

    fig, ax = plt.subplots(figsize=(6, 6))
    zd = run.z_d
    ok = np.all(np.isfinite(zd), axis=1)
    if run.curve is not None and np.any(ok):
        cx, cy = _curve_xy(run.curve, np.min(zd[ok, 1]), np.max(zd[ok, 1]))
        ax.plot(cx, cy, color="0.75", lw=3, label="reference curve")
    ax.plot(zd[:, 0] * np.cos(zd[:, 1]), zd[:, 0] * np.sin(zd[:, 1]), "k--", lw=1,
            label="reference point")
    ax.plot(run.xy[:, 0], run.xy[:, 1], "C0", lw=1.2, label="robot (true)")
    zm = run.z_meas
    if not np.allclose(zm, run.z, equal_nan=True):
        ax.plot(zm[:, 0] * np.cos(zm[:, 1]), zm[:, 0] * np.sin(zm[:, 1]), "C1:", lw=1,
                label="robot (measured)")
    if len(run.t):
        ax.plot(run.xy[0, 0], run.xy[0, 1], "C0o", ms=5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    save(fig, "xy")

    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
    err = run.z - run.z_d
    err[:, 2] = np.remainder(err[:, 2] + math.pi, 2 * math.pi) - math.pi
    for ax, i, lab in zip(axes, range(3), ("r − r_d [m]", "φ − φ_d [rad]", "θ − θ_d [rad]")):
        ax.plot(run.t, err[:, i], lw=1)
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
        ax.axvline(run.settle_time_s, color="0.6", ls=":", lw=1)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    save(fig, "errors")

    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(3):
        ax.plot(run.t, run.voltage[:, i], lw=1, label=f"U{i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("applied voltage [V]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    save(fig, "voltages")

    fig, axes = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    for ax, name, true, lab in ((axes[0], "alpha_hat", run.alpha_true, "α"),
                                (axes[1], "beta_hat", run.beta_true, "β")):
        if name in run.estimates:
            ax.plot(run.t, run.estimates[name], lw=1.2, label=f"{lab} estimate")
        if np.any(np.isfinite(true)):
            ax.plot(run.t, true, "k--", lw=1, label=f"true {lab}")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    save(fig, "estimates")

    if run.kind is ReferenceKind.PATH_FOLLOWING:
        fig, ax = plt.subplots(figsize=(8, 3))
        ax.plot(run.t, run.speed_scale, lw=1)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("speed scale")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        save(fig, "speed_scale")
    return paths
