"""Stops of one process of the graph (SIGSTOP, hold, SIGCONT), judged on the DAC writes.

Shared by ``benchmarks/bench_stop.py`` (50 stops of each process) and
``test/test_graph_stops.py`` (a few). The graph (``config/sim.yaml``: robot
ellipse, sim backend) has its hardware node log every DAC write
(``write_log_path``); `rosproc.busy_loops` starts the two busy-loop processes
that load both cores beside it (as ``bench_load``). It runs one of two ways
(`TRANSPORTS`):

``udp``
    `StopGraph`: the four nodes in a network namespace of their own with only
    its loopback, SUBNET discovery and Fast DDS on UDP alone
    (``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``), as bringup runs the robot;
``shm``
    the same with Fast DDS's default transports, shared memory among them;
``localhost``
    `RecoveryGraph` under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` on this
    machine's loopback, where rmw_fastrtps adds shared memory whatever is set.

After a stop of more than a second or two, shared memory sometimes leaves the
stopped process deaf to one peer for good (docs/results.md,
stopped-processes-transports); UDP alone does not.

Judged on that write log, the product's own record (a test's listener on a
starved machine went deaf after such stops, and a deadline judged on it
failed for the listener's sake): `stop_once` stops ``hardware``,
``trajectory`` or ``controller`` for ``hold_s`` and returns a dict:

``resumed_s``
    From SIGCONT to the first write after it that starts ``DRIVE_S`` of
    writes all driving (some wheel above ``DRIVING_V``), on the wall clock
    [s]; None if none within ``give_up_s``. While any process of the loop is
    stopped the outputs hold 0 V (the hardware's command timeout, or the
    controller's hold), so the first such run is the graph driving again.
``peak_v``
    The largest abs(U) written from SIGCONT to ``WINDOW_S`` after the resume
    [V]; ``lurch``: above ``U_MAX`` (the hold test's bound; the saturation is
    24 V).
``still_s``
    The longest time between two driving writes from the stop on [s]: the
    hold, seen (0 V written, or nothing written while the hardware stopped).
"""

import os
import signal
import time

TRANSPORTS = {"udp": "UDPv4", "shm": "DEFAULT", "localhost": None}

DRIVING_V = 0.05   # [V] a wheel above this drives (friction alone takes more)
DRIVE_S = 0.3      # [s] driving that long without a 0 V write: driving again
U_MAX = 12.0       # [V] the hold test's bound on the resume
WINDOW_S = 3.0     # [s] after the resume, judged for a lurch
PROCESSES = ("controller", "hardware", "trajectory")
WRITE_LOG = "writes.log"


def write_log_params(log_dir):
    """Return `RecoveryGraph`'s ``params`` that make the hardware node log its writes."""
    return {"hardware_node": [f"write_log_path:={os.path.join(log_dir, WRITE_LOG)}"]}


def _driving(volts):
    """Return whether a write of ``volts`` [V] drives: some wheel above ``DRIVING_V``."""
    return max(abs(v) for v in volts) > DRIVING_V


def resumed_at(writes, t_cont):
    """Return the wall time [s] the writes after ``t_cont`` start driving (module doc)."""
    start = None
    for t, volts in writes:
        if t < t_cont:
            continue
        if not _driving(volts):
            start = None
        elif start is None:
            start = t
        elif t - start >= DRIVE_S:
            return start
    return None


def _longest_still(writes, since):
    """Return the longest time [s] from ``since`` [s] or a driving write to the next."""
    driving = [since] + [t for t, volts in writes
                         if t >= since and _driving(volts)]
    return max((b - a for a, b in zip(driving, driving[1:])), default=0.0)


def stop_once(graph, proc, hold_s=3.0, give_up_s=3.0):
    """Stop ``<proc>_node`` of ``graph`` for ``hold_s`` [s]; return the module doc's dict."""
    from rosproc import read_writes, wait_for

    path = os.path.join(graph.log_dir, WRITE_LOG)
    pid = graph.procs[f"{proc}_node"].pid
    t_stop = time.time()
    os.kill(pid, signal.SIGSTOP)
    time.sleep(hold_s)
    os.kill(pid, signal.SIGCONT)
    t_cont = time.time()

    def seen():  # on the writes' own stamps: resumed and its window written, or given up
        writes = read_writes(path)
        last = writes[-1][0] if writes else -1.0
        got = resumed_at(writes, t_cont)
        return last >= (t_cont + give_up_s + DRIVE_S if got is None else got + WINDOW_S)

    # This process's clock only bounds the wait (a hardware node that writes nothing).
    wait_for(seen, give_up_s + WINDOW_S + 20.0, interval=0.05)
    writes = read_writes(path)
    got = resumed_at(writes, t_cont)
    resumed = None if got is None or got - t_cont > give_up_s else got - t_cont
    end = (got if got is not None else t_cont + give_up_s) + WINDOW_S
    after = [w for w in writes if t_cont <= w[0] <= end]
    peak = max((max(abs(v) for v in volts) for _, volts in after), default=0.0)
    held = [w for w in writes if t_stop <= w[0] <= end]
    return dict(proc=proc, resumed_s=resumed, peak_v=peak, t_cont=t_cont,
                lurch=resumed is not None and peak > U_MAX, still_s=_longest_still(held, t_stop))


def wait_driving(graph, seconds=2.0, timeout=40.0):
    """Wait until the writes have driven ``seconds`` [s] on end within ``U_MAX``; return it.

    On the write log alone: the graph settled after a stop (or at its start)
    whatever a test's listener heard.
    """
    from rosproc import read_writes, wait_for

    path = os.path.join(graph.log_dir, WRITE_LOG)

    def driving():
        if not os.path.exists(path):
            return False
        writes = read_writes(path)
        if not writes or time.time() - writes[-1][0] > 0.5:
            return False
        recent = [v for t, v in writes if t >= writes[-1][0] - seconds]
        return writes[0][0] < writes[-1][0] - seconds and all(
            _driving(v) and max(abs(x) for x in v) <= U_MAX for v in recent)
    return wait_for(driving, timeout, interval=0.1)


class StopGraph:
    """The four nodes in a `netns.Loopback` namespace on ``transports``; a context manager.

    No listener: stops are judged on the write log (``log_dir``). ``procs``
    maps node names to their processes, as `RecoveryGraph`'s.
    """

    def __init__(self, domain, log_dir, params=None, transports="UDPv4"):
        self.domain, self.log_dir, self.transports = domain, log_dir, transports
        self.params = params or {}
        self.procs = {}
        self.host = None

    def __enter__(self):
        from benchmarks.recovery_runs import node_commands
        from netns import Loopback, support

        mode, why = support()
        if mode is None:
            raise RuntimeError(f"no network namespace for the UDP graph: {why}")
        self.host = Loopback(mode)
        try:
            for name, cmd in node_commands(self.params):
                self.procs[name] = self.host.start(
                    "host", cmd, self.domain, log_path=os.path.join(self.log_dir, f"{name}.log"),
                    FASTDDS_BUILTIN_TRANSPORTS=self.transports)
        except BaseException:
            self.host.close()
            raise
        return self

    def __exit__(self, *exc):
        from benchmarks.recovery_runs import continue_all

        continue_all(self.procs.values())
        self.host.close()
        return False


def stop_graph(transport, domain, log_dir, params=None):
    """Return the graph of ``transport`` (a key of `TRANSPORTS`; module doc), not entered."""
    if transport == "localhost":
        from benchmarks.recovery_runs import RecoveryGraph

        return RecoveryGraph(domain, log_dir, params=params)
    return StopGraph(domain, log_dir, params=params, transports=TRANSPORTS[transport])
