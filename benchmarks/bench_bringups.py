"""Check that bringup starts and stops the graph every time, back to back, under load.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_bringups.py            # 20 runs, 2 busy loops
    python benchmarks/bench_bringups.py --runs 5 --busy 0 --no-doc       # a quick look

Each run is ``bringup --sim --duration 5`` (the demo graph: three node
processes, the odometry in the hardware's, plus bringup's own monitor),
started the moment the previous one has gone, with ``--busy`` busy-loop
processes (default 2: one per core of a 2-core machine) running through all
the runs. A run is *clean* when:

- bringup printed ``bringup: running`` (every lifecycle transition and the
  trajectory's ``start`` answered);
- it exited with code 0 within the duration plus ``--stop-budget`` seconds;
- it printed no failure line (``failed``, ``died``, ``timed out``): the stop
  sequence's deactivate included;
- none of the processes it started is alive after it exited.

The start time (bringup launched to ``running`` printed) is reported as
figures, not judged. Writes its section ``bringup-repeat`` of
docs/results.md (`tools/results_doc.py`) unless ``--no-doc``.
"""

import argparse
import os
import pathlib
import re
import signal
import statistics
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

DOMAIN = 148
FAILURE = re.compile(r"bringup: .*(failed|died|timed out)")
TARGET = ("Done when: 20 back-to-back `bringup --sim --duration 5` runs with two busy loops "
          "on the cores all start and stop cleanly.")


def one_run(index, duration, stop_budget, workdir):
    """Run bringup once; return a dict of what happened."""
    from rosproc import alive, children_of, executable, start, stop

    log = workdir / f"bringup_{index:02d}.log"
    t0 = time.monotonic()
    proc = start([executable("bringup"), "--sim", "--duration", str(duration)], DOMAIN,
                 log_path=log)
    children, t_running, code = {}, None, None
    deadline = t0 + 60.0 + duration + stop_budget
    while time.monotonic() < deadline:
        code = proc.poll()
        children.update(children_of(proc.pid))  # its children, seen while it lives
        if t_running is None and b"bringup: running" in log.read_bytes():
            t_running = time.monotonic()
        if code is not None:
            break
        if t_running is not None and time.monotonic() > t_running + duration + stop_budget:
            break  # it overstayed its stop budget
        time.sleep(0.05)
    if code is None:
        stop(proc)
    t_end = time.monotonic()
    text = log.read_text(errors="replace")
    if t_running is None and "bringup: running" in text:
        t_running = t_end  # printed just before it exited
    time.sleep(0.2)  # a child's exit is reaped by nobody once bringup is gone: let it go
    left = sorted(pid for pid in children if alive(pid))
    for pid in left:  # do not let a leftover spoil the next run
        try:
            os.killpg(pid, signal.SIGKILL)
        except OSError:
            pass
    failures = [ln for ln in text.splitlines() if FAILURE.search(ln)]
    started = t_running is not None
    clean = started and code == 0 and not failures and not left
    return {"run": index, "clean": clean, "started": started, "code": code,
            "start_s": (t_running - t0) if started else None,
            "stop_s": (t_end - t_running - duration) if started else None,
            "failures": failures, "left": len(left), "children": len(children), "log": log}


def table(results, busy, load):
    starts = [r["start_s"] for r in results if r["start_s"] is not None]
    stops = [r["stop_s"] for r in results if r["stop_s"] is not None]
    clean = sum(r["clean"] for r in results)
    lines = ["| runs | busy loops | clean | started | exit 0 | failure lines | processes left "
             "| start time p50 / max [s] | stop after duration p50 / max [s] "
             "| load avg before / after |",
             "|---|---|---|---|---|---|---|---|---|---|"]

    def fmt(xs):
        return f"{statistics.median(xs):.1f} / {max(xs):.1f}" if xs else "-"

    lines.append(
        f"| {len(results)} | {busy} | {clean} | {sum(r['started'] for r in results)} "
        f"| {sum(r['code'] == 0 for r in results)} "
        f"| {sum(len(r['failures']) for r in results)} | {sum(r['left'] for r in results)} "
        f"| {fmt(starts)} | {fmt(stops)} | {load[0]:.2f} / {load[1]:.2f} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20, help="back-to-back runs (>= 1)")
    p.add_argument("--busy", type=int, default=2, help="busy-loop processes (>= 0)")
    p.add_argument("--duration", type=float, default=5.0, help="bringup --duration [s]")
    p.add_argument("--stop-budget", type=float, default=15.0,
                   help="time bringup may take to stop after its duration [s]")
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs must be >= 1, got {args.runs}")
    if args.busy < 0:
        p.error(f"--busy must be >= 0, got {args.busy}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from rosproc import busy_loops, stop

    busy = busy_loops(count=args.busy)
    results = []
    load0 = os.getloadavg()[0]
    try:
        with tempfile.TemporaryDirectory(prefix="bench_bringups_") as tmp:
            for i in range(args.runs):
                r = one_run(i, args.duration, args.stop_budget, pathlib.Path(tmp))
                results.append(r)
                what = "clean" if r["clean"] else (
                    f"NOT clean: code {r['code']}, started {r['started']}, "
                    f"{r['left']} left, {r['failures']}")
                start = f"{r['start_s']:.1f} s" if r["start_s"] is not None else "-"
                print(f"# run {i + 1}/{args.runs}: {what} (start {start}, "
                      f"{r['children']} processes started)", flush=True)
                if not r["clean"]:
                    print(r["log"].read_text(errors="replace")[-2000:], flush=True)
    finally:
        for b in busy:
            stop(b, sig=signal.SIGKILL)
    load1 = os.getloadavg()[0]
    out = table(results, args.busy, (load0, load1))
    print()
    print(out)
    if not args.no_doc:
        from tools.results_doc import write_section

        text = "\n".join([
            "## Bringup back to back under load",
            "",
            "Written by `benchmarks/bench_bringups.py` (do not edit by hand; run it again). "
            f"{os.cpu_count()} cores; each run `bringup --sim --duration {args.duration:g}`, "
            "the next started when the previous had gone; busy-loop processes through all "
            "runs. Clean: `bringup: running` printed, exit code 0 within the stop budget "
            f"({args.stop_budget:g} s), no failure line, no process left. " + TARGET,
            "", out])
        path = write_section(REPO / "docs" / "results.md", "bringup-repeat", text)
        print(f"\nwrote section bringup-repeat of {path}")
    return 0 if all(r["clean"] for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
