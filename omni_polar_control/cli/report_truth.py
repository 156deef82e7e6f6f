"""bag_report's true path: the sim's ``sim/true_pose``, or the motion capture's ``mocap/pose``.

On the sim backend the plant's truth is recorded (``sim/true_pose``, in
``odom``, each wheel state's own stamp). On the robot there is none; a
motion-capture system's ``mocap/pose`` (the marker set in its ``world``)
is then the true path: each capture made planar, moved from the marker to
``base_link`` by the marker offset, and into ``odom`` by the alignment
``world -> odom``, given or taken as the fusion takes it
(`omni_polar_control.core.fusion.mocap.WorldAlignment`: the first samples
at rest, each paired with the odometry at its stamp). At a wheel state's
stamp the truth is the straight-line fit in time to the captures within
40 ms around it (centred: no lag; the capture's noise divided by about 3 at
120 Hz); without captures on both sides (a dropout) there is none, and the
row is left out.

`truth_lookup` picks the source (``auto``: sim where recorded, else mocap
where recorded, else the odometry's own pose) and returns a function
``stamp -> (x, y, theta)`` in ``odom`` (or None); `mocap_figure` draws the
capture's path over the reference and the odometry, the error from each,
and the fusion's innovations (``fused/innovation``) when recorded.
"""

import bisect
import math

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.fusion import se2
from omni_polar_control.core.fusion.mocap import WorldAlignment, base_from_marker

TRUTH_SOURCES = ("auto", "sim", "mocap")
#: what `truth_lookup` says it used: the topic, or the odometry's own pose.
SIM, MOCAP, ODOMETRY = "sim/true_pose", "mocap/pose", "odometry"


def _yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def _planar(pose):
    return (pose.position.x, pose.position.y, _yaw(pose.orientation))


class _Series:
    """Stamped planar poses, interpolated at a stamp (None outside or across a gap)."""

    def __init__(self, stamps, poses, max_gap_s):
        self.t, self.p, self.max_gap_s = list(stamps), list(poses), max_gap_s

    def at(self, t):
        i = bisect.bisect_left(self.t, t)
        if i < len(self.t) and self.t[i] == t:
            return self.p[i]
        if i == 0 or i == len(self.t):
            return None
        ta, tb = self.t[i - 1], self.t[i]
        if tb - ta > self.max_gap_s:
            return None
        return se2.interpolate(self.p[i - 1], self.p[i], (t - ta) / (tb - ta))


class _Smoothed:
    """Captures fitted by a straight line in time over ``t ± half_window_s``, at ``t``.

    Offline, so the window is centred: no lag, and the capture's noise is
    divided by about the root of the samples in it. None where the window
    has fewer than 3 captures or none on one side of ``t`` (a dropout, the ends).
    """

    def __init__(self, stamps, poses, half_window_s):
        self.t = np.asarray(stamps, dtype=float)
        p = np.asarray(poses, dtype=float).reshape(-1, 3)
        self.p = np.column_stack([p[:, :2], np.unwrap(p[:, 2])]) if len(p) else p
        self.w = half_window_s

    def at(self, t):
        lo, hi = np.searchsorted(self.t, [t - self.w, t + self.w], side="left")
        tau = self.t[lo:hi] - t
        if len(tau) < 3 or tau[0] > 0.0 or tau[-1] < 0.0:
            return None
        a = np.column_stack([np.ones_like(tau), tau])
        coef = np.linalg.lstsq(a, self.p[lo:hi], rcond=None)[0]
        return (float(coef[0, 0]), float(coef[0, 1]), se2.wrap(float(coef[0, 2])))


def mocap_in_odom(data, marker_offset=(0.0, 0.0, 0.0), world_from_odom=None,
                  alignment_samples=50, alignment_tolerance_m=0.005, half_window_s=0.04):
    """Return ``(series, alignment)``: the captured base poses in ``odom`` and ``world -> odom``.

    Parameters
    ----------
    data : dict
        `report.read_bag`'s (``mocap/pose`` and ``odom`` used).
    marker_offset : tuple of 3 float
        The marker set's pose in ``base_link`` [m, m, rad].
    world_from_odom : tuple of 3 float or None
        The alignment if known [m, m, rad]; None: from the first samples at rest.
    alignment_samples : int
        Samples averaged for the alignment (>= 1).
    alignment_tolerance_m : float
        Largest departure of one of them from their mean [m] (> 0).
    half_window_s : float
        The truth at a stamp is the straight-line fit to the captures within
        this [s] of it (`_Smoothed`); without captures on both sides, none.

    Raises
    ------
    ParameterError
        No capture, or no alignment found (the robot never stood still).
    """
    caps = [(t, base_from_marker(_planar(m.pose), marker_offset)) for t, m in data[MOCAP]]
    if not caps:
        raise ParameterError("truth", "mocap", "the bag holds no mocap/pose")
    align = WorldAlignment(count=alignment_samples, tolerance_m=alignment_tolerance_m,
                           given=world_from_odom)
    if not align.done:
        odom = _Series([t for t, _ in data["odom"]],
                       [_planar(m.pose.pose) for _, m in data["odom"]], math.inf)
        for t, base in caps:
            o = odom.at(t)
            if o is not None and align.add(base, o):
                break
    if not align.done:
        raise ParameterError("truth", "mocap", f"no {alignment_samples} captures at rest "
                             "agree: no world -> odom alignment (give --world-from-odom)")
    inv = se2.inverse(align.transform)
    poses = [se2.compose(inv, base) for _, base in caps]
    return _Smoothed([t for t, _ in caps], poses, half_window_s), align.transform


def truth_lookup(data, source="auto", **mocap_options):
    """Return ``(name, lookup, alignment)`` of the true path (module doc).

    ``name`` is `SIM`, `MOCAP` or `ODOMETRY`; ``lookup(stamp)`` gives ``(x, y,
    theta)`` in ``odom`` or None (ODOMETRY: always None, the caller takes its
    measured pose); ``alignment`` the ``world -> odom`` used (MOCAP) or None.
    Raises `ParameterError` for a source the bag does not hold.
    """
    if source not in TRUTH_SOURCES:
        raise ParameterError("truth", source, f"must be one of {', '.join(TRUTH_SOURCES)}")
    if source == "sim" or (source == "auto" and data.get(SIM)):
        if not data.get(SIM):
            raise ParameterError("truth", source, "the bag holds no sim/true_pose")
        stamps = [t for t, _ in data[SIM]]
        poses = [_planar(m.pose.pose) for _, m in data[SIM]]

        def latest(t):  # the pose's own cycle's (same stamp), or the one before
            i = bisect.bisect_right(stamps, t) - 1
            return poses[i] if i >= 0 else None
        return SIM, latest, None
    if source == "mocap" or data.get(MOCAP):
        series, align = mocap_in_odom(data, **mocap_options)
        return MOCAP, series.at, align
    return ODOMETRY, lambda t: None, None


def mocap_figure(run, data, source, path, t0):
    """Draw the true path over the reference and the odometry, their errors, the innovations.

    Parameters
    ----------
    run : SimResult
        bag_report's (``z`` the true pose, ``z_meas`` the measured one, ``z_d``).
    data : dict
        `report.read_bag`'s (``fused/innovation`` drawn where recorded).
    source : str
        The truth's name (`SIM` or `MOCAP`), for the labels.
    path : path
        The PNG to write.
    t0 : float
        The stamp of ``run.t = 0`` [s].
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def xy(z):
        return z[:, 0] * np.cos(z[:, 1]), z[:, 0] * np.sin(z[:, 1])

    fig = plt.figure(figsize=(11, 8))
    ax = fig.add_subplot(2, 2, (1, 3))
    ax.plot(*xy(run.z_d), "k--", lw=1, label="reference")
    ax.plot(*xy(run.z_meas), "C1", lw=1, label="odometry (measured)")
    ax.plot(*xy(run.z), "C0", lw=1.2, label=f"true ({source})")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x in odom [m]")
    ax.set_ylabel("y in odom [m]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{run.name}: true path from {source}")
    ax = fig.add_subplot(2, 2, 2)
    tx, ty = xy(run.z)
    dx, dy = xy(run.z_d)
    mx, my = xy(run.z_meas)
    e_true, e_odo = 1e3 * np.hypot(tx - dx, ty - dy), 1e3 * np.hypot(mx - tx, my - ty)
    ax.plot(run.t, e_true, lw=1, label="true - reference")
    ax.plot(run.t, e_odo, lw=1, label="odometry - true")
    ax.axvline(run.settle_time_s, color="0.6", ls=":", lw=1)
    settled = run.t >= run.settle_time_s
    top = np.nanmax(np.concatenate([e_true[settled], e_odo[settled]])) if settled.any() else 0
    if np.isfinite(top) and top > 0:  # the settled part readable (the start ramp off scale)
        ax.set_ylim(0.0, 1.3 * top)
    ax.set_ylabel("position error [mm]")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    ax = fig.add_subplot(2, 2, 4)
    inn = data.get("fused/innovation") or []
    if inn:
        t = np.array([s for s, _ in inn]) - t0
        v = np.array([(m.vector.x, m.vector.y, m.vector.z) for _, m in inn])
        ax.plot(t, 1e3 * v[:, 2], "0.7", lw=0.6, label="heading [mrad]")
        ax.plot(t, 1e3 * v[:, 0], lw=0.6, label="x [mm]")
        ax.plot(t, 1e3 * v[:, 1], lw=0.6, label="y [mm]")
        ax.legend(loc="best", fontsize=8)
    else:
        ax.text(0.5, 0.5, "no fused/innovation recorded", ha="center", va="center",
                transform=ax.transAxes)
    ax.set_ylabel("fusion innovation")
    ax.set_xlabel("t [s]")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
