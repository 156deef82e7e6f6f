"""Benchmark the graph's sample-to-voltage latency: free-running vs sample-triggered.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_graph.py            # 60 s runs (~20 min)
    python benchmarks/bench_graph.py --seconds 10 --rates 100        # a quick look

One ``bringup --sim`` run per case, one after another: hardware and controller
node at the same rate (100 and 200 Hz), the graph as bringup runs it
(``multi``: three processes, the odometry in the hardware's), with
``--separate-odometry`` (``four``: every node a process, one DDS hop more)
and with ``--single-process`` (``single``), the ``sim`` backend and the ``serial`` backend
against `omni_polar_hw.emulation.board.BoardEmulator` on a pseudo-terminal
(in a process of its own, so this script's listener never holds its GIL; it
answers at once, with no line-rate delay;
the trajectory then regulates at the start pose, as the board's "wheels" are
no robot), each with ``sync`` = ``free_running`` and ``sample_triggered`` on
both nodes. An in-process `rosproc.Listener` records ``wheel_states``,
``controller_state`` and ``wheel_voltage_cmd``; the window starts 2 s after
the controller first reports RUNNING and ends 1 s before bringup stops.

Columns
-------
latency p50 / p99
    The hardware node's own measurement, ``WheelState.answer_latency`` over the
    window: monotonic time of the counter latch → the outputs taking the first
    command answering that reading (``reading_cycle``). Each backend says where
    in its read and its write these instants are (``latch_fraction``,
    ``apply_fraction``): the sim at the start of both (its plant is sampled,
    and takes the voltage, at the instant the call reads its clock), the
    serial board half-way through each request (it acts on arrival, then
    answers).
log check p50
    The same from outside the node: the write log's wall time of each DAC
    write (``write_log_path``) minus the ``reading_stamp`` of the command it
    wrote (matched by value within one DAC step; first write of each reading).
board check p50
    Serial, sample-triggered: the emulated board's own clock
    (`BoardEmulator.journal`) from each counter latch to the next outputs set
    (the answer, before the next latch): the instants themselves, where the
    node can only take half of each round trip.
answered
    Readings whose own answer was written, % of hardware cycles.
missed / stale
    Missed samples (no answer written within 1.5 periods; the DAC held) and
    commands not written for answering an older reading, % of cycles / count.
overruns
    ``controller_state.overruns`` and the hardware's ``FAULT_OVERRUN`` cycles
    over the window, % of the controller's / hardware's cycles.
CPU
    (utime + stime) of bringup and its children over the window, % of a core.
host probe
    `tools.host_probe.host_probe_us` right before / after the run: 3 ms of a fixed
    pure-Python workload, how fast these shared cores ran Python at those instants
    (it flips between about 190 and 320-450 us within seconds here).
steal
    The share of all CPU time over the window that the hypervisor gave other
    guests (`host_times`, /proc/stat's steal column).

The listener's threads run at nice 19 (``--listener-nice``): they hear each
sample's messages at the instants the graph works on them, and on two cores
would take one from the path they measure.

Writes its section ``graph-latency`` of docs/results.md (`tools/results_doc.py`)
unless ``--no-doc``.
"""

import argparse
import bisect
import contextlib
import math
import os
import pathlib
import signal
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

from tools.host_probe import host_probe_us  # noqa: E402 - after the path it needs

LSB_V = 0.003  # one DAC step in model volts (48 V over 14 bits: 2.9 mV)
TARGETS = ("Done when: multi-process p50 <= 2 ms, p99 <= 5 ms, overruns <= 0.1 % of "
           "cycles; single process p50 <= 0.5 ms, p99 <= 2 ms.")


def stamp(s):
    return s.sec + s.nanosec * 1e-9


def pct(values, q):
    """Return the ``q`` quantile (0..1) of ``values`` (nearest rank), NaN if empty."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))] if s else math.nan


def host_times():
    """Return ``(steal, total)`` jiffies of all CPUs (/proc/stat), or None off Linux.

    Steal: time a virtual CPU was ready to run but its hypervisor ran another
    guest: the machine's share of these shared cores that this one did not get.
    """
    try:
        fields = [int(v) for v in pathlib.Path("/proc/stat").read_text().split("\n", 1)[0]
                  .split()[1:9]]
    except (OSError, ValueError):
        return None
    return fields[7], sum(fields)  # user nice system idle iowait irq softirq steal


def steal_percent(a, b):
    """Return the % of CPU time stolen between two `host_times` readings (nan: unknown)."""
    if a is None or b is None or b[1] <= a[1]:
        return math.nan
    return 100.0 * (b[0] - a[0]) / (b[1] - a[1])


def cpu_ticks(pid):
    try:
        fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])




BOARD = """
import signal, sys, time
sys.path.insert(0, sys.argv[1])
from omni_polar_hw.emulation.board import BoardEmulator
board = BoardEmulator(counts_per_code_s=10.0)
board.journal = []
board.start()
print(board.port, flush=True)

def done(*a):
    offset = time.time() - time.monotonic()  # the journal's monotonic times as wall time
    with open(sys.argv[2], "w") as f:
        f.writelines(f"{t + offset:.7f} {k}\\n" for t, k in list(board.journal))
    sys.exit(0)

signal.signal(signal.SIGTERM, done)
while True:
    time.sleep(1.0)
"""


def start_board(journal):
    """Start the emulated board in its own process; return ``(process, tty path)``.

    At SIGTERM it writes its journal to ``journal``: wall time and type of each
    counter latch and outputs set (`BoardEmulator.journal`).
    """
    import subprocess

    proc = subprocess.Popen([sys.executable, "-c", BOARD, str(REPO), str(journal)],
                            stdout=subprocess.PIPE, text=True, start_new_session=True)
    return proc, proc.stdout.readline().strip()


def board_check(path, t_a, t_b):
    """Return, per counter latch in [t_a, t_b], the time to the board's next outputs set.

    The board's own clock (`BoardEmulator.journal`), for the sample-triggered
    runs: the next SET_OUTPUTS after a GET_COUNTS, if it comes before the next
    GET_COUNTS, answers that reading (a stop would too: none in these runs).
    """
    from omni_polar_hw.backends.protocol import MsgType

    try:
        rows = [line.split() for line in pathlib.Path(path).read_text().splitlines()]
    except OSError:
        return []
    events = [(float(t), int(k)) for t, k in rows]
    latch, apply = int(MsgType.GET_COUNTS), int(MsgType.SET_OUTPUTS)
    return [t1 - t0 for (t0, k0), (t1, k1) in zip(events, events[1:])
            if k0 == latch and k1 == apply and t_a <= t0 <= t_b]


def bringup_cmd(case, seconds, wlog, port):
    rate = case["rate"]
    cmd = ["--sim", "--duration", str(seconds), "--status-period", "0"]
    for node in ("hardware_node", "controller_node"):
        cmd += ["-p", f"{node}:rate_hz:={rate}", "-p", f"{node}:sync:={case['sync']}"]
    cmd += ["-p", f"hardware_node:write_log_path:={wlog}"]
    for node in ("hardware_node", "odometry_node", "controller_node"):
        cmd += ["-p", f"{node}:executor:={case['executor']}"]
    if case["backend"] == "serial":
        cmd += ["-p", "hardware_node:backend:=serial", "-p", f"hardware_node:serial.port:={port}",
                "-p", "trajectory_node:scenario:=''", "-p", "trajectory_node:mode:=regulation",
                "-p", "trajectory_node:goal:=[0.01, 0.0, 0.0]"]
    if case["wake_us"] >= 0:  # PM QoS, system-wide: one process of the graph asks
        cmd += ["-p", f"hardware_node:cpu_dma_latency_us:={case['wake_us']}"]
    if case["graph"] == "single":
        cmd.append("--single-process")
    elif case["graph"] == "four":
        cmd.append("--separate-odometry")
    return cmd


def run_case(case, seconds, domain, workdir, listener_nice=19):
    """Run one graph; return the case with its figures."""
    from omni_polar_msgs.msg import ControllerState, WheelState, WheelVoltages
    from rosproc import Listener, children_of, executable, read_writes, start, stop, wait_for

    tag = _tag(case)
    wlog = workdir / f"writes_{tag}.log"
    journal = workdir / f"board_{tag}.txt"
    board, port = start_board(journal) if case["backend"] == "serial" else (None, None)
    lis = Listener(domain, {"wheel_states": WheelState, "controller_state": ControllerState,
                            "wheel_voltage_cmd": WheelVoltages})
    quiet_listener(listener_nice)
    probe = [host_probe_us()]
    cmd = [executable("bringup"), *bringup_cmd(case, seconds, wlog, port)]
    proc = start(cmd, domain, log_path=workdir / f"bringup_{tag}.log")
    try:
        def running():
            return any(m.status == ControllerState.STATUS_RUNNING
                       for _, m in lis.get("controller_state")[-5:])

        if not wait_for(running, 60.0, interval=0.05):
            raise RuntimeError(f"{tag}: controller never ran; see {workdir}")
        t_run = time.monotonic()
        time.sleep(2.0)
        pids = {proc.pid: "bringup"}
        pids.update(dict.fromkeys(children_of(proc.pid), "child"))
        t_a, ticks_a, host_a = time.time(), {p: cpu_ticks(p) for p in pids}, host_times()
        time.sleep(max(1.0, t_run + seconds - 1.0 - time.monotonic()))
        t_b, ticks_b, host_b = time.time(), {p: cpu_ticks(p) for p in pids}, host_times()
        code = proc.wait(60)
    finally:
        lis.close()
        stop(proc)
        if board is not None:
            stop(board, sig=signal.SIGTERM)
            board.wait(10)
    if code != 0:
        raise RuntimeError(f"{tag}: bringup exited {code}; see {workdir}")
    probe.append(host_probe_us())
    hz = os.sysconf("SC_CLK_TCK")
    cpu = sum((ticks_b[p] - ticks_a[p]) for p in pids
              if ticks_a[p] is not None and ticks_b[p] is not None) / hz / (t_b - t_a) * 100
    ws = [m for _, m in lis.get("wheel_states") if t_a <= stamp(m.header.stamp) <= t_b]
    cs = [m for _, m in lis.get("controller_state") if t_a <= stamp(m.header.stamp) <= t_b]
    cmds = [m for _, m in lis.get("wheel_voltage_cmd") if m.reading_cycle]
    lat = [m.answer_latency for m in ws if math.isfinite(m.answer_latency)]
    cycles = ws[-1].cycle - ws[0].cycle
    return {**case, "tag": tag, "cpu": cpu, "cycles": cycles, "probe": probe,
            "steal": steal_percent(host_a, host_b),
            "lat50": pct(lat, 0.5), "lat99": pct(lat, 0.99),
            "log50": pct(log_check(cmds, read_writes(wlog), t_a, t_b), 0.5),
            "board50": pct(board_check(journal, t_a, t_b), 0.5)
            if board is not None and case["sync"] == "sample_triggered" else math.nan,
            "answered": 100.0 * len(lat) / max(1, len(ws)),
            "missed": 100.0 * (ws[-1].missed_samples - ws[0].missed_samples) / cycles,
            "stale": ws[-1].stale_commands - ws[0].stale_commands,
            "ctrl_over": 100.0 * (cs[-1].overruns - cs[0].overruns) / max(1, len(cs)),
            "hw_over": 100.0 * sum(1 for m in ws if m.faults & WheelState.FAULT_OVERRUN)
            / max(1, len(ws)), "heard": len(ws)}


def quiet_listener(nice):
    """Put this process's threads but the main one (the listener's) at ``nice``.

    The listener hears each sample's messages at the instants the graph is busy
    with them; on two cores it would take a core from the path it measures. Nice
    is per thread on Linux; the main thread, which starts bringup, keeps its own.
    """
    main = os.getpid()
    for tid in os.listdir("/proc/self/task"):
        if int(tid) != main:
            with contextlib.suppress(OSError):
                os.setpriority(os.PRIO_PROCESS, int(tid), nice)


def log_check(cmds, writes, t_a, t_b):
    """Return write time - reading stamp for the first write of each reading's answer."""
    cmds = sorted(cmds, key=lambda m: stamp(m.header.stamp))
    t_cmd = [stamp(m.header.stamp) for m in cmds]
    out, seen = [], set()
    for t_w, volts in writes:
        if not t_a <= t_w <= t_b:
            continue
        i = bisect.bisect_right(t_cmd, t_w) - 1
        for j in range(i, max(-1, i - 4), -1):  # the newest command before the write
            c = cmds[j]
            if max(abs(a - b) for a, b in zip(c.voltage, volts)) <= LSB_V:
                if c.reading_cycle not in seen:
                    seen.add(c.reading_cycle)
                    out.append(t_w - stamp(c.reading_stamp))
                break
    return out


def _tag(case):
    """Return the case's name in file names and the progress lines."""
    return "_".join(str(case[k]) for k in ("backend", "graph", "rate", "sync", "wake_us"))


def _graph(case):
    return case["graph"] + (f", wake {case['wake_us']} us" if case["wake_us"] >= 0 else "")


def table(results):
    lines = ["| backend | graph | rate | sync | latency p50 / p99 [ms] | log check p50 [ms] "
             "| board check p50 [ms] | answered [%] | missed [%] / stale "
             "| overruns ctrl / hw [%] | CPU [% core] | host probe [us] | steal [%] |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        board = r.get("board50", math.nan)
        board = f"{board * 1e3:.2f}" if math.isfinite(board) else "-"
        lines.append(
            f"| {r['backend']} | {_graph(r)} | {r['rate']:.0f} Hz | {r['sync']} "
            f"| {r['lat50'] * 1e3:.2f} / {r['lat99'] * 1e3:.2f} | {r['log50'] * 1e3:.2f} "
            f"| {board} "
            f"| {r['answered']:.1f} | {r['missed']:.2f} / {r['stale']} "
            f"| {r['ctrl_over']:.2f} / {r['hw_over']:.2f} | {r['cpu']:.0f} "
            f"| {r['probe'][0]:.0f} / {r['probe'][1]:.0f} | {r.get('steal', math.nan):.1f} |")
    return "\n".join(lines)


def doc_section(results, args, load):
    title = "Graph latency: counter latch to outputs set" if args.section == "graph-latency" \
        else f"Graph latency: counter latch to outputs set ({args.section})"
    return "\n".join([
        f"## {title}",
        "",
        "Written by `benchmarks/bench_graph.py` (do not edit by hand; run it again). "
        f"{os.cpu_count()} cores, {args.seconds:.0f} s runs (window: 2 s after RUNNING "
        f"to 1 s before the stop), load average {load[0]:.2f} before and {load[1]:.2f} "
        "after (other work shares these machines). Hardware and controller node at the "
        "rate shown; `sync` on both. Graph `multi`: bringup's three processes (the odometry "
        "in the hardware's); `four`: `--separate-odometry`; `single`: `--single-process`. "
        "The serial backend talks to the emulated board on a "
        "pseudo-terminal (no line-rate delay) and regulates at the start pose. Latency: "
        "the hardware node's `answer_latency` (counter latch to the outputs taking the first "
        "command answering that reading); log check: the write log's time of that write "
        "minus the command's `reading_stamp`, seen from outside the node; both instants "
        "are where the backend says (`latch_fraction`, `apply_fraction`): at the start of "
        "the sim's read and write, half-way through each serial request. Board check "
        "(serial, sample-triggered): the emulated board's own clock from a counter latch "
        "to the next outputs set, no half round trip assumed. `wake N us`: "
        "`cpu_dma_latency_us` set to N (a PM QoS request: no CPU idles deeper than it wakes "
        "from in N us). The listener's threads run at nice "
        f"{args.listener_nice} (they hear each sample's messages when the graph is busy with "
        "them). Host probe: 3 ms of a fixed pure-Python workload right before / after the "
        "run (`tools/host_probe.py`): how fast these shared cores ran Python at those "
        "instants (it flips between about 190 and 320-450 us within seconds). Steal: the "
        "share of the machine's CPU time its hypervisor gave other guests over the window "
        "(/proc/stat). " + TARGETS,
        "", table(results)])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="--duration of each run [s]")
    p.add_argument("--rates", type=float, nargs="+", default=[100.0, 200.0])
    p.add_argument("--backends", nargs="+", default=["sim", "serial"],
                   choices=["sim", "serial"])
    p.add_argument("--graphs", nargs="+", default=["multi", "single"],
                   choices=["multi", "four", "single"],
                   help="multi: bringup's three processes; four: --separate-odometry; "
                        "single: --single-process")
    p.add_argument("--modes", nargs="+", default=["free_running", "sample_triggered"],
                   choices=["free_running", "sample_triggered"])
    p.add_argument("--executor", default="events", choices=["events", "single_threaded"],
                   help="the executor parameter of hardware, odometry and controller node")
    p.add_argument("--wake-latency", type=int, nargs="+", default=[-1], metavar="US",
                   help="cpu_dma_latency_us of the hardware node per run (-1: off)")
    p.add_argument("--section", default="graph-latency",
                   help="section of docs/results.md to write (default graph-latency)")
    p.add_argument("--listener-nice", type=int, default=19, metavar="N",
                   help="nice value of the listener's threads (0: as the graph)")
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if args.seconds < 6:
        p.error("--seconds must be >= 6 (2 s settle + 1 s tail + a window)")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    cases = [{"backend": b, "graph": g, "rate": r, "sync": s,
              "executor": args.executor, "wake_us": w}
             for b in args.backends for g in args.graphs for r in args.rates
             for s in args.modes for w in args.wake_latency]
    load0 = os.getloadavg()[0]
    results, failed = [], []
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        for i, case in enumerate(cases):
            t0 = time.monotonic()
            try:
                r = run_case(case, args.seconds, 100 + i, pathlib.Path(tmp), args.listener_nice)
            except RuntimeError as exc:  # one failed graph must not lose the other runs
                print(f"# FAILED {exc}", flush=True)
                log = pathlib.Path(tmp) / f"bringup_{_tag(case)}.log"
                if log.exists():  # its last lines: the workdir goes with this run
                    print("".join(log.read_text(errors="replace").splitlines(True)[-15:]))
                failed.append(case)
                continue
            print(f"# {r['tag']}: {time.monotonic() - t0:.0f} s wall, {r['cycles']} cycles, "
                  f"{r['heard']} wheel states heard, p50 {r['lat50'] * 1e3:.2f} ms, host probe "
                  f"{r['probe'][0]:.0f} / {r['probe'][1]:.0f} us, steal {r['steal']:.1f} %",
                  flush=True)
            results.append(r)
    load = (load0, os.getloadavg()[0])
    print()
    print(table(results))
    if failed:
        print(f"\n{len(failed)} run(s) failed: {', '.join(_tag(c) for c in failed)}; "
              "nothing written")
    if not args.no_doc and not failed:
        from tools.results_doc import write_section

        path = write_section(REPO / "docs" / "results.md", args.section,
                             doc_section(results, args, load))
        print(f"\nwrote section {args.section} of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
