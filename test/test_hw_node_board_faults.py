"""hardware_node recovers from a board reset and from an unplug / replug (serial backend).

Over real DDS: the node's process, an emulated board whose port is a symlink to
its pty (a replug comes back under the same ``serial.port``), and a test
publisher of 9 V commands. Judged on the node's products: the write log
(``write_log_path``: the fault named, the first write after it 0 V, the
recovery), the wheel states (cycles, stamps, counts and fault bits), the
board's own record of its watchdog, ``/diagnostics``; the process runs on.
"""

import os
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from test_hw_node import ZERO_CODES, Commander, moving

from omni_polar_hw.emulation.board import BoardEmulator
from omni_polar_msgs.msg import WheelState
from rosproc import REPO, Listener, start, stop, wait_for

DOMAIN = 65
pytestmark = pytest.mark.graph
PERIOD = 0.01  # rate_hz 100
BACKOFF = 0.05
WATCHDOG_S = 0.1
STAMP = lambda m: m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec  # noqa: E731
NAMED = WheelState.FAULT_BACKEND


@pytest.fixture(scope="module")
def listener():
    lis = Listener(DOMAIN, {"wheel_states": WheelState, "/diagnostics": DiagnosticArray})
    yield lis
    lis.close()


def start_node(tmp_path, name, board):
    # serial.timeout_s 0.05: the emulated board answers from a thread of this (busy) test
    # process; at 0.01 its CONFIGURE went unanswered 3 times once in CI. Both faults are
    # named without a timeout (a reset's answer says so, an unplug's port is gone).
    log = tmp_path / f"{name}.writes"
    cmd = [sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
           "-p", "backend:=serial", "-p", f"serial.port:={board.port}",
           "-p", "auto_activate:=true", "-p", "serial.timeout_s:=0.05",
           "-p", f"serial.watchdog_ms:={int(WATCHDOG_S * 1000)}",
           "-p", f"serial.reconnect_backoff_s:={BACKOFF}", "-p", "diagnostics_period_s:=0.2",
           "-p", f"write_log_path:={log}"]
    proc = start(cmd, DOMAIN, log_path=tmp_path / f"{name}.log",
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    return proc, log


def events(log):
    """Return the write log as ``[(wall time, kind, fields)]``: kind "write", "fault", ..."""
    out = []
    for line in log.read_text().splitlines():
        f = line.split()
        if len(f) == 7:
            out.append((float(f[0]), "write", f[1:]))
        elif len(f) >= 3:
            out.append((float(f[0]), f[1], f[2:]))
    return out


def states(listener, t0):
    ms = [m for _, m in listener.get("wheel_states") if STAMP(m) > t0]
    return sorted(ms, key=lambda m: m.cycle)


def diagnostics(listener):
    return [s for _, a in listener.get("/diagnostics") for s in a.status
            if s.name.endswith("hardware")]


def run_fault(listener, tmp_path, name, board, trigger, bit, recover_within_s):
    """Drive at 9 V, trigger the fault, wait until 9 V is back; return the records."""
    proc, log = start_node(tmp_path, name, board)
    node_log = tmp_path / f"{name}.log"
    cmd = Commander(listener.node, (9.0, 9.0, 9.0))
    try:
        t_start = time.time()
        assert wait_for(lambda: sum(moving(m) for m in states(listener, t_start)) > 20, 20.0), \
            node_log.read_text()
        t_fault = time.time()
        trigger()
        # Back: 9 V written again after the recovery (judged on the write log).
        assert wait_for(lambda: any(k == "recovered" for _, k, _ in events(log))
                        and any(m.cycle and moving(m) and not m.faults & NAMED
                                for m in states(listener, t_fault)), recover_within_s), \
            node_log.read_text()
        time.sleep(0.3)  # a few more cycles driving, and a /diagnostics after it
        alive = proc.poll() is None
    finally:
        cmd.stop()
        stop(proc)
    assert alive, ("the node did not run on", node_log.read_text())
    ev = events(log)
    faults = [i for i, e in enumerate(ev) if e[1] == "fault"]
    assert len(faults) == 1, ev[-20:]
    i = faults[0]
    ms = states(listener, t_start)
    flagged = [m for m in ms if m.faults & bit]
    assert flagged, "no wheel state named the fault"
    before = [m for m in ms if m.cycle < flagged[0].cycle]
    after = [m for m in ms if m.cycle > flagged[-1].cycle]
    # The fault's name: in the write log and the wheel states, within one cycle.
    assert ev[i][2] == [{WheelState.FAULT_BOARD_RESET: "board_reset",
                         WheelState.FAULT_LINK_LOST: "link_lost"}[bit]]
    assert ev[i][0] - t_fault <= 2 * PERIOD + 0.05, (ev[i][0] - t_fault)
    assert flagged[0].cycle == before[-1].cycle + 1  # the cycle after the last good reading
    assert STAMP(flagged[0]) - STAMP(before[-1]) <= 1.5 * PERIOD + 0.02
    assert all(m.faults & WheelState.FAULT_BACKEND for m in flagged)  # the controller holds
    # The cycles run on through the fault (best effort: the listener may lose a few).
    cycles = {m.cycle for m in ms if before[-1].cycle <= m.cycle <= after[0].cycle}
    assert len(cycles) >= 0.9 * (after[0].cycle - before[-1].cycle + 1)
    # The pose holds: counts held through the fault, then on from there; no jump anywhere.
    assert not any(m.faults & WheelState.FAULT_COUNTER_JUMP for m in ms)
    held = list(before[-1].counts)
    assert all(list(m.counts) == held and list(m.velocity) == [0.0] * 3 for m in flagged[1:])
    assert all(0 <= a - b < 200 for a, b in zip(after[0].counts, held)), \
        (after[0].counts, held)
    assert all(list(m.applied_voltage) == [0.0] * 3 for m in flagged)
    # After the fault the first write is 0 V; then the recovery, then 9 V again, ramped.
    writes_after = [e for e in ev[i:] if e[1] == "write"]
    assert writes_after[0][2][:3] == ZERO_CODES, ev[i:i + 5]
    rec = [e for e in ev[i:] if e[1] == "recovered"]
    assert len(rec) == 1 and rec[0][2][0] == ev[i][2][0]
    driven = [e for e in writes_after if e[0] > rec[0][0] and max(abs(float(v))
                                                                 for v in e[2][3:]) > 0.05]
    assert driven, ev[-10:]
    assert max(abs(float(v)) for v in driven[0][2][3:]) < 9.0  # the slew limit from 0 V
    assert max(abs(float(v)) for v in driven[-1][2][3:]) == pytest.approx(9.0, abs=0.01)
    return ev, i, rec[0], flagged, diagnostics(listener)


def test_board_reset_mid_run_recovers_without_a_restart(listener, tmp_path):
    with BoardEmulator(counts_per_code_s=10.0, link=tmp_path / "ttyBOARD") as board:
        ev, i, rec, flagged, diags = run_fault(
            listener, tmp_path, "reset", board, board.reset, WheelState.FAULT_BOARD_RESET, 10.0)
        assert board.resets == 1 and board.configured
    # A reset board is there: configured again at the first attempt, within a cycle or two.
    assert float(rec[2][1]) < 5 * PERIOD, rec
    assert len(flagged) <= 3
    # The board's counters restarted at 0: the raw counts after it are small.
    assert max(flagged[-1].raw_counts) < 1000
    msgs = [s.message for s in diags if s.level == DiagnosticStatus.WARN]
    assert any("recovered from board_reset" in t for t in msgs), [s.message for s in diags]


def test_unplug_and_replug_recovers_under_the_same_port(listener, tmp_path):
    out_s = 1.0
    with BoardEmulator(counts_per_code_s=10.0, link=tmp_path / "ttyBOARD") as board:
        ev, i, rec, flagged, diags = run_fault(
            listener, tmp_path, "unplug", board, lambda: board.unplug(out_s),
            WheelState.FAULT_LINK_LOST, 15.0)
        trips = list(board.watchdog_trip_times)
    # The board's own watchdog set 0 V within serial.watchdog_ms of the last feed (the
    # first trip: the unplug's; another follows the node's stop).
    assert trips, "the board's watchdog never tripped"
    fed, tripped = trips[0]
    assert tripped - fed <= WATCHDOG_S + 0.005, trips
    # Down for the unplug, back within the backoff once it was replugged.
    outage = float(rec[2][1])
    assert out_s - 0.05 <= outage <= out_s + 16 * BACKOFF + 0.3, rec
    # The node published a flagged reading each cycle meanwhile (best effort: nearly all).
    span = flagged[-1].cycle - flagged[0].cycle + 1
    assert span >= 0.9 * out_s / PERIOD and len(flagged) >= 0.8 * span
    errors = [s.message for s in diags if s.level == DiagnosticStatus.ERROR]
    assert any("link_lost" in t for t in errors), [s.message for s in diags]
    warns = [s.message for s in diags if s.level == DiagnosticStatus.WARN]
    assert any("recovered from link_lost" in t for t in warns), [s.message for s in diags]


def test_sigint_while_unplugged_ends_with_code_0(listener, tmp_path):
    # Stopping the node while the board is away: nothing is written to the gone port
    # (the board's watchdog holds 0 V), the process ends at once with code 0.
    with BoardEmulator(counts_per_code_s=10.0, link=tmp_path / "ttyBOARD") as board:
        proc, log = start_node(tmp_path, "away", board)
        node_log = tmp_path / "away.log"
        cmd = Commander(listener.node, (9.0, 9.0, 9.0))
        try:
            t_start = time.time()
            assert wait_for(lambda: any(moving(m) for m in states(listener, t_start)), 20.0), \
                node_log.read_text()
            board.unplug(30.0)
            assert wait_for(lambda: sum(bool(m.faults & WheelState.FAULT_LINK_LOST)
                                        for m in states(listener, t_start)) > 20, 5.0)
            rc = stop(proc, timeout=5.0)
        finally:
            cmd.stop()
            stop(proc)
        assert board.outputs()[0] == tuple(int(c) for c in ZERO_CODES)  # its watchdog's
    assert rc == 0, node_log.read_text()
    ev = events(log)
    i = [k for k, e in enumerate(ev) if e[1] == "fault"]
    assert len(i) == 1 and ev[i[0]][2] == ["link_lost"]
    assert not [e for e in ev[i[0]:] if e[1] in ("write", "recovered")], ev[i[0]:]
    assert "could not write 0 V" not in node_log.read_text()
