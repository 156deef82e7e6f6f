"""The serial bridge: framing and CRC, then the backend against an emulated board on a pty."""

import random
import time

import pytest

from omni_polar_hw.backends.base import BackendError, BackendStatus
from omni_polar_hw.backends.protocol import (
    FrameParser,
    MsgType,
    Status,
    crc16_ccitt,
    encode,
    pack,
)
from omni_polar_hw.backends.serial_bridge import SerialBackend, SerialConfig
from omni_polar_hw.emulation.board import BoardEmulator
from omni_polar_hw.outputs import OutputStage

STAGE = OutputStage()


def test_crc_check_value():
    # CRC-16/CCITT-FALSE's published check value.
    assert crc16_ccitt(b"123456789") == 0x29B1


def _crc_bitwise(data):
    # The definition, one bit at a time: poly 0x1021, init 0xFFFF, MSB first, no final XOR.
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_is_the_definition_on_random_frames():
    rng = random.Random(3)
    for n in range(0, 40):
        data = bytes(rng.randrange(256) for _ in range(n))
        assert crc16_ccitt(data) == _crc_bitwise(data), data.hex()


def test_frame_layout():
    f = encode(MsgType.GET_COUNTS, 7)
    # A5 5A, type 02, seq 07, len 00, CRC over 02 07 00.
    assert f[:5] == bytes((0xA5, 0x5A, 0x02, 0x07, 0x00))
    crc = crc16_ccitt(bytes((0x02, 0x07, 0x00)))
    assert f[5:] == bytes((crc >> 8, crc & 0xFF))


def test_parser_resyncs_after_garbage_and_bad_crc():
    good1 = pack(MsgType.COUNTS, 1, 10, 20, 30, 1)
    good2 = pack(MsgType.OUTPUTS_ACK, 2, 0)
    bad = bytearray(pack(MsgType.COUNTS, 3, 1, 2, 3, 0))
    bad[7] ^= 0x10  # corrupt a payload byte: CRC must fail
    # Garbage holding a false sync pair with a huge length, then a bad frame, then good ones.
    stream = b"\x00\xa5\x5a\x01\x01\xff\x13" + bytes(bad) + good1 + b"\xa5" + good2
    p = FrameParser()
    frames = []
    for i in range(0, len(stream), 3):  # arrive in pieces
        frames += p.feed(stream[i:i + 3])
    assert [(f.type, f.seq) for f in frames] == [(MsgType.COUNTS, 1), (MsgType.OUTPUTS_ACK, 2)]
    assert frames[0].values() == (10, 20, 30, 1)
    assert p.crc_errors >= 1


def test_parser_corrupted_length_does_not_swallow_next_frame():
    good = pack(MsgType.HEARTBEAT_ACK, 9, 1)
    bad = bytearray(pack(MsgType.HEARTBEAT_ACK, 8, 1))
    bad[4] = 20  # length says 20: the next frame would be eaten if we trusted it
    frames = FrameParser().feed(bytes(bad) + good + bytes(40))
    assert [f.seq for f in frames] == [9]


@pytest.fixture
def board():
    b = BoardEmulator(counts_per_code_s=10.0).start()
    yield b
    b.stop()


def backend(board, **kw):
    cfg = SerialConfig(port=board.port, timeout_s=kw.pop("timeout_s", 0.03), **kw)
    be = SerialBackend(cfg, STAGE.zero())
    be.open()
    return be


def test_configure_counts_and_outputs(board):
    be = backend(board)
    try:
        assert board.configured and board.zero_codes == (8192, 8192, 8192)
        assert be.read_counts() == (0, 0, 0)
        cmd = STAGE.encode([12.0, -12.0, 0.0])
        be.write_outputs(cmd)
        assert board.outputs()[0] == cmd.codes
        time.sleep(0.05)
        c = be.read_counts()
        # +12 V -> code 12288, 4096 codes above zero at 10 counts/s per code: counts grow
        # on wheel 1, fall (wrap below zero) on wheel 2, stay on wheel 3.
        assert 0 < c[0] < 1 << 31 and c[1] > 1 << 31 and c[2] == 0
        assert be.health().status is BackendStatus.OK
    finally:
        be.close()


def test_the_journal_notes_each_latch_and_outputs_set_inside_its_round_trip(board):
    # The board's side of a request: a counter latch or an outputs set happens after the
    # request was sent and before its answer arrived. Heartbeats are not noted.
    board.journal = []
    be = backend(board)
    try:
        spans = []
        for k in range(5):
            t0 = time.monotonic()
            be.read_counts()
            t1 = time.monotonic()
            be.write_outputs(STAGE.encode([float(k), 0.0, 0.0]))
            t2 = time.monotonic()
            be.heartbeat()
            spans += [(t0, t1, int(MsgType.GET_COUNTS)), (t1, t2, int(MsgType.SET_OUTPUTS))]
    finally:
        be.close()
    assert [k for _, k in board.journal] == [k for _, _, k in spans]
    assert all(a <= t <= b for (t, _), (a, b, _) in zip(board.journal, spans))


def test_line_noise_and_dropped_bytes_are_survived(board):
    board.noise_prob = 0.3
    board.drop_prob = 0.01
    board.flip_prob = 0.005
    be = backend(board, retries=8, timeout_s=0.02)
    try:
        cmd = STAGE.encode([1.0, 2.0, 3.0])
        for _ in range(100):
            be.write_outputs(cmd)
            counts = be.read_counts()
            assert all(0 <= c < 1 << 32 for c in counts)
        h = be.health()
        # Faults were injected and seen, yet every request got a good answer.
        assert h.status is BackendStatus.DEGRADED
        assert int(h.details["bytes_discarded"]) > 0
        assert board.outputs()[0] == cmd.codes
    finally:
        be.close()


def test_silent_board_raises_and_its_watchdog_zeroes_outputs(board):
    be = backend(board, retries=2, timeout_s=0.01, watchdog_ms=100)
    try:
        be.write_outputs(STAGE.encode([20.0, 20.0, 20.0]))
        board.silent = True
        with pytest.raises(BackendError, match="no answer to GET_COUNTS after 3 attempts"):
            be.read_counts()
        assert be.health().status is BackendStatus.FAILED
        # The host is gone from the board's point of view: the board stops the motors.
        time.sleep(0.25)
        assert board.outputs()[0] == (8192, 8192, 8192)
        assert board.watchdog_trips == 1
        board.silent = False
        be.read_counts()
        assert be.board_status & Status.WATCHDOG_TRIPPED
    finally:
        be.close()


def test_heartbeat_feeds_watchdog(board):
    be = backend(board, watchdog_ms=100, heartbeat_s=0.03)
    try:
        cmd = STAGE.encode([5.0, 0.0, 0.0])
        be.write_outputs(cmd)
        for _ in range(15):  # 0.3 s of reads only; heartbeats keep the board alive
            time.sleep(0.02)
            be.read_counts()
        assert board.watchdog_trips == 0 and board.outputs()[0] == cmd.codes
        assert board.received[MsgType.HEARTBEAT] >= 3
    finally:
        be.close()


def test_missing_port_error():
    be = SerialBackend(SerialConfig(port="/dev/does-not-exist"), STAGE.zero())
    with pytest.raises(BackendError, match="/dev/does-not-exist"):
        be.open()
