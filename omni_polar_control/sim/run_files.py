"""A run's files: metrics as JSON, the time series as CSV, the paper's figures.

Shared by the simulator and the bag report (both hand over a
`omni_polar_control.sim.analysis.SimResult`). matplotlib is imported inside
the figure functions only (Agg), so nothing on the control path ever imports it.
"""

import csv
import json
import math

import numpy as np

from omni_polar_control.core.types import ReferenceKind
from omni_polar_control.sim.curve_distance import curve_arrays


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
    f, _, _ = curve_arrays(curve, phi)
    return f * np.cos(phi), f * np.sin(phi)


#: estimate name -> (label, unit) for the figures; the laws' ``estimates()`` names.
ESTIMATE_LABELS = {
    "alpha_hat": ("α̂", "rad/(s²·V)"), "beta_hat": ("β̂", "1/s"), "f_hat": ("f̂", "rad/s²"),
    "mass_hat": ("mass", "kg"), "yaw_inertia_hat": ("yaw inertia", "kg·m²"),
    "viscous_hat": ("viscous friction", "N·m·s/rad"), "coulomb_hat": ("Coulomb friction", "N·m"),
    "excite_time_s": ("excitation time", "s"), "excite_distance_m": ("excitation distance", "m"),
    "excite_gate": ("excitation gate", "1"),
}
_SUFFIX_UNITS = {"_s": "s", "_m": "m", "_rad": "rad", "_v": "V"}


def estimate_label(name):
    """Return ``"label [unit]"`` for an estimate's name (`ESTIMATE_LABELS`, else its suffix)."""
    if name in ESTIMATE_LABELS:
        label, unit = ESTIMATE_LABELS[name]
    else:
        unit = next((u for sfx, u in _SUFFIX_UNITS.items() if name.endswith(sfx)), "1")
        label = name
    return f"{label} [{unit}]"


def write_figures(run, outdir, fmt="png"):
    """Draw the paper's figures for a run into ``outdir`` (`figures`; one file each).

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
    paths = []
    for name, fig in figures(run):
        p = out / f"{name}.{fmt}"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def figures(run):
    """Yield ``(name, matplotlib figure)`` for each of a run's figures.

    ``xy`` (path vs reference), ``errors`` (r, φ, θ errors over time),
    ``voltages``, ``estimates`` (one panel per estimate of the law that ran,
    named with its unit, beside the true α, β where known; none for a law
    without estimates) and, for path following, ``speed_scale``. The caller
    closes them.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    title = f"{run.name} — {run.controller} ({run.preset})"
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
    yield "xy", fig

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
    yield "errors", fig

    fig, ax = plt.subplots(figsize=(8, 4))
    for i in range(3):
        ax.plot(run.t, run.voltage[:, i], lw=1, label=f"U{i + 1}")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("applied voltage [V]")
    ax.set_title(title)
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    yield "voltages", fig

    fig = _estimates_figure(run, title, plt)
    if fig is not None:
        yield "estimates", fig

    if run.kind is ReferenceKind.PATH_FOLLOWING:
        fig, ax = plt.subplots(figsize=(8, 3))
        ax.plot(run.t, run.speed_scale, lw=1)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("speed scale")
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
        yield "speed_scale", fig


def _estimates_figure(run, title, plt):
    """One panel per estimate with a finite value (None without any), true α, β beside."""
    shown = {k: np.asarray(v, dtype=float) for k, v in run.estimates.items()
             if np.any(np.isfinite(np.asarray(v, dtype=float)))}
    if not shown:
        return None
    truth = {"alpha_hat": run.alpha_true, "beta_hat": run.beta_true}
    fig, axes = plt.subplots(len(shown), 1, figsize=(8, 1.2 + 1.6 * len(shown)), sharex=True,
                             squeeze=False)
    for ax, (name, values) in zip(axes[:, 0], shown.items()):
        label = estimate_label(name)
        ax.plot(run.t, values, lw=1.2, label=f"{name} (estimate)")
        true = np.asarray(truth.get(name, ()), dtype=float)
        if true.size and np.any(np.isfinite(true)):
            ax.plot(run.t, true, "k--", lw=1, label="true value")
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[0, 0].set_title(f"{title}: the law's estimates")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def latency_figures(latency_s):
    """Return the figures of a run's read→write latencies [s] (``WheelState.answer_latency``).

    Keys ``latency_samples``, ``latency_p50_ms``, ``latency_p99_ms``,
    ``latency_max_ms`` (NaN without samples); the quantiles are nearest-rank.
    """
    lat = np.sort(np.asarray(latency_s, dtype=float))
    lat = lat[np.isfinite(lat)]
    if not lat.size:
        return {"latency_samples": 0, "latency_p50_ms": math.nan, "latency_p99_ms": math.nan,
                "latency_max_ms": math.nan}

    def q(f):
        return float(lat[min(lat.size - 1, round(f * (lat.size - 1)))] * 1e3)

    return {"latency_samples": int(lat.size), "latency_p50_ms": q(0.5),
            "latency_p99_ms": q(0.99), "latency_max_ms": float(lat[-1] * 1e3)}


def write_latency_histogram(latency_s, path, title=""):
    """Draw the histogram of read→write latencies [s] (counter read → DAC write) to ``path``.

    Marks the median and the 99th percentile; returns ``path``, or None
    without a finite latency.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = latency_histogram_figure(latency_s, title)
    if fig is None:
        return None
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def latency_histogram_figure(latency_s, title=""):
    """Return the figure of `write_latency_histogram` (None without a finite latency)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lat = np.asarray(latency_s, dtype=float)
    lat = lat[np.isfinite(lat)] * 1e3
    if not lat.size:
        return None
    figs = latency_figures(lat * 1e-3)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.hist(lat, bins=min(80, max(10, lat.size // 20)), color="C0")
    for key, style, name in (("latency_p50_ms", "k--", "p50"), ("latency_p99_ms", "r:", "p99")):
        ax.axvline(figs[key], color=style[0], ls=style[1:], lw=1.2,
                   label=f"{name} {figs[key]:.2f} ms")
    ax.set_xlabel("counter read → DAC write of its answer [ms]")
    ax.set_ylabel("samples")
    ax.set_title(title or f"read→write latency, {lat.size} samples")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    return fig
