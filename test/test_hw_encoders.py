"""Counts to angles: 32-bit wraparound, signs, jump rejection, speed filter."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_hw.encoders import EncoderConfig, EncoderDecoder, EncoderFault, wrap_difference


def test_counts_per_rev_default():
    # 300 lines x 4 (4X) x r_g 20 = 24,000 counts per wheel turn (docs/hardware_notes.md).
    c = EncoderConfig()
    assert c.counts_per_rev == 24000
    assert c.rad_per_count == pytest.approx(2 * math.pi / 24000)


def test_wrap_difference_across_32_bits():
    # 0x00000005 - 0xFFFFFFFB = +10 modulo 2**32; the reverse is -10.
    assert wrap_difference([5], [0xFFFFFFFB])[0] == 10
    assert wrap_difference([0xFFFFFFFB], [5])[0] == -10
    # Across the signed boundary 0x7FFFFFFF -> 0x80000000: +1.
    assert wrap_difference([0x80000000], [0x7FFFFFFF])[0] == 1


def test_unwrapped_counts_and_signs_through_wraparound():
    dec = EncoderDecoder(EncoderConfig(signs=(1, -1, 1)))
    start = np.array([0xFFFFFF00, 0x00000080, 0x7FFFFFF0], dtype=np.int64)
    dec.reset(start)
    raw = start.copy()
    for _ in range(10):  # +100 counts per 10 ms cycle = 0.26 rad/s, well within limits
        raw = (raw + 100) % (1 << 32)
        r = dec.update(raw, 0.01)
    assert r.counts == (1000, -1000, 1000)
    assert r.angle[0] == pytest.approx(1000 * 2 * math.pi / 24000)
    assert r.velocity[1] == pytest.approx(-100 * 2 * math.pi / 24000 / 0.01)
    assert r.raw == tuple(int(v) for v in raw)  # as read, within 32 bits
    assert r.faults == EncoderFault.NONE


def test_jump_is_a_fault_not_a_speed():
    dec = EncoderDecoder(EncoderConfig(max_wheel_speed=60.0, jump_margin_counts=50))
    dec.reset([0, 0, 0])
    # max in 10 ms: 60 rad/s * 0.01 s / (2 pi / 24000) + 50 = 2341.8 counts.
    ok = dec.update([2300, 0, 0], 0.01)
    assert ok.faults == EncoderFault.NONE
    bad = dec.update([2300 + 100000, 10, 0], 0.01)
    assert bad.faults == EncoderFault.JUMP
    assert bad.jump_mask == (True, False, False)
    assert bad.counts[0] == 2300  # not accumulated
    assert bad.velocity[0] == ok.velocity[0]  # speed held, not 100000 counts' worth
    nxt = dec.update([2300 + 100000 + 20, 10, 0], 0.01)  # new raw became the reference
    assert nxt.counts[0] == 2320 and nxt.faults == EncoderFault.NONE


def test_longer_dt_allows_a_larger_increment():
    dec = EncoderDecoder()
    dec.reset([0, 0, 0])
    # A 15 ms stall: 3000 counts in 30 ms is 26 rad/s, plausible.
    assert dec.update([3000, 0, 0], 0.03).faults == EncoderFault.NONE


def test_first_order_filter():
    tau, dt = 0.05, 0.01
    dec = EncoderDecoder(EncoderConfig(filter_tau=tau))
    dec.reset([0, 0, 0])
    r = dec.update([100, 0, 0], dt)
    raw_speed = 100 * 2 * math.pi / 24000 / dt
    # One step of the exact lag: (1 - exp(-dt/tau)) of the raw speed.
    assert r.velocity[0] == pytest.approx(raw_speed * (1 - math.exp(-dt / tau)))
    for k in range(2, 60):
        r = dec.update([100 * k, 0, 0], dt)
    assert r.velocity[0] == pytest.approx(raw_speed, rel=1e-3)


def test_bad_config():
    with pytest.raises(ParameterError, match="signs"):
        EncoderConfig(signs=(1, 0, 1))
    with pytest.raises(ParameterError, match="quadrature"):
        EncoderConfig(quadrature=3)
