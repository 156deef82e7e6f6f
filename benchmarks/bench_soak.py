"""A long run: the sim graph at 100 Hz, recording, for tens of minutes.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_soak.py               # 30 min (~31 min)
    python benchmarks/bench_soak.py --minutes 2 --window 0.5 --no-doc  # a quick look

One ``bringup --sim --record DIR`` (the shipped sim config: platform law, robot
ellipse, sample-triggered at 100 Hz) runs for ``--minutes``. An in-process
`rosproc.Listener` (its threads at nice 19, as in bench_graph) hears
``wheel_states`` and ``controller_state``; at the end of each window of
``--window`` minutes the script reads, and then forgets, what it heard.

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
import math
import os
import pathlib
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

from bench_graph import pct, quiet_listener, stamp  # noqa: E402 - after the path it needs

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


def take(lis):
    """Return and forget the listener's records ``{topic: [msg, ...]}``."""
    with lis.lock:
        out = {t: [m for _, m in r] for t, r in lis.records.items()}
        for r in lis.records.values():
            r.clear()
    return out


class Holds:
    """Entries into HOLD_ZERO and cycles held, from the controller's own states."""

    def __init__(self):
        self.running_seen, self.holding = False, False

    def window(self, states):
        """Return ``(entries, cycles held)`` in ``states`` (in stamp order)."""
        from omni_polar_msgs.msg import ControllerState

        entries = held = 0
        for m in sorted(states, key=lambda m: stamp(m.header.stamp)):
            if m.status == ControllerState.STATUS_RUNNING:
                self.running_seen, self.holding = True, False
            elif m.status == ControllerState.STATUS_HOLD_ZERO and self.running_seen:
                entries += not self.holding
                held += 1
                self.holding = True
        return entries, held


def window_row(t_min, msgs, holds, rss, bag):
    """Return one window's figures from the messages heard in it."""
    ws = msgs["wheel_states"]
    lat = [m.answer_latency for m in ws if math.isfinite(m.answer_latency)]
    missed = (max(m.missed_samples for m in ws) - min(m.missed_samples for m in ws)) if ws else 0
    entries, held = holds.window(msgs["controller_state"])
    return {"t_min": t_min, "rss": rss, "lat50": pct(lat, 0.5), "lat99": pct(lat, 0.99),
            "missed": missed, "holds": entries, "held": held, "bag_mb": bag,
            "heard": len(ws)}


def run(minutes, window_min, workdir, domain, nice):
    """Run the soak; return ``(rows, process names, recorder exit)``."""
    from omni_polar_msgs.msg import ControllerState, WheelState
    from rosproc import Listener, executable, start, stop, wait_for

    bag = workdir / "bag"
    lis = Listener(domain, {"wheel_states": WheelState, "controller_state": ControllerState})
    quiet_listener(nice)
    cmd = [executable("bringup"), "--sim", "--record", bag, "--duration",
           str(minutes * 60.0 + 5.0), "--status-period", "0"]
    proc = start(cmd, domain, log_path=workdir / "bringup.log")
    rows = []
    try:
        def running():
            return any(m.status == ControllerState.STATUS_RUNNING
                       for _, m in lis.get("controller_state")[-5:])

        if not wait_for(running, 60.0, interval=0.05):
            raise RuntimeError(f"the controller never ran; see {workdir}")
        names = process_names(proc.pid)
        holds, t0 = Holds(), time.monotonic()
        take(lis)  # the start-up is not part of the first window
        for k in range(1, round(minutes / window_min) + 1):
            time.sleep(max(0.0, t0 + k * window_min * 60.0 - time.monotonic()))
            rss = {pid: rss_mb(pid) for pid in names}
            rows.append(window_row(k * window_min, take(lis), holds, rss, dir_mb(bag)))
            r = rows[-1]
            print(f"# {r['t_min']:.1f} min: p50 {r['lat50'] * 1e3:.2f} ms, p99 "
                  f"{r['lat99'] * 1e3:.2f} ms, missed {r['missed']}, holds {r['holds']}, "
                  f"bag {r['bag_mb']:.0f} MB, RSS "
                  + ", ".join(f"{names[p]} {v:.0f}" for p, v in rss.items()), flush=True)
        code = proc.wait(120)
    finally:
        lis.close()
        stop(proc)
    return rows, names, code


def table(rows, names):
    pids = list(names)
    head = " | ".join(f"RSS {names[p]} [MB]" for p in pids)
    lines = [f"| window end [min] | {head} | latency p50 / p99 [ms] | missed | holds (cycles) "
             "| bag [MB] | states heard |",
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
    p.add_argument("--listener-nice", type=int, default=19, metavar="N")
    p.add_argument("--domain", type=int, default=120, help="ROS_DOMAIN_ID of the run")
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if not 0 < args.window <= args.minutes:
        p.error(f"--window must be in (0, --minutes]; got {args.window}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="bench_soak_") as tmp:
        rows, names, code = run(args.minutes, args.window, pathlib.Path(tmp),
                                args.domain, args.listener_nice)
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
            f"windows of {args.window:g} min; load average {load0[0]:.2f} before, "
            f"{load1[0]:.2f} after (other work shares these machines). " + TARGETS,
            "", text, "", line])
        print(f"wrote section soak of {write_section(REPO / 'docs' / 'results.md', 'soak', body)}")
    return 0 if code == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
