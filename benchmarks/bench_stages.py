"""Where the multi-process sample path spends its time: each stage's stamp after the read.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_stages.py [--seconds 20] [--doc LABEL]

One ``bringup --sim`` (bringup's three processes, sample-triggered, 100 Hz,
config/sim.yaml) with every process stamping the stages of the path as it
runs them (`benchmarks/path_trace/sitecustomize.py`: the hardware cycle's
start, the sim's read, the odometry, each publish, the pose's and the
command's arrival, the controller's step). For each hardware cycle, each
stage's first stamp within that cycle is taken relative to its start; the
table gives their medians (and p90), in path order. The stamps are wall time,
one clock for the processes; each carries ~1-3 us of its wrapper. With another
checkout's ``tools/env.sh`` sourced, its installed code is measured (the
commit in the row). ``--doc LABEL`` writes the row ``LABEL`` into section
`SECTION` of docs/results.md, keeping the rows of other labels.
"""

import argparse
import bisect
import collections
import os
import pathlib
import subprocess
import sys
import tempfile

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # nothing leaves the machine
REPO = pathlib.Path(__file__).resolve().parent.parent
SECTION = "sample-path-stages"
#: (stage as stamped, column) in path order; the last is where the answer arrives.
STAGES = (("read", "read"), ("odometry", "odometry"),
          ("published /polar_pose", "pose out"), ("pose arrives", "pose in"),
          ("control", "step starts"), ("law", "law done"),
          ("published /wheel_voltage_cmd", "command out"),
          ("command arrives", "command in"))
HEAD = ("| code | commit | " + " | ".join(c for _, c in STAGES)
        + " | command in p90 | host probe [us] |")


def run_graph(seconds, trace_dir, domain):
    """Run bringup with the stage stamps on; return its exit code."""
    env = dict(os.environ, OMNI_POLAR_TRACE_DIR=str(trace_dir), ROS_DOMAIN_ID=str(domain),
               PYTHONPATH=os.pathsep.join([str(REPO / "benchmarks" / "path_trace"),
                                           os.environ.get("PYTHONPATH", "")]))
    cmd = ["bringup", "--sim", "--duration", str(seconds), "--status-period", "0",
           "-p", "hardware_node:sync:=sample_triggered",
           "-p", "controller_node:sync:=sample_triggered"]
    with open(trace_dir / "bringup.log", "wb") as log:
        return subprocess.run(cmd, env=env, stdout=log, stderr=subprocess.STDOUT).returncode


def stage_times(trace_dir, skip=0.2):
    """Return {stage: sorted [ms] after its cycle's start}, leaving out the first ``skip``."""
    stamps = collections.defaultdict(list)
    for path in trace_dir.glob("trace_*.txt"):
        for line in path.read_text().splitlines():
            stage, t = line.split("\t")
            stamps[stage].append(float(t))
    for v in stamps.values():
        v.sort()
    cycles = stamps["cycle"]
    out = collections.defaultdict(list)
    for t0, t1 in zip(cycles[int(skip * len(cycles)):], cycles[int(skip * len(cycles)) + 1:]):
        for stage, _ in STAGES:
            v = stamps.get(stage, [])
            i = bisect.bisect_right(v, t0)
            if i < len(v) and v[i] < t1:
                out[stage].append((v[i] - t0) * 1e3)
    return {k: sorted(v) for k, v in out.items()}


def pct(v, q):
    return v[min(len(v) - 1, int(q * len(v)))] if v else float("nan")


def write_doc(label, row):
    """Put ``row`` into section `SECTION` of docs/results.md, keeping other labels' rows."""
    sys.path.insert(0, str(REPO))
    from tools.results_doc import write_labelled_row

    return write_labelled_row(
        REPO / "docs" / "results.md", SECTION,
        "## Where the multi-process sample path spends its time",
        "Written by `benchmarks/bench_stages.py --doc LABEL` (do not edit by hand). One "
        "`bringup --sim` (three processes, sample-triggered, 100 Hz), every process "
        "stamping the path's stages: the median time [ms] of each after the start of "
        "the hardware cycle that read the counters, in path order; the answer latency "
        "ends a little after `command in` (the gate, then the write). Host probe: "
        "`tools/host_probe.py` before / after: compare rows at like probes.", HEAD, label, row)


def main(argv=None):
    """Run the traced graph, print the stage table, write the section with ``--doc``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="bringup --duration [s]")
    p.add_argument("--doc", metavar="LABEL", default=None,
                   help="write the figures into docs/results.md as the row LABEL")
    cli = p.parse_args(argv)
    sys.path.insert(0, str(REPO))
    from tools.host_probe import host_probe_us

    probe = [host_probe_us()]
    with tempfile.TemporaryDirectory() as tmp:
        trace_dir = pathlib.Path(tmp)
        code = run_graph(cli.seconds, trace_dir, int(os.environ.get("ROS_DOMAIN_ID", "86")))
        if code != 0:
            print((trace_dir / "bringup.log").read_text()[-3000:], file=sys.stderr)
            raise SystemExit(f"bringup exited {code}")
        times = stage_times(trace_dir)
    probe.append(host_probe_us())
    for stage, column in STAGES:
        v = times.get(stage, [])
        print(f"{column:12s} p50 {pct(v, 0.5):6.3f} ms  p90 {pct(v, 0.9):6.3f} ms  ({len(v)})")
    print(f"host probe (tools/host_probe.py) before / after: {probe[0]:.0f} / {probe[1]:.0f} us")
    if cli.doc is not None:
        install = os.environ.get("OMNI_POLAR_INSTALL", str(REPO / "install"))
        commit = subprocess.run(["git", "-C", str(pathlib.Path(install).parent), "rev-parse",
                                 "--short", "HEAD"], capture_output=True,
                                text=True).stdout.strip() or "-"
        cells = " | ".join(f"{pct(times.get(s, []), 0.5):.2f}" for s, _ in STAGES)
        last = pct(times.get(STAGES[-1][0], []), 0.9)
        row = (f"| {cli.doc} | {commit} | {cells} | {last:.2f} | "
               f"{probe[0]:.0f} / {probe[1]:.0f} |")
        print(f"wrote {write_doc(cli.doc, row)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
