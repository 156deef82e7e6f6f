"""hardware_node faults over real DDS with the serial backend on an emulated board.

A board that goes silent (backend error) and a board whose counters never move
under a driving voltage (frozen counters) must both stop the node: fault bit
published, 0 V, lifecycle error, process exit code 1. Silence is a lost link a
reconnect may mend (test_hw_node_board_faults.py): it stops the node without
``serial.reconnect`` or once ``serial.reconnect_give_up_s`` has passed.
"""

import os
import sys
import time

import pytest
from test_hw_node import ZERO_CODES, Commander, moving, states_after

from omni_polar_hw.emulation.board import BoardEmulator
from omni_polar_msgs.msg import WheelState
from rosproc import REPO, Listener, start, stop, wait_for

DOMAIN = 62
pytestmark = pytest.mark.graph


@pytest.fixture(scope="module")
def listener():
    lis = Listener(DOMAIN, {"wheel_states": WheelState})
    yield lis
    lis.close()


def start_node(tmp_path, name, board, *extra):
    log = tmp_path / f"{name}.writes"
    cmd = [sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
           "-p", "backend:=serial", "-p", f"serial.port:={board.port}",
           "-p", "auto_activate:=true", "-p", "slew_rate_v_per_s:=0.0",
           "-p", "serial.timeout_s:=0.01", "-p", "serial.watchdog_ms:=100",
           "-p", f"write_log_path:={log}", *extra]
    proc = start(cmd, DOMAIN, log_path=tmp_path / f"{name}.log",
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    return proc, log


@pytest.mark.parametrize("extra, text", [
    (("-p", "serial.reconnect:=false"), "backend error"),
    (("-p", "serial.reconnect_give_up_s:=0.5"), "link_lost: not mended within 0.5 s")])
def test_silent_board_stops_node_with_exit_1(listener, tmp_path, extra, text):
    with BoardEmulator(counts_per_code_s=10.0) as board:
        t0 = time.time()  # the listener heard the other case's node before
        proc, log = start_node(tmp_path, "silent", board, *extra)
        cmd = Commander(listener.node, (9.0, 9.0, 9.0))
        try:
            node_log = tmp_path / "silent.log"
            assert wait_for(lambda: any(moving(m) for m in states_after(listener, t0)), 25.0), \
                node_log.read_text()
            board.silent = True
            assert wait_for(lambda: proc.poll() is not None, 10.0), \
                ("node kept running", node_log.read_text())
            rc = proc.returncode
            # The board's own watchdog brings its outputs to the zero codes.
            assert wait_for(lambda: board.outputs()[0] == (8192, 8192, 8192), 2.0), \
                board.outputs()
        finally:
            cmd.stop()
            stop(proc)
    assert rc == 1, node_log.read_text()
    assert text in node_log.read_text(), node_log.read_text()


def test_frozen_counters_fault(listener, tmp_path):
    with BoardEmulator(counts_per_code_s=0.0) as board:  # the wheels never turn
        proc, log = start_node(tmp_path, "frozen", board, "-p", "frozen_cycles:=20")
        t0 = time.time()
        # The fault comes 20 cycles after the first 9 V: the listener must hear the node
        # before that (its match can wait for the next discovery announcement, ~3 s).
        assert wait_for(lambda: len(states_after(listener, t0)) > 5, 20.0), "no wheel_states"
        cmd = Commander(listener.node, (9.0, 9.0, 9.0))
        try:
            assert wait_for(lambda: proc.poll() is not None, 25.0), "no frozen-counter fault"
            rc = proc.returncode
            outputs = board.outputs()[0]
        finally:
            cmd.stop()
            stop(proc)
    assert rc == 1
    states = states_after(listener, t0)
    assert any(moving(m) for m in states)  # 9 V was applied first
    assert states[-1].faults & WheelState.FAULT_COUNTER_FROZEN
    assert outputs == (8192, 8192, 8192)  # the node wrote 0 V on its way out
    assert log.read_text().splitlines()[-1].split()[1:4] == ZERO_CODES


def test_holding_voltage_is_not_frozen(listener, tmp_path):
    # 2 V is below frozen_voltage_v (6 V): a standing wheel under it is normal.
    with BoardEmulator(counts_per_code_s=0.0) as board:
        proc, _ = start_node(tmp_path, "hold", board, "-p", "frozen_cycles:=20")
        cmd = Commander(listener.node, (2.0, 2.0, 2.0))
        try:
            t0 = time.time()
            assert wait_for(lambda: len(states_after(listener, t0)) > 60, 20.0)
            assert proc.poll() is None
        finally:
            cmd.stop()
            stop(proc)
