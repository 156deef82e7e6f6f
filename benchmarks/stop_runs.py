"""Stops of one process of the graph (SIGSTOP, hold, SIGCONT), judged on the product's records.

Shared by ``benchmarks/bench_stop.py`` (50 stops of each process) and
``test/test_graph_hold.py`` (a few). The graph is a `RecoveryGraph`
(``config/sim.yaml``: robot ellipse, sim backend); `busy_loops` starts the
two busy-loop processes that load both cores beside it (as ``bench_load``).

`stop_once` stops ``hardware``, ``trajectory`` or ``controller`` for
``hold_s`` and returns a dict: ``resumed_s`` (from SIGCONT to the stamp of the
first ``controller_state`` RUNNING stamped after it, on the controller's
clock [s]; None if none within ``give_up_s``), ``lurch`` (any of the hold
test's bounds broken over the 3 s after SIGCONT: true speed above 1.5x the
path speed, abs(U) above 12 V, an estimate moved more than 2 %; judged only when
it resumed), ``figures`` (`recovery_runs.figures` of that window), and the
subscriptions recreated meanwhile: ``recreated`` (``{node: lines}`` from the
nodes' logs, one line per silence), ``waiting`` (of those, how many found a
message left untaken in the old reader) and ``listener`` (recreations of the
test listener's own).
"""

import os
import pathlib
import signal
import sys
import time

from benchmarks.recovery_runs import NODES, figures

BUSY = "while True:\n    pass\n"
RECREATED = "subscription recreated"
UNTAKEN = "waiting in it, untaken"
PATH_X, U_MAX, ESTIMATE = 1.5, 12.0, 0.02   # the hold test's bounds
WINDOW_S = 3.0


def busy_loops(domain, log_dir, count=2):
    """Start ``count`` busy-loop processes; return them (stop with `rosproc.stop`)."""
    from rosproc import start

    return [start([sys.executable, "-c", BUSY], domain,
                  log_path=os.path.join(log_dir, f"busy{i}.log")) for i in range(count)]


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _log_lines(graph):
    out = {}
    for name in NODES:
        path = pathlib.Path(graph.log_dir) / f"{name}.log"
        text = path.read_text(errors="replace") if path.exists() else ""
        out[name] = [ln for ln in text.splitlines() if RECREATED in ln]
    return out


def resumed_at(states, t_cont):
    """Return the stamp [s] of the first RUNNING state stamped at or after ``t_cont``."""
    from omni_polar_msgs.msg import ControllerState

    stamps = [_stamp(m) for _, m in states if m.status == ControllerState.STATUS_RUNNING]
    return min((s for s in stamps if s >= t_cont), default=None)


def lurched(fig):
    """Return whether the figures of a window break one of the hold test's bounds."""
    return not (fig["peak_speed"] <= PATH_X * fig["path_speed"] and fig["peak_u"] <= U_MAX
                and fig["estimate_change"] <= ESTIMATE)


def stop_once(graph, proc, hold_s=3.0, give_up_s=6.0):
    """Stop ``<proc>_node`` for ``hold_s`` [s]; return the figures of the module doc."""
    from rosproc import wait_for

    pid = graph.procs[f"{proc}_node"].pid
    before = _log_lines(graph)
    lis_before = sum(graph.listener.recreations().values())
    t_fault = time.monotonic()
    os.kill(pid, signal.SIGSTOP)
    time.sleep(hold_s)
    os.kill(pid, signal.SIGCONT)
    t_cont, t_release = time.time(), time.monotonic()

    def done():  # by the controller's stamps: resumed and the window seen, or given up
        states = graph.listener.get("controller_state")
        last = _stamp(states[-1][1]) if states else -1.0
        got = resumed_at(states, t_cont)
        return last >= (t_cont + give_up_s if got is None else got + WINDOW_S)

    # The listener's own clock only bounds the wait (a graph that publishes nothing at all).
    wait_for(done, give_up_s + WINDOW_S + 10.0, interval=0.05)
    recs = graph.listener.get_all()
    got = resumed_at(recs["controller_state"], t_cont)
    resumed = None if got is None or got - t_cont > give_up_s else got - t_cont
    fig = figures(recs, t_fault, t_release, t_release, WINDOW_S)
    after = _log_lines(graph)
    new = {n: after[n][len(before[n]):] for n in NODES}
    out = dict(proc=proc, resumed_s=resumed, figures=fig,
                lurch=resumed is not None and lurched(fig),
                recreated={n: len(v) for n, v in new.items() if v},
                waiting=sum(UNTAKEN in ln for v in new.values() for ln in v),
                listener=sum(graph.listener.recreations().values()) - lis_before)
    if out["lurch"]:
        out["trace"] = trace(recs, t_cont)
    return out


def trace(recs, t_cont, span=(-0.3, WINDOW_S), around=0.15):
    """Return the controller's states and commands around SIGCONT (for a lurch's cause).

    Rows ``(kind, stamp - t_cont [s], ...)``: ``("state", t, status, hold, flags,
    max abs(U), pose error)`` and ``("cmd", t, max abs(U), reading cycle)``; the
    first 0.15 s after SIGCONT and 0.15 s either side of the largest abs(U).
    """
    rows = _rows(recs, t_cont, span)
    peak = max((r for r in rows if r[0] == "cmd"), key=lambda r: r[2], default=None)
    t_peak = peak[1] if peak else 0.0
    return [r for r in rows if r[1] <= around or abs(r[1] - t_peak) <= around]


def _rows(recs, t_cont, span):
    rows = []
    for _, m in recs["controller_state"]:
        t = _stamp(m) - t_cont
        if span[0] <= t <= span[1]:
            rows.append(("state", round(t, 3), m.status, m.hold_reason, m.flags,
                         round(max(abs(v) for v in m.voltage), 2),
                         [round(e, 4) for e in m.pose_error]))
    for _, m in recs["wheel_voltage_cmd"]:
        t = _stamp(m) - t_cont
        if span[0] <= t <= span[1]:
            rows.append(("cmd", round(t, 3), round(max(abs(v) for v in m.voltage), 2),
                         m.reading_cycle))
    return sorted(rows, key=lambda r: r[1])
