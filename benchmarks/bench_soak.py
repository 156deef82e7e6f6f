"""A long run: the sim graph at 100 Hz, recording, for tens of minutes.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_soak.py               # 30 min (~31 min)
    python benchmarks/bench_soak.py --minutes 2 --window 0.5 --no-doc  # a quick look

One ``bringup --sim --record DIR`` (the shipped sim config: platform law, robot
ellipse, sample-triggered at 100 Hz) runs for ``--minutes`` and is stopped with
SIGINT. At the end of each window of ``--window`` minutes the script reads each
process's RSS and the bag's size; the other figures come afterwards from the
product's own records in that bag (``wheel_states``, ``controller_state``),
split into the windows by their stamps: no listener of this script has to keep
up with the graph on a loaded machine.

Columns, per window
-------------------
RSS
    Resident set of each of bringup's processes at the window's end
    (/proc/PID/status ``VmRSS``), named by its executable.
latency p50 / p99
    The hardware node's own ``WheelState.answer_latency`` over the window
    (counter latch to the outputs taking the command that answers it).
missed
    ``WheelState.missed_samples`` gained over the window: readings with no
    answer within 1.5 periods (the outputs held).
holds
    Entries into ``STATUS_HOLD_ZERO`` in the window, from the controller's own
    ``controller_state`` (after its first RUNNING), and the cycles held.
bag
    Size of the bag directory at the window's end [MB].

Targets: RSS growth <= 10 MB per process from the end of minute 5 to the end;
the last window's p99 within 20 % of the first's; 0 holds. Writes section
``soak`` of docs/results.md unless ``--no-doc``.
"""

import argparse
import bisect
import math
import os
import pathlib
import shutil
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

from bench_graph import pct, stamp  # noqa: E402 - after the path it needs

TARGETS = ("Targets: RSS growth <= 10 MB per process from the end of minute 5 to the end; "
           "the last window's p99 within 20 % of the first window's; 0 holds.")


def rss_mb(pid):
    """Return the resident set of ``pid`` [MB], NaN when it is gone."""
    try:
        for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except (OSError, ValueError):
        pass
    return math.nan


def process_names(bringup_pid):
    """Return ``{pid: name}`` of bringup and its children (the executable's base name)."""
    from rosproc import children_of

    names = {bringup_pid: "bringup"}
    for pid, cmdline in children_of(bringup_pid).items():
        words = [w for w in cmdline.split() if not w.startswith("-")]
        exe = next((w for w in words if "python" not in pathlib.Path(w).name), words[0])
        names[pid] = pathlib.Path(exe).name
    return names


def dir_mb(path):
    """Return the size of the files under ``path`` [MB]."""
    return sum(f.stat().st_size for f in pathlib.Path(path).rglob("*") if f.is_file()) / 1e6


def read_records(bag, topics=("wheel_states", "controller_state")):
    """Return ``{topic: [msg, ...]}`` of ``topics`` in the bag, in stamp order."""
    from rosbags.rosbag2 import Reader

    from omni_polar_control.cli.recorder import typestore_with_project_types

    store = typestore_with_project_types()
    out = {t: [] for t in topics}
    with Reader(pathlib.Path(bag)) as reader:
        conns = [c for c in reader.connections if c.topic.lstrip("/") in out]
        for conn, _, raw in reader.messages(connections=conns):
            out[conn.topic.lstrip("/")].append(store.deserialize_cdr(raw, conn.msgtype))
    for msgs in out.values():
        msgs.sort(key=lambda m: stamp(m.header.stamp))
    return out


class Holds:
    """Entries into HOLD_ZERO and cycles held, from the controller's own states."""

    def __init__(self):
        self.running_seen, self.holding = False, False

    def window(self, states):
        """Return ``(entries, cycles held)`` in ``states`` (in stamp order)."""
        from omni_polar_msgs.msg import ControllerState

        entries = held = 0
        for m in states:
            if m.status == ControllerState.STATUS_RUNNING:
                self.running_seen, self.holding = True, False
            elif m.status == ControllerState.STATUS_HOLD_ZERO and self.running_seen:
                entries += not self.holding
                held += 1
                self.holding = True
        return entries, held


def windows(records, marks):
    """Return one row per window ``marks[k-1] .. marks[k]`` (wall times [s], with RSS, bag).

    ``marks`` is ``[(t_wall, t_min, rss, bag_mb), ...]``, the first the start.
    """
    ws, cs = records["wheel_states"], records["controller_state"]
    t_ws = [stamp(m.header.stamp) for m in ws]
    t_cs = [stamp(m.header.stamp) for m in cs]
    holds, rows = Holds(), []
    for (t_a, *_), (t_b, t_min, rss, bag) in zip(marks, marks[1:]):
        w = ws[bisect.bisect_left(t_ws, t_a):bisect.bisect_left(t_ws, t_b)]
        c = cs[bisect.bisect_left(t_cs, t_a):bisect.bisect_left(t_cs, t_b)]
        lat = [m.answer_latency for m in w if math.isfinite(m.answer_latency)]
        entries, held = holds.window(c)
        rows.append({"t_min": t_min, "rss": rss, "lat50": pct(lat, 0.5),
                     "lat99": pct(lat, 0.99),
                     "missed": (w[-1].missed_samples - w[0].missed_samples) if w else 0,
                     "holds": entries, "held": held, "bag_mb": bag, "heard": len(w)})
    return rows


def run(minutes, window_min, workdir, domain, graph_nice=0):
    """Run the soak; return ``(rows, process names, bringup's exit)``."""
    from rosproc import executable, start, stop, wait_for

    bag = workdir / "bag"
    log = workdir / "bringup.log"
    # A robot PC gives its control processes priority; on a shared machine so can this.
    prefix = [shutil.which("nice"), "-n", str(graph_nice)] if graph_nice else []
    cmd = [*prefix, executable("bringup"), "--sim", "--record", bag, "--status-period", "0"]
    proc = start(cmd, domain, log_path=log)
    try:
        # bringup says when every node is up and the recorder runs; the run is timed from there.
        if not wait_for(lambda: "bringup: running" in log.read_text(errors="replace"), 90.0):
            raise RuntimeError(f"the graph never ran; bringup's log ends:\n"
                               f"{log.read_text(errors='replace')[-3000:]}")
        time.sleep(2.0)  # the soft start
        names = process_names(proc.pid)
        t0 = time.monotonic()
        marks = [(time.time(), 0.0, None, 0.0)]
        for k in range(1, round(minutes / window_min) + 1):
            time.sleep(max(0.0, t0 + k * window_min * 60.0 - time.monotonic()))
            rss = {pid: rss_mb(pid) for pid in names}
            marks.append((time.time(), k * window_min, rss, dir_mb(bag)))
            print(f"# {k * window_min:.1f} min: bag {marks[-1][3]:.0f} MB, RSS "
                  + ", ".join(f"{names[p]} {v:.0f}" for p, v in rss.items()), flush=True)
        code = stop(proc, timeout=60.0)  # SIGINT: the nodes stop, the recorder closes the bag
    finally:
        stop(proc)
    return windows(read_records(bag), marks), names, code


def table(rows, names):
    pids = list(names)
    head = " | ".join(f"RSS {names[p]} [MB]" for p in pids)
    lines = [f"| window end [min] | {head} | latency p50 / p99 [ms] | missed | holds (cycles) "
             "| bag [MB] | wheel states recorded |",
             "|" + "---|" * (6 + len(pids))]
    for r in rows:
        rss = " | ".join(f"{r['rss'][p]:.1f}" for p in pids)
        lines.append(f"| {r['t_min']:.1f} | {rss} | {r['lat50'] * 1e3:.2f} / "
                     f"{r['lat99'] * 1e3:.2f} | {r['missed']} | {r['holds']} ({r['held']}) "
                     f"| {r['bag_mb']:.1f} | {r['heard']} |")
    return "\n".join(lines)


def verdict(rows, names, from_min=5.0):
    """Return the target figures: RSS growth per process, p99 ratio, holds."""
    base = min((r for r in rows if r["t_min"] >= from_min - 1e-9), key=lambda r: r["t_min"],
               default=rows[0])
    growth = {names[p]: rows[-1]["rss"][p] - base["rss"][p] for p in names}
    return {"growth": growth, "from_min": base["t_min"],
            "p99_ratio": rows[-1]["lat99"] / rows[0]["lat99"],
            "holds": sum(r["holds"] for r in rows)}


def summary(v):
    worst = max(v["growth"].values())
    ok = (worst <= 10.0, abs(v["p99_ratio"] - 1.0) <= 0.2, v["holds"] == 0)
    return (f"RSS growth from minute {v['from_min']:.1f} to the end: "
            + ", ".join(f"{n} {g:+.1f} MB" for n, g in v["growth"].items())
            + f" (worst {worst:+.1f} MB, {'met' if ok[0] else 'NOT met'}); last window's p99 "
            f"/ first's = {v['p99_ratio']:.2f} ({'met' if ok[1] else 'NOT met'}); holds "
            f"{v['holds']} ({'met' if ok[2] else 'NOT met'}).")


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=30.0, help="length of the run [min]")
    p.add_argument("--window", type=float, default=5.0, help="length of a window [min]")
    p.add_argument("--graph-nice", type=int, default=0, metavar="N",
                   help="run bringup (and so its children) at nice N (< 0 needs root)")
    p.add_argument("--domain", type=int, default=120, help="ROS_DOMAIN_ID of the run")
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if not 0 < args.window <= args.minutes:
        p.error(f"--window must be in (0, --minutes]; got {args.window}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmp:
        rows, names, code = run(args.minutes, args.window, pathlib.Path(tmp),
                                args.domain, args.graph_nice)
    load1 = os.getloadavg()
    text = table(rows, names)
    line = summary(verdict(rows, names))
    print(f"\n{text}\n\n{line}\nbringup exited {code}")
    if not args.no_doc and code == 0:
        from tools.results_doc import write_section

        body = "\n".join([
            "## Soak: the sim graph for a long run, recording", "",
            "Written by `benchmarks/bench_soak.py` (do not edit by hand; run it again). "
            f"{os.cpu_count()} cores, `bringup --sim --record` for {args.minutes:g} min "
            f"(the shipped sim config: platform law, robot ellipse, 100 Hz, sample-triggered), "
            f"windows of {args.window:g} min, the graph at nice {args.graph_nice}; "
            f"load average {load0[0]:.2f} before, "
            f"{load1[0]:.2f} after (other work shares these machines). " + TARGETS,
            "", text, "", line])
        print(f"wrote section soak of {write_section(REPO / 'docs' / 'results.md', 'soak', body)}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
