"""Benchmark the demo graph under CPU load: stale inputs, holds, deadline misses.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_load.py             # 60 s under load
    python benchmarks/bench_load.py --cases idle load --seconds 30   # with an idle row

One ``bringup --sim`` (the demo: the robot ellipse at 100 Hz, three processes)
per case. ``load`` adds two busy-loop processes (one per core of a 2-core
machine) and a monitoring process that subscribes to every topic of the
graph and formats every message it gets, as ``ros2 topic echo`` on each
topic would. The window starts 2 s after the controller first reports
RUNNING and lasts ``--seconds``; counted in it, from the graph's own topics:

stale-input events
    ``controller_state`` turning ``FLAG_INPUT_STALE`` on (an input older than
    ``input_timeout_s``: 0 V).
hold entries
    ``controller_state`` leaving RUNNING for a 0 V state (HOLD_ZERO or any
    other status but IDLE and RUNNING).
deadline misses
    ``wheel_states.missed_samples``: readings the hardware got no answer to
    within 1.5 periods (the DAC held); ``stale_commands`` beside them.
controller overruns
    ``controller_state.overruns`` (a skipped reading, or a law step longer
    than the period); the hardware's ``FAULT_OVERRUN`` cycles beside them.
command timeouts
    The hardware's ``timeouts`` (``/diagnostics``): no command for
    ``command_timeout_s``, 0 V written.

``controller_state`` messages lost on the way to this script are counted
from their ``cycle`` numbers: with none lost, the counts above are complete.

Writes its section ``graph-load`` of docs/results.md (`tools/results_doc.py`)
unless ``--no-doc``.
"""

import argparse
import json
import os
import pathlib
import signal
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))
sys.path.insert(0, str(REPO))

DOMAIN = 147
SETTLE_S = 2.0
TARGET = "Done when: 0 hold entries and 0 stale-input events over 60 s with two busy loops."
# The monitoring tool: every topic of the graph, each message formatted (echo's work).
ECHO_ALL = """
import importlib, json, signal, sys, time
import rclpy
from rclpy.qos import QoSProfile, qos_profile_sensor_data
rclpy.init()
node = rclpy.create_node("echo_all")
counts, subs, heard = {}, {}, {"first": None, "last": None}
def on(topic, msg):
    repr(msg)  # what an echo spends: the whole message as text
    counts[topic] = counts.get(topic, 0) + 1
    heard["last"] = time.monotonic()
    heard["first"] = heard["first"] or heard["last"]
def scan():
    for topic, types in node.get_topic_names_and_types():
        if topic in subs or topic in ("/rosout", "/parameter_events"):
            continue
        pkg, _, name = types[0].split("/")
        cls = getattr(importlib.import_module(f"{pkg}.msg"), name)
        qos = qos_profile_sensor_data if topic.endswith("wheel_states") else QoSProfile(depth=10)
        subs[topic] = node.create_subscription(cls, topic, lambda m, t=topic: on(t, m), qos)
run = [True]
signal.signal(signal.SIGTERM, lambda *a: run.__setitem__(0, False))
signal.signal(signal.SIGINT, lambda *a: run.__setitem__(0, False))
next_scan = 0.0
while run[0]:
    if time.monotonic() > next_scan:
        scan()
        next_scan = time.monotonic() + 2.0
    rclpy.spin_once(node, timeout_sec=0.05)
span = heard["last"] - heard["first"] if heard["first"] else 0.0
print(json.dumps({"counts": counts, "span_s": span}), flush=True)
"""


def stamp(s):
    return s.sec + s.nanosec * 1e-9


def count_events(states, running, stale_flag):
    """Return ``(stale-input events, hold entries)`` in a list of ControllerState."""
    stale = holds = 0
    prev = None
    for m in states:
        if prev is not None:
            if m.flags & stale_flag and not prev.flags & stale_flag:
                stale += 1
            if prev.status == running and m.status not in (0, running):
                holds += 1
        prev = m
    return stale, holds


def diag_value(arrays, key, name_part="hardware"):
    """Return the integer ``key`` of the last and first hardware status in ``arrays``."""
    vals = []
    for arr in arrays:
        for st in arr.status:
            if name_part in st.name:
                for kv in st.values:
                    if kv.key == key:
                        vals.append(int(kv.value))
    return (vals[0], vals[-1]) if vals else (0, 0)


def run_case(case, seconds, workdir, controller=None):
    """Run one graph under ``case`` ("idle" or "load"); return its counts.

    ``controller``: the law the controller node runs (None: the one config/sim.yaml selects).
    """
    from diagnostic_msgs.msg import DiagnosticArray

    from omni_polar_msgs.msg import ControllerState, WheelState
    from rosproc import Listener, busy_loops, executable, start, stop, wait_for

    extra = []
    if case == "load":
        extra += busy_loops(str(workdir))
        extra.append(start([sys.executable, "-c", ECHO_ALL], DOMAIN,
                           log_path=workdir / "echo_all.log"))
    lis = Listener(DOMAIN, {"controller_state": ControllerState, "wheel_states": WheelState,
                            "/diagnostics": DiagnosticArray})
    cmd = [executable("bringup"), "--sim", "--status-period", "0", "--duration",
           str(SETTLE_S + seconds + 1.0)]
    if controller is not None:
        cmd += ["-p", f"controller_node:controller:={controller}"]
    proc = start(cmd, DOMAIN, log_path=workdir / f"bringup_{case}.log")
    load0 = os.getloadavg()[0]
    try:
        def running():
            return any(m.status == ControllerState.STATUS_RUNNING
                       for _, m in lis.get("controller_state")[-5:])

        if not wait_for(running, 60.0, interval=0.05):
            raise RuntimeError(f"{case}: controller never ran; see {workdir}")
        t_a = time.time() + SETTLE_S
        code = proc.wait(seconds + 60)
        t_b = t_a + seconds
    finally:
        lis.close()
        stop(proc)
        for p in extra:  # the busy loops killed, the echo asked to print its counts
            stop(p, sig=signal.SIGINT if p is extra[-1] else signal.SIGKILL)
    if code != 0:
        raise RuntimeError(f"{case}: bringup exited {code}; see {workdir}")
    echo = {"counts": {}, "span_s": 0.0}
    if case == "load":
        lines = (workdir / "echo_all.log").read_text().strip().splitlines()
        if lines and lines[-1].startswith("{"):
            echo = json.loads(lines[-1])
    states = [m for _, m in lis.get("controller_state") if t_a <= stamp(m.header.stamp) <= t_b]
    wheels = [m for _, m in lis.get("wheel_states") if t_a <= stamp(m.header.stamp) <= t_b]
    diags = [m for _, m in lis.get("/diagnostics") if t_a <= stamp(m.header.stamp) <= t_b + 1]
    if not states or not wheels:
        raise RuntimeError(f"{case}: nothing heard in the window; see {workdir}")
    stale, holds = count_events(states, ControllerState.STATUS_RUNNING,
                                ControllerState.FLAG_INPUT_STALE)
    t0, t1 = diag_value(diags, "timeouts")
    span = states[-1].cycle - states[0].cycle + 1
    return {"case": case, "controller": controller or "configured", "stale": stale, "holds": holds,
            "missed": wheels[-1].missed_samples - wheels[0].missed_samples,
            "stale_cmds": wheels[-1].stale_commands - wheels[0].stale_commands,
            "ctrl_over": states[-1].overruns - states[0].overruns,
            "hw_over": sum(1 for m in wheels if m.faults & WheelState.FAULT_OVERRUN),
            "timeouts": t1 - t0, "cycles": wheels[-1].cycle - wheels[0].cycle,
            "lost": span - len(states), "load": (load0, os.getloadavg()[0]),
            "echo_rate": sum(echo["counts"].values()) / max(echo["span_s"], 1e-9),
            "echo_topics": len(echo["counts"])}


def table(results):
    lines = ["| case | controller | stale-input events | hold entries "
             "| deadline misses / stale commands | controller overruns / hw overrun cycles "
             "| command timeouts | hw cycles "
             "| echoed [msg/s, topics] | controller_state lost | load avg before / after |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        echo = f"{r['echo_rate']:.0f}, {r['echo_topics']}" if r["echo_topics"] else "-"
        lines.append(
            f"| {r['case']} | {r['controller']} | {r['stale']} | {r['holds']} "
            f"| {r['missed']} / {r['stale_cmds']} "
            f"| {r['ctrl_over']} / {r['hw_over']} | {r['timeouts']} | {r['cycles']} | {echo} "
            f"| {r['lost']} | {r['load'][0]:.2f} / {r['load'][1]:.2f} |")
    return "\n".join(lines)


def doc_section(results, seconds):
    return "\n".join([
        "## The graph under load: stale inputs, holds, deadline misses",
        "",
        "Written by `benchmarks/bench_load.py` (do not edit by hand; run it again). "
        f"{os.cpu_count()} cores; `bringup --sim` (the robot ellipse, 100 Hz, three "
        f"processes: the odometry in the hardware's), {seconds:.0f} s window from 2 s after "
        "RUNNING. `load`: two busy-loop "
        "processes and one process subscribed to every topic of the graph, formatting each "
        "message (an echo of everything). Other work shares these machines: the load average "
        "is the whole machine's. Counted from the graph's own topics (see the script's doc). "
        + TARGET, "", table(results)])


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=60.0, help="window of each run [s]")
    p.add_argument("--cases", nargs="+", default=["load"], choices=["idle", "load"])
    p.add_argument("--controllers", nargs="+", default=[None], metavar="KIND",
                   help="run each case with each of these laws (default: the configured one)")
    p.add_argument("--no-doc", action="store_true", help="do not write docs/results.md")
    args = p.parse_args(argv)
    if args.seconds < 5:
        p.error("--seconds must be >= 5")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_load_") as tmp:
        for case, law in ((c, k) for c in args.cases for k in args.controllers):
            r = run_case(case, args.seconds, pathlib.Path(tmp), law)
            print(f"# {case}, {r['controller']}: {r['cycles']} hardware cycles, "
                  f"{r['stale']} stale-input events, {r['holds']} hold entries", flush=True)
            results.append(r)
    print()
    print(table(results))
    if not args.no_doc:
        from tools.results_doc import write_section

        path = write_section(REPO / "docs" / "results.md", "graph-load",
                             doc_section(results, args.seconds))
        print(f"\nwrote section graph-load of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
