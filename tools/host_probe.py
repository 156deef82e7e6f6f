"""How fast this host runs Python right now: the yardstick next to timing figures."""

import time


def host_probe_us(reps=15):
    """Median time [us] of a fixed pure-Python workload: how fast this host runs now.

    The graph's latency is mostly Python on the path; these machines share their
    cores, and the same code ran up to 2x slower at times. About 3 ms: it marks the
    host at the instant it runs (smaller: a faster host), not over a whole run.
    """
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        acc = 0.0
        for i in range(3000):
            acc += (i * 0.5) ** 0.5
        times.append(time.perf_counter() - t)
    return sorted(times)[reps // 2] * 1e6
