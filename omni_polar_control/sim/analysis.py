"""Runs as arrays and their metrics: shared by the simulator and the bag report.

`SimResult` holds one row per control period. The simulator builds one from
its logged rows; a bag report builds one from recorded arrays with
`SimResult.from_arrays` and gets the same `metrics`. Writing a run's files
(JSON, CSV, figures) is `omni_polar_control.sim.run_files`; the path-error
geometry is `omni_polar_control.sim.curve_distance`.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.types import LimitFlags, ReferenceKind
from omni_polar_control.sim.curve_distance import distance_to_curve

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
        The same for the measured pose (what the controller saw: dead
        reckoning of the wheel angles, the simulator's or the odometry node's).
    odometry_drift_final_m, odometry_drift_rms_m, odometry_heading_drift_final_rad
        Measured minus true pose: the position gap at the end and its RMS over
        the whole run [m], the heading gap at the end [rad] (slip the encoders
        cannot see; 0 where the true pose is the measured one).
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
    drift = np.hypot(xy_m[:, 0] - run.xy[:, 0], xy_m[:, 1] - run.xy[:, 1])
    m["odometry_drift_final_m"] = float(drift[-1]) if n else math.nan
    m["odometry_drift_rms_m"] = _rms(drift)
    m["odometry_heading_drift_final_rad"] = float(run.z_meas[-1, 2] - run.z[-1, 2]) if n \
        else math.nan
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
