"""Benchmark the recovery after a hold: e-stop, controller stopped, trajectory stopped.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_recovery.py          # 5 s holds (~1.5 min)
    python benchmarks/bench_recovery.py --hold 2 --no-doc              # a quick look

One graph (the four nodes as processes, ``config/sim.yaml``: robot ellipse on
the sim backend) runs the cases of `benchmarks.recovery_runs` in turn: an
e-stop for ``--hold`` s, cleared, then ``trajectory_node/start``; SIGSTOP of
the controller for ``--hold`` s; SIGSTOP of the trajectory node. Before each
the graph tracks within 2 mm for 4 s. Printed for each (and written as the
``recovery`` section of docs/results.md): peak true speed in the 3 s after
resuming against the path speed, peak |U|, the estimates' change across the
hold, and the time back within 2 mm of the path. Targets: speed <= 1.5x path,
|U| <= 12 V, estimates within 2 %, back within 10 s.
"""

import argparse
import pathlib
import sys
import tempfile

REPO = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))


def table(rows):
    """Return the Markdown table of ``rows`` ``(case, figures)``."""
    out = ["| case | path speed [m/s] | peak true speed [m/s] (x path) | peak abs(U) [V] | "
           "estimates' change [%] | back within 2 mm [s] | hold reasons |",
           "|---|---|---|---|---|---|---|"]
    for case, f in rows:
        back = "-" if f["back_s"] is None else f"{f['back_s']:.2f}"
        out.append(f"| {case} | {f['path_speed']:.3f} | {f['peak_speed']:.3f} "
                   f"({f['peak_speed'] / f['path_speed']:.2f}x) | {f['peak_u']:.1f} | "
                   f"{100 * f['estimate_change']:.2f} | {back} | "
                   f"{', '.join(str(r) for r in f['hold_reasons']) or '-'} |")
    return "\n".join(out)


def main(argv=None):
    """Run the cases; print and (unless ``--no-doc``) write the table."""
    from benchmarks.recovery_runs import CASES, RecoveryGraph

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold", type=float, default=5.0, help="hold time [s]")
    ap.add_argument("--window", type=float, default=10.0, help="time judged after resuming [s]")
    ap.add_argument("--domain", type=int, default=138)
    ap.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = ap.parse_args(argv)
    rows = []
    with RecoveryGraph(args.domain, tempfile.mkdtemp(prefix="bench_recovery_")) as g:
        for case in CASES:
            if not g.wait_tracking(timeout=60.0):
                print(f"{case}: the graph did not settle within 2 mm", file=sys.stderr)
                return 1
            rows.append((case, g.run_case(case, args.hold, window_s=args.window)))
            print(case, rows[-1][1], flush=True)
    text = table(rows)
    print(text)
    if not args.no_doc:
        from tools.results_doc import write_section

        body = (f"`python benchmarks/bench_recovery.py` (holds of {args.hold:g} s, robot "
                "ellipse, sim backend; hold reasons: ControllerState.HOLD_*).\n\n" + text)
        path = write_section(REPO / "docs" / "results.md", "recovery", body)
        print(f"\nwrote section recovery of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
