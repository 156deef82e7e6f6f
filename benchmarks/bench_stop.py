"""Benchmark 3 s stops of each graph process beside two busy loops: the controller drives again.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_stop.py               # 50 stops each (~20 min)
    python benchmarks/bench_stop.py --count 5 --no-doc                  # a quick look
    python benchmarks/bench_stop.py --resubscribe-after 0 --no-doc      # without the recovery

For each of ``controller``, ``hardware`` and ``trajectory``: ``--count``
SIGSTOPs of that process for ``--hold`` s, on graphs of `RecoveryGraph`
(``config/sim.yaml``) started afresh every ``--per-graph`` stops, each run
under the machine's graph lock (``omni_graph.lock`` in the temporary folder, the
lock the graph tests are run under; other graph runs interleave), with two
busy-loop processes beside it. Each stop is judged by `stop_runs.stop_once`
on the product's records: the first ``controller_state`` RUNNING stamped
after SIGCONT (within 3 s, within 6 s, never), a lurch (the hold test's
bounds), and the subscriptions recreated (`core.control.silence`: lines in the
nodes' logs, and the test listener's). Printed as a Markdown table and written
as the ``stopped-processes`` section of docs/results.md.
"""

import argparse
import json
import pathlib
import signal
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

PROCS = ("controller", "hardware", "trajectory")




def run_chunk(proc, count, args, log_dir):
    """Start a graph and its busy loops, stop ``proc`` ``count`` times; return the results."""
    from benchmarks.recovery_runs import RecoveryGraph
    from benchmarks.stop_runs import busy_loops, stop_once
    from rosproc import graph_lock, stop

    k = args.resubscribe_after
    params = {} if k is None else {"controller_node": [f"resubscribe_after:={k}"],
                                   "trajectory_node": [f"resubscribe_after:={k}"]}
    env = dict(e.split("=", 1) for e in args.env)
    out = []
    with graph_lock(), RecoveryGraph(args.domain, log_dir, params=params, env=env) as g:
        loops = busy_loops(args.domain, log_dir, args.busy)
        try:
            for _ in range(count):
                if not g.wait_tracking(timeout=40.0, settle=1.0):
                    print(f"{proc}: did not settle within 2 mm; see {log_dir}", file=sys.stderr)
                r = stop_once(g, proc, args.hold)
                f = r["figures"]
                print(proc, {k: v for k, v in r.items() if k != "figures"},
                      {k: round(f[k], 3) for k in ("path_speed", "peak_speed", "peak_u",
                                                   "estimate_change")}, flush=True)
                out.append(r)
        finally:
            for p in loops:
                stop(p)
    return out


def row(proc, results):
    """Return the counts of one process's stops (see `table`)."""
    res = [r["resumed_s"] for r in results]
    return dict(proc=proc, stops=len(results),
                in3=sum(1 for s in res if s is not None and s <= 3.0),
                in6=sum(1 for s in res if s is not None and s <= 6.0),
                never=sum(1 for s in res if s is None),
                worst=max((s for s in res if s is not None), default=float("nan")),
                lurches=sum(r["lurch"] for r in results),
                recreated=sum(sum(r["recreated"].values()) for r in results),
                waiting=sum(r["waiting"] for r in results),
                listener=sum(r["listener"] for r in results))


def table(rows):
    """Return the Markdown table of `row` dicts."""
    out = ["| stopped | stops | drives within 3 s | within 6 s | never (6 s) | slowest [s] "
           "| lurches | subscriptions recreated (message left untaken) | listener's |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['proc']} | {r['stops']} | {r['in3']} | {r['in6']} | {r['never']} "
                   f"| {r['worst']:.2f} | {r['lurches']} | {r['recreated']} ({r['waiting']}) "
                   f"| {r['listener']} |")
    return "\n".join(out)


def main(argv=None):
    """Run the stops; print and (unless ``--no-doc``) write the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=50, help="stops of each process")
    ap.add_argument("--hold", type=float, default=3.0, help="stop length [s]")
    ap.add_argument("--per-graph", type=int, default=10, help="stops per graph run (lock)")
    ap.add_argument("--busy", type=int, default=2, help="busy-loop processes")
    ap.add_argument("--procs", default=",".join(PROCS), help="comma-separated processes")
    ap.add_argument("--resubscribe-after", type=float, default=None,
                    help="the nodes' resubscribe_after (0: no recreation; default: theirs)")
    ap.add_argument("--env", action="append", default=[], help="KEY=VALUE for the nodes")
    ap.add_argument("--domain", type=int, default=151)
    ap.add_argument("--jsonl", help="append each stop's figures to this file as they come")
    ap.add_argument("--table-from", help="print (and write) the table of such a file; no run")
    ap.add_argument("--note", help="a paragraph written under the table")
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = ap.parse_args(argv)
    # SIGTERM as an exit: the graph and the busy loops (sessions of their own) are stopped.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))
    if args.count < 1 or args.per_graph < 1:
        ap.error(f"--count and --per-graph must be >= 1, got {args.count}, {args.per_graph}")
    procs = args.procs.split(",")
    for proc in procs:
        if proc not in PROCS:
            ap.error(f"--procs: {proc!r} is none of {', '.join(PROCS)}")
    results = {p: [] for p in procs}
    if args.table_from:  # the table of a run's saved stops (one JSON object a line)
        for line in pathlib.Path(args.table_from).read_text().splitlines():
            r = json.loads(line)
            results.setdefault(r["proc"], []).append(r)
    # Round-robin by graph runs: a run cut short still has every process's stops.
    while not args.table_from and any(len(results[p]) < args.count for p in procs):
        for proc in procs:
            n = min(args.count - len(results[proc]), args.per_graph)
            if n <= 0:
                continue
            got = run_chunk(proc, n, args, tempfile.mkdtemp(prefix=f"bench_stop_{proc}_"))
            results[proc] += got
            if args.jsonl:
                with open(args.jsonl, "a") as f:
                    for r in got:
                        f.write(json.dumps(r) + "\n")
    counts = {p: len(results[p]) for p in results}
    text = table([row(p, results[p]) for p in results if results[p]])
    print(text)
    if not args.no_doc:
        from tools.results_doc import write_section

        runs = ", ".join(f"{n} of the {p}" for p, n in counts.items())
        body = (f"## Stopped processes\n\n`python benchmarks/bench_stop.py` ({runs})"
                f": SIGSTOP of each process for {args.hold:g} s, {args.busy} busy loops beside "
                "the graph (robot ellipse, sim backend), judged on controller_state stamps; "
                "lurch: the hold test's bounds.\n\n" + text
                + (f"\n\n{args.note}" if args.note else ""))
        path = write_section(REPO / "docs" / "results.md", "stopped-processes", body)
        print(f"\nwrote section stopped-processes of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
