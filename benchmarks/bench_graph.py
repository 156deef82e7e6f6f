"""Benchmark the whole graph on the sim backend: loop timing, latency, CPU.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_graph.py [--seconds 20]

Four runs, one after another: controller_node at 100 and 200 Hz, the graph
as separate processes and with ``--single-process``. Each is ``bringup
--sim --duration N -p controller_node:rate_hz:=R -p
hardware_node:write_log_path:=FILE``; the hardware node stays at its 100 Hz
(config/sim.yaml), as on the robot. An in-process `rosproc.Listener` in
this script records ``wheel_states``, ``polar_pose``, ``controller_state``
and ``wheel_voltage_cmd``. Figures are taken over a window that starts 2 s
after the controller first reports RUNNING (soft start done) and ends 1 s
before bringup stops by itself.

Columns
-------
rate
    Controller cycles per second: Δ``controller_state.cycle`` / Δheader stamp.
period p50/p99/max
    Differences of consecutive ``controller_state`` header stamps (the start
    of each control cycle, node clock); pairs where the listener missed a
    message (cycle jumps by more than 1) are left out, so DDS delivery to
    this script does not enter.
overruns
    Increase of ``controller_state.overruns`` over the window (a cycle that
    started more than 1.5 periods after the previous one, or whose compute
    took longer than a period).
latency p50/p99
    Age of the counter reading that each DAC write is based on, for every
    write in the window::

        t_write − t_read

    ``t_write``: the hardware node's write-log time of the DAC write (wall
    clock, taken right after the write). The command it applied is found by
    value: the newest ``wheel_voltage_cmd`` stamped before ``t_write`` whose
    three volts equal the written ones within one DAC step (3 mV) — exact,
    not a guess from arrival times; writes that match no command (slew- or
    limit-clipped, or zeros) are not counted. That command's stamp is the
    controller cycle ``t_cycle`` that computed it. The pose that cycle used is
    the newest ``polar_pose`` that had reached this script's listener by
    ``t_cycle`` (a proxy for its arrival at the controller, a subscriber of
    the same publisher; it can be one pose off when the arrival and the tick
    coincide within the delivery jitter). ``t_read`` is that pose's stamp,
    which odometry_node copies from the wheel state: the time the hardware
    node read the counters (``wheel_states.header.stamp``).

    So the number spans: counter read → wheel_states publish → DDS →
    odometry integration → polar_pose → DDS → wait for the next controller
    tick → law → wheel_voltage_cmd → DDS → wait for the next hardware cycle
    → DAC write. The floor is one hardware period: a cycle writes right
    after it reads, so what is computed from its reading can at the
    earliest be written by the next cycle; the figure is quantized by the
    hardware period (10 ms), and the two timer waits dominate it.
    ``pose→cycle`` and ``cycle→write`` are the medians of the two parts.
    Where the waits fall depends on the phase between the hardware and the
    controller timers, which is set when the nodes start: in the
    multi-process graph it differs from run to run (anywhere between about
    one and two hardware periods); a single executor serves the callbacks in
    order, so its phase is steadier.
transport p50
    The latency without the two timer waits: median of (arrival of
    ``polar_pose`` at the listener − its stamp) plus median of (arrival of
    ``wheel_voltage_cmd`` − its stamp): counter read → odometry → two DDS
    hops, and law → one DDS hop, as seen by a subscriber in another
    process. It is what the chain would cost with the timers ideally phased
    (for the single-process graph an upper bound: its own hops stay inside
    the process, the listener's do not).
CPU
    Per process, (utime + stime) from ``/proc/<pid>/stat`` over the window /
    window length, in % of one core. Multi-process: bringup itself (its
    monitor node) and the four nodes; single-process: the one process. The
    listener in this script is not counted (it does load the 2 cores too).
"""

import argparse
import bisect
import os
import pathlib
import statistics
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "test"))

LSB_V = 0.003  # one DAC step in model volts (24 V over 10 V, 14 bits: 2.9 mV)
NODE_NAMES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def cpu_ticks(pid):
    """Return utime + stime of ``pid`` in clock ticks, or None if it is gone."""
    try:
        fields = pathlib.Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])


def label(cmdline):
    for name in NODE_NAMES:
        if name in cmdline:
            return name
    return cmdline.split()[0]


def pct(values, q):
    """Return the ``q`` quantile (0..1) of ``values`` (nearest rank)."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def read_writes(path):
    rows = []
    for line in path.read_text().splitlines():
        f = line.split()
        if len(f) == 7:
            rows.append((float(f[0]), [float(v) for v in f[4:7]]))
    return rows


def run_case(rate, single, seconds, domain, workdir):
    """Run one graph; return a dict of figures."""
    from omni_polar_msgs.msg import ControllerState, PolarPose, WheelState, WheelVoltages
    from rosproc import Listener, children_of, executable, start, stop, wait_for

    tag = f"{int(rate)}Hz_{'single' if single else 'multi'}"
    wlog = workdir / f"writes_{tag}.log"
    cmd = [executable("bringup"), "--sim", "--duration", str(seconds), "--status-period", "0",
           "-p", f"controller_node:rate_hz:={rate}", "-p",
           f"hardware_node:write_log_path:={wlog}"]
    if single:
        cmd.append("--single-process")
    lis = Listener(domain, {"wheel_states": WheelState, "polar_pose": PolarPose,
                            "controller_state": ControllerState,
                            "wheel_voltage_cmd": WheelVoltages})
    # Listener times are monotonic; the stamps and the write log are wall clock.
    offset = time.time() - time.monotonic()
    proc = start(cmd, domain, log_path=workdir / f"bringup_{tag}.log")
    try:
        def running():
            return any(m.status == ControllerState.STATUS_RUNNING
                       for _, m in lis.get("controller_state")[-5:])

        if not wait_for(running, 60.0, interval=0.05):
            raise RuntimeError(f"{tag}: controller never ran; see {workdir}")
        t_run = time.monotonic()
        time.sleep(2.0)
        pids = {proc.pid: "bringup"} if not single else {proc.pid: "single process"}
        if not single:
            pids.update({p: label(c) for p, c in children_of(proc.pid).items()})
        t_a = time.monotonic()
        ticks_a = {p: cpu_ticks(p) for p in pids}
        time.sleep(max(1.0, t_run + seconds - 1.0 - time.monotonic()))
        ticks_b = {p: cpu_ticks(p) for p in pids}
        t_b = time.monotonic()
        code = proc.wait(60)
    finally:
        lis.close()
        stop(proc)
    if code != 0:
        raise RuntimeError(f"{tag}: bringup exited {code}; see {workdir}")
    hz = os.sysconf("SC_CLK_TCK")
    cpu = {name: 100.0 * (ticks_b[p] - ticks_a[p]) / hz / (t_b - t_a)
           for p, name in pids.items() if ticks_a[p] is not None and ticks_b[p] is not None}
    w0, w1 = t_a + offset, t_b + offset
    return dict(tag=tag, rate=rate, single=single, cpu=cpu,
                **loop_figures(lis.get("controller_state"), w0, w1),
                **latency_figures(lis, read_writes(wlog), w0, w1, offset))


def loop_figures(states, w0, w1):
    msgs = [m for _, m in states if w0 <= stamp(m) <= w1]
    periods = [stamp(b) - stamp(a) for a, b in zip(msgs, msgs[1:]) if b.cycle == a.cycle + 1]
    missed = sum(b.cycle - a.cycle - 1 for a, b in zip(msgs, msgs[1:]))
    return dict(
        achieved=(msgs[-1].cycle - msgs[0].cycle) / (stamp(msgs[-1]) - stamp(msgs[0])),
        p50=pct(periods, 0.5), p99=pct(periods, 0.99), pmax=max(periods),
        overruns=msgs[-1].overruns - msgs[0].overruns, total_overruns=msgs[-1].overruns,
        missed=missed, cycles=msgs[-1].cycle - msgs[0].cycle)


def latency_figures(lis, writes, w0, w1, offset):
    cmds = sorted(((stamp(m), list(m.voltage)) for _, m in lis.get("wheel_voltage_cmd")),
                  key=lambda c: c[0])
    cmd_t = [c[0] for c in cmds]
    poses = [(t + offset, stamp(m)) for t, m in lis.get("polar_pose")]  # (arrival, read)
    pose_arrival = [p[0] for p in poses]
    total, to_cycle, to_write = [], [], []
    considered = ambiguous = 0
    for t_w, volts in writes:
        if not w0 <= t_w <= w1:
            continue
        considered += 1
        if max(abs(v) for v in volts) == 0.0:
            continue
        i = bisect.bisect_left(cmd_t, t_w) - 1
        hits = [j for j in range(i, max(-1, i - 6), -1)
                if max(abs(a - b) for a, b in zip(cmds[j][1], volts)) <= LSB_V]
        if not hits:
            continue
        # Two commands that both match: the newer is taken (counted, reported).
        ambiguous += len(hits) > 1
        t_c = cmds[hits[0]][0]
        k = bisect.bisect_right(pose_arrival, t_c) - 1
        if k < 0:
            continue
        t_read = poses[k][1]
        total.append(t_w - t_read)
        to_cycle.append(t_c - t_read)
        to_write.append(t_w - t_c)
    # Transport alone (no timer waits): read → pose at the listener, and
    # cycle → command at the listener (the listener stands in for the nodes).
    read_to_pose = [a - r for a, r in poses if w0 <= r <= w1]
    cmd_arrival = [t + offset - stamp(m) for t, m in lis.get("wheel_voltage_cmd")
                   if w0 <= stamp(m) <= w1]
    return dict(lat50=pct(total, 0.5), lat99=pct(total, 0.99), matched=len(total),
                writes=considered, ambiguous=ambiguous, to_cycle=statistics.median(to_cycle),
                to_write=statistics.median(to_write),
                transport=statistics.median(read_to_pose) + statistics.median(cmd_arrival))


def table(results):
    ms = 1e3
    lines = ["| graph | rate set | rate achieved | period p50 / p99 / max [ms] | overruns "
             "(window / total) | latency p50 / p99 [ms] | pose→cycle / cycle→write p50 [ms] "
             "| transport p50 [ms] | CPU [% of a core] |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in results:
        cpu = ", ".join(f"{n} {v:.0f}" for n, v in r["cpu"].items())
        cpu += f"; sum {sum(r['cpu'].values()):.0f}" if len(r["cpu"]) > 1 else ""
        lines.append(
            f"| {'single process' if r['single'] else 'multi-process'} | {r['rate']:.0f} Hz "
            f"| {r['achieved']:.1f} Hz | {r['p50'] * ms:.2f} / {r['p99'] * ms:.2f} / "
            f"{r['pmax'] * ms:.2f} | {r['overruns']} / {r['total_overruns']} "
            f"| {r['lat50'] * ms:.1f} / {r['lat99'] * ms:.1f} "
            f"| {r['to_cycle'] * ms:.1f} / {r['to_write'] * ms:.1f} "
            f"| {r['transport'] * ms:.1f} | {cpu} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0,
                   help="--duration of each run [s] (4 runs + start-up each)")
    p.add_argument("--rates", type=float, nargs="+", default=[100.0, 200.0])
    args = p.parse_args(argv)
    if args.seconds < 6:
        p.error("--seconds must be >= 6 (2 s settle + 1 s tail + a window)")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    results = []
    domains = iter((87, 88, 89, 80, 81, 82, 83, 84))
    with tempfile.TemporaryDirectory(prefix="bench_graph_") as tmp:
        for single in (False, True):
            for rate in args.rates:
                t0 = time.monotonic()
                r = run_case(rate, single, args.seconds, next(domains), pathlib.Path(tmp))
                print(f"# {r['tag']}: {time.monotonic() - t0:.0f} s wall; "
                      f"{r['cycles']} cycles, {r['missed']} controller_state missed by the "
                      f"listener; latency from {r['matched']} of {r['writes']} writes "
                      f"({r['ambiguous']} matched two commands)",
                      flush=True)
                results.append(r)
    print()
    print(f"Sim backend, hardware node 100 Hz, {os.cpu_count()} cores, "
          f"{args.seconds:.0f} s runs (window: from 2 s after RUNNING to 1 s before stop).")
    print()
    print(table(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
