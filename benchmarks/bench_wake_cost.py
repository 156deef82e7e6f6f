"""Time a fixed piece of Python after the core idled or spun: the cost of a cold sample.

Run from the repository root (no ROS needed)::

    python benchmarks/bench_wake_cost.py [--cycles N]

The single-process sample path costs more at 100 Hz than at 200 Hz although it
does the same work: on these shared cores Python runs slower right after the
thread slept. This prints the median and p90 time of one fixed workload (a
300-iteration loop of tuple arithmetic and dict stores, about the kind of work
of the path) run once per period after each way of waiting: spinning the whole
period, sleeping for various lengths, and sleeping then spinning the last part
of a 10 ms period. Compare rows of one run only: the host's speed changes
between runs.
"""

import argparse
import os
import sys
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"  # no DDS here; the rule for all


def workload():
    """Run the fixed piece of Python timed after each wait; return its sum."""
    s = 0.0
    d = {}
    for i in range(300):
        t = (i * 0.5, i * 0.25, float(i))
        s += t[0] * t[1] - t[2]
        d[i % 7] = s
    return s


def _spin(seconds):
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        pass


def timed(sleep_s, spin_s, cycles):
    """Return sorted workload times [us], each after ``sleep_s`` asleep then ``spin_s`` spun."""
    out = []
    for _ in range(cycles):
        if sleep_s > 0.0:
            time.sleep(sleep_s)
        if spin_s > 0.0:
            _spin(spin_s)
        start = time.perf_counter()
        workload()
        out.append((time.perf_counter() - start) * 1e6)
    return sorted(out)


CASES = (  # (label, sleep [s], spin [s])
    ("spin 10 ms", 0.0, 0.01),
    ("sleep 0.5 ms", 0.0005, 0.0),
    ("sleep 2 ms", 0.002, 0.0),
    ("sleep 5 ms", 0.005, 0.0),
    ("sleep 10 ms", 0.01, 0.0),
    ("sleep 9.5 ms, spin 0.5 ms", 0.0095, 0.0005),
    ("sleep 8 ms, spin 2 ms", 0.008, 0.002),
    ("sleep 2 ms, spin 8 ms", 0.002, 0.008),
)


def main(argv=None):
    """Print the table."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cycles", type=int, default=300, help="timed workloads per case")
    cli = p.parse_args(argv)
    print("| wait before the workload | p50 [us] | p90 [us] |")
    print("|---|---|---|")
    for label, sleep_s, spin_s in CASES:
        v = timed(sleep_s, spin_s, cli.cycles)
        print(f"| {label} | {v[len(v) // 2]:.0f} | {v[int(0.9 * len(v))]:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
