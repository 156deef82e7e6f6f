"""Draw the README's figure from a finished ``make demo``: docs/img/demo_path.png.

Run from the repository root after ``make demo``: ``python tools/demo_figure.py``
(``make figure``). Reads ``out/demo/graph/timeseries.csv`` and ``metrics.json``
(what ``bag_report`` wrote from the recorded bag) and draws, small enough to
commit (low dpi, under 150 kB):

- left: the robot's true path (the sim backend's ``sim/true_pose``) over the
  reference point's path, in the ``odom`` frame [m];
- right: the position error |p - p_d| over time [mm], true and measured
  (dead-reckoned) pose, log scale, with the settle time and the RMS after it
  as ``metrics.json`` gives them.
"""

import argparse
import json
import pathlib
import sys

import numpy as np


def load(run_dir):
    """Read a report directory.

    Parameters
    ----------
    run_dir : str or pathlib.Path
        Folder with ``timeseries.csv`` and ``metrics.json`` (a ``bag_report``
        or ``sim --out`` folder).

    Returns
    -------
    data : numpy.ndarray
        Structured array, one field per CSV column (``t_s``, ``x_m``, ...).
    metrics : dict
        The run's metrics.
    """
    run_dir = pathlib.Path(run_dir)
    data = np.genfromtxt(run_dir / "timeseries.csv", delimiter=",", names=True)
    metrics = json.loads((run_dir / "metrics.json").read_text(encoding="utf-8"))
    return data, metrics


def position_errors(data):
    """Return the true and measured position errors [m], shape (n,) each."""
    xd = data["z_d_r"] * np.cos(data["z_d_phi"])
    yd = data["z_d_r"] * np.sin(data["z_d_phi"])
    true = np.hypot(data["x_m"] - xd, data["y_m"] - yd)
    xm = data["z_meas_r"] * np.cos(data["z_meas_phi"])
    ym = data["z_meas_r"] * np.sin(data["z_meas_phi"])
    return true, np.hypot(xm - xd, ym - yd)


def draw(data, metrics, out, dpi=90):
    """Draw the two panels into ``out`` (PNG) and return its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = data["t_s"]
    err, err_meas = position_errors(data)
    settle = metrics.get("settle_time_s", 0.0)
    fig, (ax_xy, ax_e) = plt.subplots(1, 2, figsize=(9.0, 4.0),
                                      gridspec_kw={"width_ratios": (1, 1.4)})
    ax_xy.plot(data["z_d_r"] * np.cos(data["z_d_phi"]), data["z_d_r"] * np.sin(data["z_d_phi"]),
               color="0.7", lw=3, label="reference")
    ax_xy.plot(data["x_m"], data["y_m"], "C0", lw=1, label="robot (true)")
    ax_xy.plot(data["x_m"][0], data["y_m"][0], "C0o", ms=4)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x [m]")
    ax_xy.set_ylabel("y [m]")
    ax_xy.legend(loc="center", bbox_to_anchor=(0.5, 0.3), fontsize=8)
    ax_xy.grid(True, alpha=0.3)

    floor = 1e-6  # log axis: a zero error would vanish
    ax_e.semilogy(t, np.maximum(err, floor) * 1e3, "C0", lw=0.8, label="true pose")
    ax_e.semilogy(t, np.maximum(err_meas, floor) * 1e3, "C1", lw=0.8, alpha=0.7,
                  label="measured (dead reckoning)")
    ax_e.axvline(settle, color="0.5", ls=":", lw=1)
    rms = metrics.get("rms_position_error_m")
    rms_meas = metrics.get("rms_position_error_measured_m")
    if rms is not None and rms_meas is not None:
        ax_e.set_title(f"RMS after {settle:g} s: {rms * 1e3:.3f} mm true, "
                       f"{rms_meas * 1e3:.3f} mm measured", fontsize=9)
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("position error [mm]")
    ax_e.legend(loc="upper right", fontsize=8)
    ax_e.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"make demo: {metrics.get('scenario', '?')}, node graph on the sim backend, "
                 f"{metrics.get('controller', '?')} ({metrics.get('preset', '?')})",
                 fontsize=10)
    fig.tight_layout()
    out = pathlib.Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


def main(argv=None):
    """Draw the figure; exit 1 when there is no demo run to draw from."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", default="out/demo/graph", help="bag_report folder")
    ap.add_argument("--out", default="docs/img/demo_path.png")
    ap.add_argument("--dpi", type=int, default=90)
    args = ap.parse_args(argv)
    if not (pathlib.Path(args.run) / "timeseries.csv").exists():
        print(f"demo_figure: no {args.run}/timeseries.csv; run `make demo` first",
              file=sys.stderr)
        return 1
    data, metrics = load(args.run)
    out = draw(data, metrics, args.out, dpi=args.dpi)
    print(f"wrote {out} ({out.stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
