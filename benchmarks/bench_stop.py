"""Benchmark 3 s stops of each graph process beside two busy loops: it drives again.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_stop.py        # 50 stops each (~25 min)
    python benchmarks/bench_stop.py --count 5 --no-doc           # a quick look

For each ``--transport`` (`stop_runs.TRANSPORTS`: ``udp``, the nodes in a
loopback-only network namespace on UDP as bringup runs them; ``shm``, the same
with Fast DDS's shared memory; ``localhost``, this machine's loopback under
LOCALHOST discovery) and each of ``controller``, ``hardware`` and
``trajectory``: ``--count`` SIGSTOPs of that process for ``--hold`` s
(``config/sim.yaml``, robot ellipse, sim backend), a new graph every
``--per-graph`` stops, each under the machine's graph lock
(`rosproc.graph_lock`), with two busy-loop processes beside it. Each stop is
judged by `stop_runs.stop_once` on the hardware node's own write log: driving
again within 3 s of SIGCONT (or not at all within 3 s), and the largest
abs(U) from SIGCONT to 3 s after the resume (a lurch: above 12 V). Printed as
a Markdown table and written as the ``stopped-processes`` section of
docs/results.md unless ``--no-doc``.
"""

import argparse
import os
import pathlib
import statistics
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

from benchmarks.stop_runs import PROCESSES, TRANSPORTS, U_MAX  # noqa: E402
from omni_polar_control.core.control.deafness import SELF_STOP  # noqa: E402
from tools.results_doc import write_section  # noqa: E402


def run_chunk(transport, proc, count, args, log_dir):
    """Start a graph and its busy loops, stop ``proc`` ``count`` times; return the results."""
    from benchmarks.stop_runs import (
        WRITE_LOG,
        resumed_at,
        stop_graph,
        stop_once,
        wait_driving,
        write_log_params,
    )
    from rosproc import busy_loops, graph_lock, read_writes, stop

    params = write_log_params(log_dir)
    for given in args.param:  # NODE:NAME:=VALUE
        node, _, assignment = given.partition(":")
        params.setdefault(node, []).append(assignment)
    out = []
    with graph_lock(), stop_graph(transport, args.domain, log_dir, params) as g:
        loops = busy_loops(log_dir, args.busy)
        try:
            for _ in range(count):
                if not wait_driving(g):
                    print(f"{proc}: not driving before the stop; see {log_dir}",
                          file=sys.stderr)
                before = self_stops(log_dir)
                r = stop_once(g, proc, args.hold)
                r["self_stops"] = self_stops(log_dir) - before
                print(r, flush=True)
                out.append(r)
            # A stop that did not drive again within 3 s: when it did, if it did (the next
            # stop waited for it; after the last one, wait here).
            if out and out[-1]["resumed_s"] is None:
                wait_driving(g, timeout=20.0)
            writes = read_writes(os.path.join(log_dir, WRITE_LOG))
            for r in out:
                if r["resumed_s"] is None:
                    got = resumed_at(writes, r["t_cont"])
                    r["late_s"] = None if got is None else got - r["t_cont"]
        finally:
            for p in loops:
                stop(p)
    return out


def self_stops(log_dir):
    """Return how often the controller stopped itself to hear again (its log's lines)."""
    path = os.path.join(log_dir, "controller_node.log")
    if not os.path.exists(path):
        return 0
    with open(path, errors="replace") as f:
        return sum(SELF_STOP in line for line in f)


def row(key, results):
    """Return one table row of ``results`` (dicts of `stop_once`) of ``(transport, proc)``."""
    times = [r["resumed_s"] for r in results if r["resumed_s"] is not None]
    never = len(results) - len(times)
    lurches = sum(r["lurch"] for r in results)
    peak = max((r["peak_v"] for r in results if r["resumed_s"] is not None), default=0.0)
    med = f"{statistics.median(times):.3f}" if times else "-"
    slow = f"{max(times):.3f}" if times else "-"
    selfs = sum(r.get("self_stops", 0) for r in results)
    late = ", ".join("never" if r.get("late_s") is None else f"{r['late_s']:.1f}"
                     for r in results if r["resumed_s"] is None) or "-"
    return (f"| {key[0]} | {key[1]} | {len(results)} | {len(times)} | {never} | {med} | {slow} | "
            f"{lurches} | {peak:.2f} | {selfs} | {late} |")


def table(by_proc):
    lines = ["| transport | stopped | stops | drove again within 3 s | not within 3 s | "
             "median [s] | slowest [s] | lurches (abs(U) > 12 V) | largest abs(U) after [V] | "
             "controller stopped itself (deaf) | the others drove again after [s] |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    lines += [row(k, r) for k, r in by_proc.items()]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=50, help="stops per process")
    ap.add_argument("--hold", type=float, default=3.0, help="length of a stop [s]")
    ap.add_argument("--per-graph", type=int, default=10, help="stops per graph run")
    ap.add_argument("--busy", type=int, default=2, help="busy-loop processes beside it")
    ap.add_argument("--domain", type=int, default=137, help="ROS_DOMAIN_ID of the runs")
    ap.add_argument("--transport", choices=list(TRANSPORTS), nargs="+",
                    default=list(TRANSPORTS), help="how the graph's DDS runs (module doc)")
    ap.add_argument("--only", choices=PROCESSES, nargs="+", default=list(PROCESSES),
                    help="the processes stopped")
    ap.add_argument("--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                    help="a parameter of one node beside config/sim.yaml (repeatable), "
                    "e.g. controller_node:executor:=single_threaded")
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = ap.parse_args(argv)
    sys.argv[1:] = []  # rclpy.init reads sys.argv: --param's NODE:NAME:=VALUE is no remap
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    by_proc = {(t, p): [] for t in args.transport for p in args.only}
    for (transport, proc), done in by_proc.items():
        while len(done) < args.count:
            n = min(args.per_graph, args.count - len(done))
            log_dir = tempfile.mkdtemp(prefix=f"stop_{transport}_{proc}_")
            done += run_chunk(transport, proc, n, args, log_dir)
    text = table(by_proc)
    load = os.getloadavg()[0]
    given = "".join(f" --param {p}" for p in args.param)
    given += " --transport " + " ".join(args.transport) + " --only " + " ".join(args.only)
    intro = (f"Written by `python benchmarks/bench_stop.py --count {args.count}{given}` "
             f"(do not edit by hand; run it again): SIGSTOP of one process for {args.hold:g} s, "
             f"{args.busy} busy loops beside the graph (`config/sim.yaml`, robot ellipse, sim "
             f"backend, 2 cores), a new graph every {args.per_graph} stops (transport udp: the "
             "four nodes in a loopback-only network namespace, SUBNET discovery, "
             "`FASTDDS_BUILTIN_TRANSPORTS=UDPv4`, as bringup runs them; shm: the same with "
             "Fast DDS's default transports, shared memory among them; localhost: LOCALHOST "
             "discovery, where rmw_fastrtps adds shared memory itself); judged on the "
             "hardware node's own write log: driving again = the first write after SIGCONT "
             "that starts 0.3 s of writes all driving (the outputs hold 0 V while any process "
             f"of the loop is stopped); a lurch: abs(U) above {U_MAX:g} V from SIGCONT to 3 s "
             f"after the resume. Load average at the end: {load:.2f}.")
    print(text)
    if not args.no_doc:
        body = "## Stopped processes\n\n" + intro + "\n\n" + text
        print(f"wrote {write_section(REPO / 'docs' / 'results.md', 'stopped-processes', body)}")


if __name__ == "__main__":
    main()
