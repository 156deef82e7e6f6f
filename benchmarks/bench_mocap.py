"""Benchmark the motion-capture fusion in the graph: the law on the fused pose or on the odometry.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_mocap.py     # 180 s runs (~20 min)
    python benchmarks/bench_mocap.py --quick                   # a smoke run (20 s, no doc)

Each run is ``bringup --sim --record BAG --duration D`` on the ``mujoco``
plant (multibody, passive rollers: the odometry drifts with their slip), the
sim backend's motion capture at 120 Hz, 0.5 mm / 2 mrad noise, in a world
where ``odom`` sits at (0.5 m, -0.3 m, 0.3 rad), the odometry node's fusion
on (it aligns at rest from the first 50 samples), and the controller's
``pose_source`` ``fused`` or ``odom``. Cases:

a. fused, 20 ms latency (samples applied at their capture stamps);
b. no fusion (``pose_source: odom``; the fusion still runs, unused), 20 ms;
c. fused, a 0 ms feed;
d. fused, 20 ms, ``fusion.latency_compensation: false`` (each sample applied
   at its arrival);
e. ``limacon-x10`` with the plant's body at 20 kg (the description's
   14.2 kg: the law's nominal), half the duration, fused and not.

Per run, from the bag (`omni_polar_control.cli.report.run_from_bag`, from
``--settle`` s on): *true RMS*, the plant's ``sim/true_pose`` against the
reference; *tracking RMS*, the pose the law used (``fused/polar_pose`` or
``polar_pose``) against it; *estimate RMS*, the fused pose against the truth
(what the fusion is off by, whichever pose the law used); the odometry's drift
at the end. Targets (the spec's): fused true RMS <= half the no-fusion one,
and <= max(0.5 mm, 1.5 x its tracking RMS); 0 ms within 10 % of 20 ms; the
factor of switching the compensation off stated. The command and input
timeouts are raised to 1 s / 0.5 s (a host shared with other graphs delivers
commands up to 0.2 s late; the law's rate is in the table). Each run takes
the graph lock (``omni_graph.lock`` in the temporary directory, or
``$OMNI_GRAPH_LOCK``) for itself only, so other graphs interleave.
Writes its section ``mocap-benchmark`` of docs/results.md unless
``--no-doc`` (``--quick`` implies it).
"""

import argparse
import math
import os
import pathlib
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

OFFSET = "[0.5,-0.3,0.3]"
TARGETS = ("Done when: fused true RMS <= half the no-fusion one and <= max(0.5 mm, 1.5 x "
           "tracking RMS against the fused pose); 0 ms feed within 10 % of 20 ms; the factor "
           "of the latency compensation stated.")

#: (key, label, scenario, fused, latency [s], compensation, plant body mass [kg] or None,
#: duration as a fraction of --duration)
CASES = (
    ("a", "fused, 20 ms", "ellipse-robot", True, 0.02, True, None, 1.0),
    ("b", "no fusion (odom), 20 ms feed", "ellipse-robot", False, 0.02, True, None, 1.0),
    ("c", "fused, 0 ms", "ellipse-robot", True, 0.0, True, None, 1.0),
    ("d", "fused, 20 ms, compensation off", "ellipse-robot", True, 0.02, False, None, 1.0),
    ("e-fused", "limacon-x10, 20 kg, fused", "limacon-x10", True, 0.02, True, 20.0, 0.5),
    ("e-odom", "limacon-x10, 20 kg, no fusion", "limacon-x10", False, 0.02, True, 20.0, 0.5),
)




def command(case, duration, bag):
    """Return bringup's command line for one case."""
    from rosproc import executable

    _, _, scenario, fused, latency, comp, mass, _ = case
    p = ["hardware_node:sim.plant:=mujoco", "hardware_node:sim.mocap.enabled:=true",
         "hardware_node:sim.mocap.rate_hz:=120.0", f"hardware_node:sim.mocap.latency_s:={latency}",
         "hardware_node:sim.mocap.noise_m:=0.0005",
         f"hardware_node:sim.mocap.world_offset:={OFFSET}",
         "odometry_node:fusion.enabled:=true",
         f"odometry_node:fusion.latency_compensation:={'true' if comp else 'false'}",
         f"controller_node:pose_source:={'fused' if fused else 'odom'}",
         f"trajectory_node:scenario:={scenario}",
         # a host shared with other graphs delivers commands up to 0.2 s late: at the
         # defaults (0.2 s, 0.1 s) the drives hold 0 V now and then, and a run measures
         # the holds instead of the pose it tracks
         "hardware_node:command_timeout_s:=1.0", "controller_node:input_timeout_s:=0.5"]
    if mass is not None:
        p.append(f"hardware_node:robot.body_mass_kg:={mass}")
    cmd = [str(executable("bringup")), "--sim", "--record", str(bag), "--duration",
           f"{duration:g}", "--status-period", "0"]
    for item in p:
        cmd += ["-p", item]
    return cmd


def _true_fused_rms(data, settle_s):
    """Return the RMS [m] of the fused pose (in odom's coordinates) against the truth."""
    truth = {round(t, 6): m.pose.pose.position for t, m in data["sim/true_pose"]}
    fused = data["fused/polar_pose"]
    if not fused:
        return math.nan
    t0 = fused[0][0]
    err = []
    for t, m in fused:
        p = truth.get(round(t, 6))
        if p is not None and t - t0 >= settle_s:
            err.append((m.r * math.cos(m.phi) - p.x) ** 2 + (m.r * math.sin(m.phi) - p.y) ** 2)
    return math.sqrt(sum(err) / len(err)) if err else math.nan


def one_run(case, duration, settle_s, workdir, domain):
    """Run one case; return its figures (dict)."""
    import subprocess

    from omni_polar_control.cli.report import read_bag, run_from_bag
    from rosproc import graph_lock, ros_env

    bag = workdir / f"bag_{case[0]}"
    log = workdir / f"bringup_{case[0]}.log"
    with graph_lock():
        t0 = time.monotonic()
        with open(log, "w") as f:
            code = subprocess.run(command(case, duration, bag), env=ros_env(domain), stdout=f,
                                  stderr=subprocess.STDOUT, timeout=duration + 120).returncode
        wall = time.monotonic() - t0
    if code != 0:
        raise RuntimeError(f"case {case[0]}: bringup exited {code}:\n"
                           f"{log.read_text(errors='replace')[-3000:]}")
    data = read_bag(bag)
    used = "fused/polar_pose" if case[3] else "polar_pose"
    run = run_from_bag(bag, settle_s, data=data, pose_topic=used)
    odo = run_from_bag(bag, settle_s, data=data)
    m, mo = run.metrics, odo.metrics
    return {"true_rms": m["rms_position_error_m"],
            "tracking_rms": m["rms_position_error_measured_m"],
            "estimate_rms": _true_fused_rms(data, settle_s),
            "drift": mo["odometry_drift_final_m"],
            "max_true": m["max_position_error_m"], "rows": len(run.t), "wall_s": wall,
            "law_hz": run.rate_hz,
            "mocap": len(data["mocap/pose"])}


def table(rows):
    """Return the Markdown table of ``rows`` ``(case, figures)``."""
    out = ["| case | law's pose | true RMS [mm] | tracking RMS vs law's pose [mm] | "
           "fused estimate vs truth RMS [mm] | odometry drift at end [mm] | max true [mm] | "
           "law's rate [Hz] |",
           "|---|---|---|---|---|---|---|---|"]
    for case, f in rows:
        out.append(f"| {case[0]}: {case[1]} | {'fused' if case[3] else 'odom'} | "
                   f"{1e3 * f['true_rms']:.3f} | {1e3 * f['tracking_rms']:.3f} | "
                   f"{1e3 * f['estimate_rms']:.3f} | {1e3 * f['drift']:.2f} | "
                   f"{1e3 * f['max_true']:.2f} | {f['law_hz']:.0f} |")
    return "\n".join(out)


def verdicts(res):
    """Return the targets' lines (text) judged on ``res`` ``{key: figures}``."""
    out = []

    def ok(flag):
        return "met" if flag else "NOT met"

    def pair(fk, ok_key):
        if fk in res and ok_key in res:
            f, b = res[fk]["true_rms"], res[ok_key]["true_rms"]
            out.append(f"- {fk} vs {ok_key}: fused true RMS {1e3 * f:.3f} mm, no fusion "
                       f"{1e3 * b:.3f} mm: x{f / b:.2f} (target <= 0.5): {ok(f <= 0.5 * b)}")

    def own(k):
        if k in res:
            f = res[k]
            bound = max(0.0005, 1.5 * f["tracking_rms"])
            out.append(f"- {k}: true RMS {1e3 * f['true_rms']:.3f} mm <= max(0.5 mm, 1.5 x "
                       f"{1e3 * f['tracking_rms']:.3f} mm) = {1e3 * bound:.3f} mm: "
                       f"{ok(f['true_rms'] <= bound)}")

    pair("a", "b")
    own("a")
    pair("e-fused", "e-odom")
    own("e-fused")
    if "a" in res and "c" in res:
        a, c = res["a"]["true_rms"], res["c"]["true_rms"]
        out.append(f"- c vs a (0 ms vs 20 ms feed): {1e3 * c:.3f} vs {1e3 * a:.3f} mm, "
                   f"{100 * abs(c - a) / a:.1f} % apart (target <= 10 %): "
                   f"{ok(abs(c - a) <= 0.1 * a)}")
    if "a" in res and "d" in res:
        a, d = res["a"], res["d"]
        out.append(f"- d vs a (compensation off): true RMS x{d['true_rms'] / a['true_rms']:.2f}, "
                   f"fused estimate vs truth x{d['estimate_rms'] / a['estimate_rms']:.2f}")
    return "\n".join(out)


def doc_body(rows, res, duration, settle, note=""):
    """Return the ``mocap-benchmark`` section of docs/results.md (Markdown)."""
    return "\n".join([
        "## Motion-capture fusion in the graph",
        "",
        f"Written by `python benchmarks/bench_mocap.py` (do not edit by hand; run it "
        f"again): `bringup --sim` on the mujoco plant, robot ellipse, {duration:g} s "
        f"runs (limaçon×10 at 20 kg: {0.5 * duration:g} s), errors from "
        f"{settle:g} s on; sim motion capture at 120 Hz, 20 ms late, 0.5 mm noise, odom at "
        "(0.5 m, -0.3 m, 0.3 rad) in its world, aligned at rest. True RMS: the plant's "
        "`sim/true_pose` against the reference; tracking RMS: the pose the law stepped "
        "on against it; fused estimate: `fused/polar_pose` against the truth (in every "
        "run: the fusion runs with the law on the odometry too). " + TARGETS + note,
        "", table(rows), "", verdicts(res)])


def main(argv=None):
    """Run the cases; print and (unless ``--no-doc``) write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=180.0,
                    help="run length of cases a-d [s] (e: half of it)")
    ap.add_argument("--settle", type=float, default=10.0, help="errors judged from then on [s]")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 20 s, cases a and b only, no doc")
    ap.add_argument("--cases", nargs="+", default=None, help="keys of the cases to run")
    ap.add_argument("--domain", type=int, default=141)
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = ap.parse_args(argv)
    if not args.duration > args.settle >= 0:
        ap.error(f"--duration ({args.duration}) must exceed --settle ({args.settle}) >= 0")
    if args.quick:
        args.duration, args.settle, args.no_doc = 20.0, 5.0, True
        args.cases = args.cases or ["a", "b"]
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    cases = [c for c in CASES if args.cases is None or c[0] in args.cases]
    rows, res = [], {}
    work = pathlib.Path(tempfile.mkdtemp(prefix="bench_mocap_"))
    for case in cases:
        duration = max(args.settle + 5.0, args.duration * case[7])
        f = one_run(case, duration, args.settle, work, args.domain)
        rows.append((case, f))
        res[case[0]] = f
        print(f"{case[0]}: {case[1]} ({duration:g} s): " + ", ".join(
            f"{k} {v:.6g}" for k, v in f.items()), flush=True)
    body = doc_body(rows, res, args.duration, args.settle)
    print(body)
    if not args.no_doc:
        from tools.results_doc import write_section

        path = write_section(REPO / "docs" / "results.md", "mocap-benchmark", body)
        print(f"\nwrote section mocap-benchmark of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
