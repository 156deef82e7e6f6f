"""Time the single-process sample path: counter read to DAC write, the graph's code.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_path.py [--doc LABEL] [--stages]

The four nodes of ``bringup --single-process`` in this process, wired as it
wires them (`omni_polar_control.cli.bringup_single.link_direct`), on
config/sim.yaml (sim backend, platform law). No executor runs the hardware
timer: each 10 ms this script calls the hardware cycle, then runs the
trajectory's tick and delivers the reference (the controller's subscription),
as the trajectory ticks between samples in the graph, and calls the backend's
idle work at its phase, as the node's timers do (the next read's instant is
this loop's: `HardwareNode._next_read`). The figure is the time from the start
of the cycle (the reading's stamp) to the end of the DAC write answering it,
the path the graph's ``answer_latency`` measures without the executor's
wake-up and with no other process on the cores. Two waits between cycles:
``sleep`` (the graph's: caches go cold in between) and ``busy`` (they stay
warm: the code's own cost).

``--stages`` also prints the median inclusive time of the path's pieces
(wrapped, so each carries about 1 us of the wrapper). ``--doc LABEL`` writes
the figures into section `SECTION` of docs/results.md as the row ``LABEL``,
keeping the rows of other labels; with ``PYTHONPATH`` at another checkout it
measures that code (its commit is in the row).
"""

import argparse
import collections
import os
import pathlib
import subprocess
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # nothing leaves the machine
REPO = pathlib.Path(__file__).resolve().parent.parent
SECTION = "sample-path-cost"
PERIOD_S = 0.01
HEAD = ("| code | commit | Python | sleep p50 / p90 [us] | busy p50 / p90 [us] "
        "| host probe [us] |")


def build(domain):
    """Return the four nodes, linked and active, in a context of their own."""
    sys.path.append(str(REPO / "test"))  # last, as below
    from rosproc import linked_nodes

    ctx, ex, hw, _, traj, ctl = linked_nodes(domain, REPO / "config/sim.yaml")
    return ctx, ex, hw, traj, ctl


def run(nodes, cycles, busy, warm=300):
    """Return the cycle-start → write times [us] of ``cycles`` cycles after ``warm``."""
    _, ex, hw, traj, _ = nodes
    written = []
    write = hw._write

    def timed_write(cmd):
        write(cmd)
        written.append(time.perf_counter())

    hw._write = timed_write
    idle = getattr(hw, "_idle", None)
    phase = getattr(sys.modules[type(hw).__module__], "IDLE_PHASE", 0.0)
    out = []
    t_next = time.monotonic()
    if hasattr(hw, "_next_read"):  # the next read is this loop's, not the (idle) timer's
        hw._next_read = lambda: t_next + PERIOD_S if hw._writes.quiet() else None
    try:
        for k in range(warm + cycles):
            _wait(t_next, busy)
            n = len(written)
            start = time.perf_counter()
            hw._cycle_inner()
            if k >= warm and len(written) > n:
                out.append((written[-1] - start) * 1e6)
            hw.run_later()
            # Between samples, as the trajectory ticks in the graph (after the answer).
            traj.tick()
            for _ in range(3):
                ex.spin_once(timeout_sec=0)  # the reference reaches the controller
            if idle is not None:  # code before the idle call had none
                _wait(t_next + phase * PERIOD_S, busy)
                idle()
            t_next += PERIOD_S
    finally:
        hw._write = write
    return sorted(out)


def _wait(until, busy):
    if busy:
        while time.monotonic() < until:
            pass
    else:
        time.sleep(max(0.0, until - time.monotonic()))


def stages(nodes, cycles):
    """Print the median inclusive time of the path's pieces over ``cycles`` busy cycles."""
    from omni_polar_control.nodes import conversions as conv

    _, _, hw, _, ctl = nodes
    times = collections.defaultdict(list)
    restore = []

    def wrap(obj, name, label):
        fn = getattr(obj, name)

        def timed(*a, **k):
            s = time.perf_counter()
            r = fn(*a, **k)
            times[label].append(time.perf_counter() - s)
            return r

        setattr(obj, name, timed)
        restore.append((obj, name, fn))

    wrap(hw.backend, "read_counts", "backend read")
    wrap(hw.decoder, "update", "counter decoding")
    wrap(conv, "polar_pose_msg", "pose message")
    wrap(ctl.supervisor.controller, "step", "law step")
    wrap(conv, "wheel_voltages_msg", "command message")
    wrap(hw._writes, "on_command", "command gate")
    wrap(hw.backend, "write_outputs", "backend write")
    total = run(nodes, cycles, busy=True, warm=50)
    for obj, name, fn in reversed(restore):
        setattr(obj, name, fn)
    print(f"{'whole path':18s} {total[len(total) // 2]:7.1f} us")
    for label, v in times.items():
        v = sorted(v)
        print(f"{label:18s} {v[len(v) // 2] * 1e6:7.1f} us")


def pct(v, q):
    return v[min(len(v) - 1, int(q * len(v)))]


def write_doc(label, row):
    """Put ``row`` into section `SECTION` of docs/results.md, keeping other labels' rows."""
    sys.path.insert(0, str(REPO))
    from tools.results_doc import write_labelled_row

    return write_labelled_row(
        REPO / "docs" / "results.md", SECTION, "## Cost of the single-process sample path",
        "Written by `benchmarks/bench_path.py --doc LABEL` (do not edit by hand). The "
        "nodes of `bringup --single-process` on config/sim.yaml in one process, the "
        "hardware cycle called every 10 ms: time from the cycle's start (the reading's "
        "stamp) to the end of the DAC write answering it, 1500 cycles; `sleep` between "
        "cycles as the graph does, `busy` waiting (warm caches). Host probe: "
        "`tools/host_probe.py` before / after (these cores are shared; the same code ran "
        "up to 2x slower at times): compare rows at like probes.", HEAD, label, row)


def main(argv=None):
    """Time the path, print the figures, write the section with ``--doc``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cycles", type=int, default=1500, help="timed cycles per wait kind")
    p.add_argument("--stages", action="store_true", help="also time the path's pieces")
    p.add_argument("--doc", metavar="LABEL", default=None,
                   help="write the figures into docs/results.md as the row LABEL")
    cli = p.parse_args(argv)
    import rclpy

    import omni_polar_control

    sys.path.append(str(REPO))  # last: with PYTHONPATH at another checkout, its code is measured
    from tools.host_probe import host_probe_us

    nodes = build(domain=int(os.environ.get("ROS_DOMAIN_ID", "87")))
    probe = [host_probe_us()]
    try:
        figs = {}
        for busy in (False, True):
            v = run(nodes, cli.cycles, busy)
            figs[busy] = (pct(v, 0.5), pct(v, 0.9))
            print(f"{'busy' if busy else 'sleep'}: cycle start -> DAC write p50 "
                  f"{figs[busy][0]:.0f} us, p90 {figs[busy][1]:.0f} us ({len(v)} cycles)")
        probe.append(host_probe_us())
        print(f"host probe (tools/host_probe.py) before / after: {probe[0]:.0f} / "
              f"{probe[1]:.0f} us")
        if cli.stages:
            stages(nodes, cli.cycles)
    finally:
        ctx, _, hw, _, _ = nodes
        hw.trigger_deactivate()
        rclpy.try_shutdown(context=ctx)
    if cli.doc is not None:
        src = pathlib.Path(omni_polar_control.__file__).resolve().parent.parent
        commit = subprocess.run(["git", "-C", str(src), "rev-parse", "--short", "HEAD"],
                                capture_output=True, text=True).stdout.strip() or "-"
        py = ".".join(map(str, sys.version_info[:3]))
        row = (f"| {cli.doc} | {commit} | {py} | {figs[False][0]:.0f} / {figs[False][1]:.0f} | "
               f"{figs[True][0]:.0f} / {figs[True][1]:.0f} | {probe[0]:.0f} / {probe[1]:.0f} |")
        print(f"wrote {write_doc(cli.doc, row)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
