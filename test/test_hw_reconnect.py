"""Board faults a reopen mends, without ROS.

The reconnect schedule, the suspended gate, the decoder's rebase, then the
serial backend against an emulated board that is reset or unplugged and replugged.
"""

import os
import time

import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_hw.backends.base import BackendError, BoardFault, RecoverableError
from omni_polar_hw.backends.serial_bridge import SerialBackend, SerialConfig
from omni_polar_hw.emulation.board import BoardEmulator
from omni_polar_hw.encoders import EncoderConfig, EncoderDecoder
from omni_polar_hw.outputs import OutputStage
from omni_polar_hw.reconnect import (
    MAX_BACKOFF_FACTOR,
    RECOVERED_NOTE_S,
    LinkState,
    ReconnectConfig,
    Reconnector,
)
from omni_polar_hw.safety import CommandGate, Fault

STAGE = OutputStage()
ZERO = (8192, 8192, 8192)


# -- the schedule -------------------------------------------------------------------
def test_first_attempt_at_once_then_doubling_backoff_to_its_cap():
    r = Reconnector(ReconnectConfig(backoff_s=0.1))
    assert r.state is LinkState.CONNECTED and not r.due(0.0)
    r.lost(BoardFault.LINK_LOST, 10.0)
    assert r.state is LinkState.RECONNECTING and r.due(10.0)
    t, waits = 10.0, []
    for _ in range(8):
        assert r.failed(t) is LinkState.RECONNECTING
        waits.append(r.wait_s())
        assert not r.due(t + r.wait_s() - 1e-6) and r.due(t + r.wait_s())
        t += r.wait_s()
    assert waits == pytest.approx([0.1, 0.2, 0.4, 0.8, 1.6] + [0.1 * MAX_BACKOFF_FACTOR] * 3)
    assert r.attempts == 8


def test_success_reconnects_and_is_noted_for_a_while():
    r = Reconnector(ReconnectConfig(backoff_s=0.05))
    r.lost(BoardFault.RESET, 1.0)
    r.failed(1.0)
    assert r.succeeded(1.25) == pytest.approx(0.25)
    assert r.state is LinkState.CONNECTED and r.fault is None and r.recoveries == 1
    assert not r.due(100.0)
    assert "board_reset" in r.note(1.25 + RECOVERED_NOTE_S - 0.1)
    assert r.note(1.25 + RECOVERED_NOTE_S + 0.1) == ""
    r.lost(BoardFault.LINK_LOST, 50.0)  # a new fault starts its own schedule
    assert r.attempts == 0 and r.due(50.0) and r.fault is BoardFault.LINK_LOST


def test_gives_up_after_give_up_s_only_when_set():
    r = Reconnector(ReconnectConfig(backoff_s=0.1, give_up_s=1.0))
    r.lost(BoardFault.LINK_LOST, 0.0)
    assert r.failed(0.5) is LinkState.RECONNECTING
    assert r.failed(1.0) is LinkState.GAVE_UP and not r.due(10.0)
    forever = Reconnector(ReconnectConfig(backoff_s=0.1, give_up_s=0.0))
    forever.lost(BoardFault.LINK_LOST, 0.0)
    assert forever.failed(1e6) is LinkState.RECONNECTING


@pytest.mark.parametrize("kw", [{"backoff_s": 0.0}, {"backoff_s": float("nan")},
                                {"give_up_s": -1.0}])
def test_bad_config_names_the_parameter(kw):
    with pytest.raises(ParameterError, match="serial.reconnect_"):
        ReconnectConfig(**kw)


# -- the gate and the decoder ---------------------------------------------------------
def test_suspended_gate_holds_zero_ignores_commands_and_resumes_from_zero():
    gate = CommandGate()
    gate.set_active(True)
    gate.submit([10.0, 10.0, 10.0], 0.0)
    gate.suspend(Fault.BACKEND | Fault.BOARD_RESET)
    out = gate.step(0.01, 0.01)
    assert out.safety_stop and out.command.codes == ZERO
    assert out.faults & Fault.BOARD_RESET and out.faults & Fault.BACKEND
    gate.submit([10.0, 10.0, 10.0], 0.02)
    assert gate.counts["ignored"] == 1 and gate.step(0.03, 0.01).safety_stop
    gate.resume()
    assert not gate.latched and gate.step(0.04, 0.01).safety_stop  # no command yet: 0 V
    gate.submit([10.0, 10.0, 10.0], 0.05)
    out = gate.step(0.06, 0.01)
    # The slew limit (480 V/s) takes it from 0 V: 4.8 V after 10 ms, not 10 V.
    assert not out.faults and out.command.volts == pytest.approx([4.8] * 3, abs=0.01)


def test_rebase_keeps_the_counts_across_a_counter_reset():
    dec = EncoderDecoder(EncoderConfig())
    dec.reset((1000, 2000, 3000))
    dec.update((1100, 1900, 3000), 0.01)
    before = dec.held()
    assert before.counts == (100, -100, 0) and before.velocity == (0.0, 0.0, 0.0)
    dec.rebase((0, 0, 0))  # the board reset: its counters start again at 0
    r = dec.update((5, 0, 2**32 - 5), 0.01)
    assert r.counts == (105, -100, -5) and not r.faults
    # Without the rebase the same reading is a jump on every wheel.
    plain = EncoderDecoder(EncoderConfig())
    plain.reset((1100, 1900, 3000))
    assert plain.update((5, 0, 2**32 - 5), 0.01).faults


# -- the serial backend on an emulated board ----------------------------------------
@pytest.fixture
def board(tmp_path):
    b = BoardEmulator(counts_per_code_s=10.0, link=tmp_path / "ttyBOARD").start()
    yield b
    b.stop()


def backend(board, **kw):
    cfg = SerialConfig(port=board.port, timeout_s=kw.pop("timeout_s", 0.02),
                       watchdog_ms=kw.pop("watchdog_ms", 100), **kw)
    be = SerialBackend(cfg, STAGE.zero())
    be.open()
    return be


def test_port_is_a_symlink_to_the_pty(board, tmp_path):
    assert board.port == str(tmp_path / "ttyBOARD")
    assert os.path.islink(board.port) and os.readlink(board.port) == board.tty


def test_reset_is_a_board_reset_and_reopen_configures_again(board):
    be = backend(board)
    try:
        be.write_outputs(STAGE.encode([12.0, 0.0, 0.0]))
        time.sleep(0.05)
        assert be.read_counts()[0] > 0
        board.reset()
        assert board.outputs() == (None, 0) and not board.configured
        with pytest.raises(RecoverableError, match="NOT_CONFIGURED") as err:
            be.read_counts()
        assert err.value.fault is BoardFault.RESET
        be.reopen()
        assert board.configured and board.outputs()[0] == ZERO
        assert be.read_counts() == (0, 0, 0)
    finally:
        be.close()


def test_unplug_is_a_lost_link_the_watchdog_zeroes_and_the_same_path_comes_back(board):
    be = backend(board)
    try:
        be.write_outputs(STAGE.encode([12.0, 12.0, 12.0]))
        old_tty = board.tty
        board.unplug(0.3)
        assert not os.path.lexists(board.port)
        with pytest.raises(RecoverableError) as err:
            be.read_counts()
        assert err.value.fault is BoardFault.LINK_LOST
        with pytest.raises(BackendError, match="cannot open"):
            be.reopen()  # still unplugged
        time.sleep(0.2)  # the board's watchdog (100 ms) zeroed its outputs by itself
        assert board.outputs()[0] == ZERO
        (fed, tripped), = board.watchdog_trip_times
        assert 0.1 <= tripped - fed <= 0.1 + 0.005
        deadline = time.monotonic() + 2.0
        while not board.plugged and time.monotonic() < deadline:
            time.sleep(0.01)
        assert board.plugged and os.readlink(board.port) == board.tty
        assert board.tty != old_tty or os.path.exists(board.tty)
        be.reopen()
        counts = be.read_counts()  # the board kept its counts (its own supply)
        assert counts[0] > 0
    finally:
        be.close()


def test_silence_is_a_lost_link(board):
    be = backend(board, retries=1, timeout_s=0.01)
    try:
        board.silent = True
        with pytest.raises(RecoverableError, match="no answer") as err:
            be.read_counts()
        assert err.value.fault is BoardFault.LINK_LOST
    finally:
        be.close()
