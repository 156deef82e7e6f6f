"""bag_report: a recorded bag → the offline simulator's metrics, CSV and figures.

Works on bags from the robot's ``ros2 bag record`` and from ``bringup
--record`` alike (rosbag2 layout, MCAP or sqlite3), read with ``rosbags``;
a namespaced graph's (``bringup --namespace NAME``: ``/NAME/...``) under the
namespace its ``controller_state`` topic is in, unless ``--namespace`` says.
One row per ``controller_state`` message while the law ran; at each row the
latest ``polar_pose`` (measured), ``wheel_states`` (applied voltage, wheel
speeds) and ``reference`` before it, and, on the sim backend, the
``sim/true_pose`` of the pose's hardware cycle (same stamp). The "true" pose
is ``sim/true_pose`` where recorded, else the motion capture's ``mocap/pose``
moved into ``odom`` (`omni_polar_control.cli.report_truth`; ``--truth``
chooses, ``truth_source`` in metrics.json says which was used, and
``mocap.png`` draws it), else the odometry's; the metrics hold
the error of both poses and the odometry's drift from the true one
(``odometry_drift_*``: slip that the encoders cannot see). The reference is
taken at the pose's stamp, extrapolated from its own with its derivatives
(as the controller does), so the two nodes' phases add no error of their own.
Then `omni_polar_control.sim.analysis` computes the same metrics and draws the
same figures as for a simulation, so real runs and simulations compare.

The hardware's sample clock comes with it (`sample_clock`): each wheel
state's ``answer_latency`` (counter read → DAC write of the command that
answered it) as ``latency.png``, a histogram, and in ``metrics.json`` its
p50 / p99 / max with the missed samples, stale commands and overruns; the
p50 is the delay to give the offline simulator (``sim --delay-s``).
"""

import argparse
import bisect
import math
import pathlib
import sys

import numpy as np

from omni_polar_control.core.kinematics import cartesian_to_polar, unwrap_near
from omni_polar_control.core.reference.references import carry
from omni_polar_control.core.types import ReferenceKind
from omni_polar_control.sim.analysis import SimResult
from omni_polar_control.sim.run_files import (
    latency_figures,
    write_csv,
    write_figures,
    write_latency_histogram,
    write_metrics,
)
from omni_polar_hw.safety import Fault


def read_bag(path, namespace=""):
    """Return ``{topic_suffix: [(t_stamp, msg), ...]}`` for the topics bringup records."""
    from rosbags.rosbag2 import Reader

    from omni_polar_control.cli.recorder import TOPICS, typestore_with_project_types

    store = typestore_with_project_types()
    wanted = {}
    ns = f"/{namespace.strip('/')}" if namespace.strip("/") else ""  # "r1", "/r1/": "/r1"
    for topic in TOPICS:
        full = topic if topic.startswith("/") else f"{ns}/{topic}"
        wanted[full] = topic
    out = {t: [] for t in TOPICS}
    with Reader(pathlib.Path(path)) as reader:
        conns = [c for c in reader.connections if c.topic in wanted]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = store.deserialize_cdr(raw, conn.msgtype)
            header = getattr(msg, "header", None)  # none: the bag's receive time (estop_state)
            t = t_ns * 1e-9 if header is None else header.stamp.sec + header.stamp.nanosec * 1e-9
            out[wanted[conn.topic]].append((t, msg))
    for series in out.values():
        series.sort(key=lambda item: item[0])
    return out


def detect_namespace(path):
    """Return the namespace the bag's graph ran in ("" for none), from its topics.

    ``bringup --namespace NAME`` records ``/NAME/controller_state`` and the
    rest under ``/NAME``. Raises ``ValueError`` when the bag holds several
    graphs (``--namespace`` must then say which) or none.
    """
    from rosbags.rosbag2 import Reader

    with Reader(pathlib.Path(path)) as reader:
        topics = {c.topic for c in reader.connections}
    tail = "/controller_state"
    found = sorted(t[:-len(tail)].strip("/") for t in topics if t.endswith(tail))
    if len(found) != 1:
        raise ValueError(f"bag {path}: {len(found)} controller_state topics "
                         f"({', '.join('/' + n if n else '/' for n in found) or 'none'}): "
                         "give --namespace")
    return found[0]


def _latest(series, times, t):
    """Return the last ``(stamp, msg)`` stamped at or before ``t``, or ``(None, None)``."""
    i = bisect.bisect_right(times, t) - 1
    return series[i] if i >= 0 else (None, None)


def reference_at(msg, t_msg, t):
    """Return ``(z_d, z_d')`` of a reference message carried from ``t_msg`` to ``t`` [s]."""
    return carry(msg.z_d, msg.z_d_dot, msg.z_d_ddot, t - t_msg)


def curve_of(name):
    """Return the curve a reference name stands for (a scenario or ``r = ...``), or None."""
    from omni_polar_control.core.reference.curves import curve_from_text
    from omni_polar_control.sim.scenarios import SCENARIOS

    if name in SCENARIOS:
        return SCENARIOS[name].curve
    if name.startswith("r ="):
        try:
            return curve_from_text(name)
        except ValueError:
            return None
    return None


def sample_clock(data):
    """Return the sample-clock figures of a bag's ``wheel_states`` (see module doc).

    Returns
    -------
    dict
        ``latency_s`` (numpy array of the finite ``answer_latency`` values [s]),
        ``latency_trace_s`` and ``interval_trace_s`` (tuples, for
        ``SimOptions``: from the first reading answered on, each reading's
        answer latency [s], NaN where none was written, and [s] from it to the
        next reading, by the stamps),
        the keys of `latency_figures`, and ``missed_samples``,
        ``stale_commands``, ``overrun_cycles`` and ``cycles`` over the bag.
    """
    msgs = [m for _, m in data["wheel_states"]]
    lat = np.array([m.answer_latency for m in msgs], dtype=float)
    lat = lat[np.isfinite(lat)]
    first, last = (msgs[0], msgs[-1]) if msgs else (None, None)
    out = {"latency_s": lat, **latency_figures(lat), **_timing_traces(msgs)}
    out["missed_samples"] = int(last.missed_samples - first.missed_samples) if msgs else 0
    out["stale_commands"] = int(last.stale_commands - first.stale_commands) if msgs else 0
    out["overrun_cycles"] = sum(1 for m in msgs if m.faults & Fault.OVERRUN)
    out["cycles"] = len(msgs)
    return out


def _timing_traces(msgs):
    """Per reading from the first answered on: answer latencies and intervals [s]."""
    answers = {int(m.answered_cycle): float(m.answer_latency) for m in msgs
               if m.answered_cycle and math.isfinite(m.answer_latency)}
    stamps = {int(m.cycle): m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs}
    if not answers:
        return {"latency_trace_s": (), "interval_trace_s": ()}
    first = min(answers)
    cycles = sorted(c for c in stamps if c >= first)
    intervals = []
    for a, b in zip(cycles, cycles[1:]):  # a reading missing from the bag: split its gap
        intervals += [(stamps[b] - stamps[a]) / (b - a)] * (b - a)
    lat = tuple(answers.get(c, math.nan) for c in range(first, cycles[-1] + 1)) \
        if cycles else ()
    return {"latency_trace_s": lat, "interval_trace_s": tuple(intervals)}


def run_from_bag(path, settle_time_s=10.0, polar_origin=(0.0, 0.0), namespace="", data=None,
                 pose_topic="polar_pose", truth="auto", mocap_options=None):
    """Build a `SimResult` from a bag (see module doc); ``data``: `read_bag` done already.

    ``pose_topic`` is the measured pose: ``polar_pose`` (the odometry's) or
    ``fused/polar_pose`` (the fusion's, what the law used with ``pose_source: fused``).
    ``truth`` (auto, sim, mocap) and ``mocap_options`` (`report_truth.mocap_in_odom`'s
    keywords) choose the true pose; rows without one (a capture dropout) are left out.
    ``metrics`` gain ``truth_source``, ``t0_stamp_s`` and, from mocap, ``world_from_odom``.
    """
    from omni_polar_control.cli.report_truth import ODOMETRY, truth_lookup

    if data is None:
        data = read_bag(path, namespace)
    source, true_at, alignment = truth_lookup(data, truth, **(mocap_options or {}))
    states = [(t, m) for t, m in data["controller_state"] if m.status == 1]
    if not states:
        raise ValueError(f"bag {path}: no controller_state with the law running")
    series = {k: (v, [t for t, _ in v]) for k, v in data.items()}
    rows = {k: [] for k in ("t", "z", "z_meas", "z_d", "z_d_dot", "voltage", "voltage_cmd",
                            "omega_meas", "omega_star", "eta", "pose_error", "flags",
                            "speed_scale", "path_parameter")}
    estimates = {}
    name, kind = "", ReferenceKind.TRACKING
    phi_true = None
    for t, st in states:
        t_pose, pose = _latest(*series[pose_topic], t)
        t_ref, ref = _latest(*series["reference"], t)
        _, wheels = _latest(*series["wheel_states"], t)
        if ref is None or pose is None or wheels is None:
            continue
        true_pose = true_at(t_pose)
        z_meas = [pose.r, pose.phi, pose.theta]
        if true_pose is not None:
            r, phi_true = cartesian_to_polar(true_pose[0], true_pose[1], polar_origin,
                                             pose.phi if phi_true is None else phi_true)
            z = [r, phi_true, unwrap_near(true_pose[2], pose.theta)]
        elif source == ODOMETRY:
            z = z_meas
        else:
            continue  # no capture around this instant: no truth
        rows["t"].append(t)
        rows["z"].append(z)
        rows["z_meas"].append(z_meas)
        z_d, z_d_dot = reference_at(ref, t_ref, t_pose)
        rows["z_d"].append(z_d)
        rows["z_d_dot"].append(z_d_dot)
        rows["voltage"].append(list(wheels.applied_voltage))
        rows["omega_meas"].append(list(wheels.velocity))
        rows["voltage_cmd"].append(list(st.voltage))
        rows["omega_star"].append(list(st.omega_star))
        rows["eta"].append(list(st.eta))
        rows["pose_error"].append(list(st.pose_error))
        rows["flags"].append(int(st.flags))
        rows["speed_scale"].append(st.speed_scale)
        rows["path_parameter"].append(ref.path_parameter)
        for n, v in zip(st.estimate_names, st.estimate_values):
            estimates.setdefault(n, []).append(v)
        name, kind = ref.name, ReferenceKind(ref.kind)
    if not rows["t"]:
        raise ValueError(f"bag {path}: no row with a pose, a reference and a {source} truth")
    t0 = rows["t"][0]
    arrays = {k: np.asarray(v) for k, v in rows.items()}
    arrays["t"] = arrays["t"] - t0
    ctrl = states[-1][1]
    n = len(arrays["t"])
    estimates = {k: v for k, v in estimates.items() if len(v) == n}
    run = SimResult.from_arrays(
        arrays.pop("t"), arrays.pop("z"), arrays.pop("z_d"), arrays.pop("voltage"),
        **arrays, estimates=estimates, name=name, controller=ctrl.controller,
        preset=ctrl.preset, kind=kind, curve=curve_of(name), settle_time_s=settle_time_s,
        rate_hz=(n - 1) / (states[-1][0] - states[0][0]) if n > 1 else math.nan)
    run.metrics.update(truth_source=source, t0_stamp_s=float(t0))
    if alignment is not None:
        run.metrics["world_from_odom"] = [float(v) for v in alignment]
    return run


def main(argv=None):
    """Entry point: ``bag_report BAG --out DIR``."""
    p = argparse.ArgumentParser(prog="bag_report", description=__doc__.splitlines()[0])
    p.add_argument("bag", type=pathlib.Path, help="rosbag2 folder (metadata.yaml + data)")
    p.add_argument("--out", type=pathlib.Path, required=True, help="output folder")
    p.add_argument("--settle-time", type=float, default=10.0,
                   help="errors are measured from this time on [s] (default 10)")
    p.add_argument("--polar-origin", type=float, nargs=2, default=(0.0, 0.0),
                   metavar=("X", "Y"), help="pole of (r, phi) in odom [m] (default 0 0)")
    p.add_argument("--namespace", default=None,
                   help="namespace the graph ran in (bringup --namespace); default: the one "
                        "the bag's controller_state topic is in")
    p.add_argument("--truth", choices=("auto", "sim", "mocap"), default="auto",
                   help="true path: sim/true_pose, mocap/pose (motion capture; sim/true_pose "
                        "ignored), auto: sim where recorded, else mocap (default auto)")
    p.add_argument("--measured", choices=("odom", "fused"), default="odom",
                   help="measured pose: polar_pose (the odometry's) or fused/polar_pose "
                        "(the fusion's: what the law used with pose_source fused)")
    p.add_argument("--marker-offset", type=float, nargs=3, default=(0.0, 0.0, 0.0),
                   metavar=("X", "Y", "YAW"), help="mocap: the marker set's pose in base_link "
                   "[m, m, rad] (the fusion's fusion.marker_offset; default 0 0 0)")
    p.add_argument("--world-from-odom", type=float, nargs=3, default=None,
                   metavar=("X", "Y", "YAW"), help="mocap: odom's pose in the capture's world "
                   "[m, m, rad]; default: aligned from the first 50 captures at rest")
    args = p.parse_args(argv)
    if not (args.bag / "metadata.yaml").is_file():
        p.error(f"bag: {args.bag} is not a rosbag2 folder (no metadata.yaml)")
    if not args.settle_time >= 0:
        p.error(f"--settle-time must be >= 0 s, got {args.settle_time}")
    try:
        if args.namespace is None:
            args.namespace = detect_namespace(args.bag)
        data = read_bag(args.bag, args.namespace)
        mocap = {"marker_offset": tuple(args.marker_offset),
                 "world_from_odom": args.world_from_odom and tuple(args.world_from_odom)}
        run = run_from_bag(args.bag, args.settle_time, tuple(args.polar_origin),
                           args.namespace, data=data, truth=args.truth, mocap_options=mocap,
                           pose_topic="fused/polar_pose" if args.measured == "fused"
                           else "polar_pose")
    except ValueError as exc:
        print(f"bag_report: {exc}", file=sys.stderr)
        return 1
    clock = sample_clock(data)
    run.metrics.update({k: v for k, v in clock.items() if k != "latency_s"})
    args.out.mkdir(parents=True, exist_ok=True)
    write_metrics(run, args.out / "metrics.json")
    write_csv(run, args.out / "timeseries.csv")
    write_figures(run, args.out)
    write_latency_histogram(clock["latency_s"], args.out / "latency.png",
                            f"{run.name}: counter read → DAC write, {clock['cycles']} cycles, "
                            f"{clock['missed_samples']} missed")
    m = run.metrics
    if m["truth_source"] != "odometry":
        from omni_polar_control.cli.report_truth import mocap_figure

        mocap_figure(run, data, m["truth_source"], args.out / "mocap.png", m["t0_stamp_s"])
    truth = (f" (true pose from {m['truth_source']}; measured "
             f"{m['rms_position_error_measured_m'] * 1000:.2f} mm, "
             f"odometry drift {m['odometry_drift_final_m'] * 1000:.2f} mm at the end)"
             if m["truth_source"] != "odometry" else " (odometry's pose: no sim/true_pose, "
             "no mocap/pose)")
    print(f"bag_report: {len(run.t)} rows, rms position error "
          f"{m.get('rms_position_error_m', math.nan) * 1000:.2f} mm{truth}, max "
          f"{m.get('max_position_error_m', math.nan) * 1000:.2f} mm, read->write latency "
          f"p50 {m['latency_p50_ms']:.2f} / p99 {m['latency_p99_ms']:.2f} ms -> {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
