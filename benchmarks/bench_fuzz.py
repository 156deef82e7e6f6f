"""Benchmark: the whole graph fuzzed while it drives, 5000 bad messages per topic.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_fuzz.py            # ~3 min
    python benchmarks/bench_fuzz.py --count 500 --no-doc              # a quick look

`benchmarks.fuzz_runs` (shared with ``test/test_graph_fuzz.py``, 200 per
topic): ``bringup --sim``, every subscribed topic fuzzed in turn (found in the
graph, ``estop`` left out), every declared parameter of every node set to its
bad values, ``trajectory_node/run`` given bad goals. Printed (and written as
the ``graph-fuzz`` section of docs/results.md): per topic the messages sent,
nodes lost, bad applied voltages and the time until the graph drives again;
per node the parameter values set, refused, refused without a reason, and
taken. Targets: no node lost, no bad voltage, every refusal with a reason, no
NaN, out-of-range or wrong-type value taken, driving again within 2 s.
"""

import argparse
import pathlib
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))


def main(argv=None):
    """Run the fuzzer once; print and (unless ``--no-doc``) write the tables."""
    from benchmarks.fuzz_runs import FuzzGraph, table

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=5000, help="messages per topic")
    ap.add_argument("--goals", type=int, default=50, help="RunTrajectory goals")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--domain", type=int, default=167)
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = ap.parse_args(argv)
    t0 = time.monotonic()
    with FuzzGraph(args.domain, tempfile.mkdtemp(prefix="bench_fuzz_"), seed=args.seed) as g:
        if not g.wait_driving():
            print("the graph did not start driving", file=sys.stderr)
            return 1
        fig = g.run(args.count, args.goals, log=lambda text: print(text, flush=True))
    text = table(fig)
    print(text)
    for node, p in fig["params"].items():
        for line in p["examples"]:
            print(f"{node}: {line}")
    print(f"bringup exit code {g.exit_code}; {time.monotonic() - t0:.0f} s")
    if not args.no_doc:
        from tools.results_doc import write_section

        body = ("## The whole graph fuzzed\n\n"
                f"`python benchmarks/bench_fuzz.py` ({args.count} bad messages per topic, "
                f"{args.goals} goals, seed {args.seed}; `bringup --sim` with the motion-capture "
                "fusion on; `benchmarks/fuzz_runs.py` says what is sent and how it is "
                "judged). Bad applied voltages: non-finite or beyond "
                f"`output.model_limit_v` ({fig['limit']:g} V) in the hardware node's DAC log "
                "or its wheel_states. Driving again: from the end of the topic's burst to "
                "the first running, hold-free controller_state and the first wheel_states "
                f"with a fresh command, stamped after it. Bringup exit code {g.exit_code}.\n\n"
                + text)
        path = write_section(REPO / "docs" / "results.md", "graph-fuzz", body)
        print(f"\nwrote section graph-fuzz of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
