"""Benchmark the hardware node: loop rate and period jitter, and one pio cycle.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_hw.py [--seconds 5]

For 100, 200 and 500 Hz the node runs as a child (sim backend, commands
flowing at 50 Hz) and this script records ``wheel_states``; the periods are
the differences of the header stamps (the time the node read the counters),
so DDS delivery jitter does not enter. The pio figure is the time of one
``read_counts`` + ``write_outputs`` against the emulated register file
(pure Python emulation: an upper bound of the Python-side cost; on the
robot each port access is a /dev/port system call of about a microsecond).
"""

import argparse
import os
import pathlib
import statistics
import sys
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(1, str(REPO / "test"))


def node_jitter(rate, seconds, domain=69):
    from test_hw_node import Commander

    from omni_polar_msgs.msg import WheelState
    from rosproc import Listener, start, stop, wait_for

    lis = Listener(domain, {"wheel_states": WheelState})
    cmd = [sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
           "--params-file", str(REPO / "config" / "sim.yaml"), "-p", f"rate_hz:={rate}"]
    proc = start(cmd, domain, log_path=os.path.join(tempfile.gettempdir(), f"bench_hw_{rate}.log"),
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    try:
        wait_for(lambda: len(lis.get("wheel_states")) > 10, 15.0)
        com = Commander(lis.node, (6.0, -3.0, 1.5))
        time.sleep(0.5)
        n0 = len(lis.get("wheel_states"))
        time.sleep(seconds)
        recs = lis.get("wheel_states")[n0:]
        com.stop()
    finally:
        stop(proc)
        lis.close()
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in recs]
    cycles = [m.cycle for _, m in recs]
    per = [b - a for a, b in zip(stamps, stamps[1:])]
    period = 1.0 / rate
    err = sorted(abs(p - period) for p in per)
    lost = (cycles[-1] - cycles[0] + 1) - len(cycles)
    return {
        "achieved_hz": (cycles[-1] - cycles[0]) / (stamps[-1] - stamps[0]),
        "p50_ms": statistics.median(per) * 1e3,
        "p99_err_ms": err[int(0.99 * (len(err) - 1))] * 1e3,
        "max_ms": max(per) * 1e3,
        "overruns": sum(1 for p in per if p > 2 * period),
        "lost_msgs": lost,
        "n": len(per),
    }


def pio_cycle(n=2000):
    from omni_polar_hw.backends.pio import PioBackend, PioConfig
    from omni_polar_hw.emulation.registers import DioCardEmulator, PioDaEmulator, PortBus
    from omni_polar_hw.outputs import OutputStage

    bus = PortBus()
    bus.map(0xD000, DioCardEmulator())
    bus.map(0xD100, PioDaEmulator())
    be = PioBackend(PioConfig(dio_base=0xD000, da_base=0xD100), io=bus)
    be.open()
    cmd = OutputStage().encode([5.0, -5.0, 1.0])
    times = []
    for _ in range(n):
        a0 = bus.accesses
        t = time.perf_counter()
        be.read_counts()
        be.write_outputs(cmd)
        times.append(time.perf_counter() - t)
        accesses = bus.accesses - a0
    times.sort()
    return {"median_us": times[n // 2] * 1e6, "p99_us": times[int(0.99 * n)] * 1e6,
            "port_accesses": accesses}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0)
    args = ap.parse_args()
    p = pio_cycle()
    print(f"pio read+write cycle (emulated registers): median {p['median_us']:.1f} us, "
          f"p99 {p['p99_us']:.1f} us, {p['port_accesses']} port accesses")
    print("rate_hz achieved_hz period_p50_ms |err|_p99_ms period_max_ms overruns lost n")
    for rate in (100, 200, 500):
        r = node_jitter(rate, args.seconds)
        print(f"{rate:7d} {r['achieved_hz']:11.2f} {r['p50_ms']:13.3f} {r['p99_err_ms']:11.3f} "
              f"{r['max_ms']:13.3f} {r['overruns']:8d} {r['lost_msgs']:4d} {r['n']}")


if __name__ == "__main__":
    main()
