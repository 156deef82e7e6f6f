"""Volts to DAC codes: bipolar and magnitude+direction maps, clamping, slew, validation."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_hw.outputs import (
    ChannelMap,
    CommandRefusal,
    OutputMode,
    OutputStage,
    SlewLimiter,
    validate_command,
)


def test_bipolar_map_codes():
    # +-24 V model on a +-10 V, 14-bit card: code = (v_card + 10) / 20 * 16384.
    st = OutputStage()
    cmd = st.encode([0.0, 24.0, -12.0])
    assert cmd.codes == (8192, 16383, 4096)  # +10 V clamps to the top code 16383
    assert cmd.directions == (False, False, False)
    assert cmd.volts[0] == 0.0
    assert cmd.volts[2] == pytest.approx(-12.0)
    # The top code is one LSB short of +10 V: 24 * 16383/16384... of full scale.
    assert cmd.volts[1] == pytest.approx(24.0 * (16383 - 8192) / 8192)


def test_clamping_and_sign():
    st = OutputStage([ChannelMap(sign=-1), ChannelMap(), ChannelMap()])
    cmd = st.encode([5.0, 1e300, -1e300])
    assert cmd.codes[1] == 16383 and cmd.codes[2] == 0
    assert cmd.codes[0] < 8192  # reversed wiring: +5 V model is a negative card voltage
    assert cmd.volts[0] == pytest.approx(5.0, abs=24 / 8192)


def test_magnitude_direction_map():
    m = ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, card_max=10.0,
                   card_full_scale=5.0)
    st = OutputStage([m, m, m])
    cmd = st.encode([12.0, -12.0, 0.0])
    # |12| V of 24 -> 2.5 V of 5 V full scale on a 0-10 V card: 2.5/10 * 16384 = 4096.
    assert cmd.codes == (4096, 4096, 0)
    assert cmd.directions == (False, True, False)
    assert list(cmd.volts) == pytest.approx([12.0, -12.0, 0.0])
    inv = ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, card_max=10.0,
                     direction_high_is_negative=False)
    st2 = OutputStage([inv] * 3)
    c2 = st2.encode([3.0, -3.0, 0.0])
    assert c2.directions == (True, False, False)
    assert st2.decode(c2).tolist() == pytest.approx([3.0, -3.0, 0.0])


def test_map_must_fit_card():
    with pytest.raises(ParameterError, match="card_full_scale"):
        ChannelMap(card_full_scale=12.0)  # more than the +-10 V card
    with pytest.raises(ParameterError, match="card_full_scale"):
        ChannelMap(mode=OutputMode.BIPOLAR, card_min=0.0, card_max=10.0)
    with pytest.raises(ParameterError, match="output_mode"):
        OutputMode.parse("tristate")


def test_nonfinite_never_reaches_codes():
    cmd = OutputStage().encode([math.nan, math.inf, -math.inf])
    assert cmd.codes == (8192, 8192, 8192)  # anything non-finite is 0 V, never a limit
    assert np.all(np.isfinite(cmd.volts))


@pytest.mark.parametrize(
    ("value", "why"),
    [
        ([1.0, 2.0], CommandRefusal.WRONG_LENGTH),
        ([1.0, 2.0, 3.0, 4.0], CommandRefusal.WRONG_LENGTH),
        ([1.0, math.nan, 0.0], CommandRefusal.NON_FINITE),
        ([1.0, -math.inf, 0.0], CommandRefusal.NON_FINITE),
        ([1.0, "x", 0.0], CommandRefusal.NOT_NUMERIC),
        ([True, 0.0, 0.0], CommandRefusal.NOT_NUMERIC),
        (None, CommandRefusal.NOT_NUMERIC),
        ([10**400, 0, 0], CommandRefusal.NOT_NUMERIC),
    ],
)
def test_validator_refuses(value, why):
    u, got = validate_command(value)
    assert u is None and got is why


def test_validator_accepts():
    u, got = validate_command((1, 2.5, -3))
    assert got is CommandRefusal.NONE and u == [1.0, 2.5, -3.0]


def test_slew_limit_and_bypass():
    s = SlewLimiter(100.0)  # 100 V/s: 1 V per 10 ms
    assert s.step([10.0, -10.0, 0.5], 0.01) == pytest.approx([1.0, -1.0, 0.5])
    assert s.step([10.0, -10.0, 0.5], 0.01) == pytest.approx([2.0, -2.0, 0.5])
    s.reset()  # a safety stop: 0 V at once
    assert s.value.tolist() == [0.0, 0.0, 0.0]
    off = SlewLimiter(0.0)
    assert off.step([24.0, 0, 0], 0.001)[0] == 24.0


def _reference_encode(m, x):
    """One channel by the ChannelMap methods: what `OutputStage.encode` must give."""
    x = x if math.isfinite(x) else 0.0
    ui = m.sign * min(max(x, -m.model_limit), m.model_limit)
    scale = m.card_full_scale / m.model_limit
    if m.mode is OutputMode.BIPOLAR:
        return m.code_of_card_volts(ui * scale), False
    d = ui != 0 and (ui < 0) == m.direction_high_is_negative
    return m.code_of_card_volts(abs(ui) * scale), d


@pytest.mark.parametrize("maps", [
    (ChannelMap(),) * 3,
    (ChannelMap(sign=-1), ChannelMap(model_limit=12.0, bits=12), ChannelMap(card_min=-5.0,
                                                                               card_full_scale=5.0)),
    (ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0),
     ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, sign=-1,
                direction_high_is_negative=False),
     ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, card_max=5.0,
                card_full_scale=5.0, bits=16)),
])
def test_encode_gives_the_channel_maps_codes_and_voltages(maps):
    # encode inlines the ChannelMap arithmetic (speed); over random voltages, beyond the
    # limits and non-finite ones included, it must give their codes, directions and the
    # voltages decode_channel reads back, bit for bit.
    stage = OutputStage(maps)
    rng = np.random.default_rng(3)
    values = list(rng.uniform(-30.0, 30.0, 600)) + [0.0, -0.0, 24.0, -24.0, math.nan,
                                                     math.inf, -math.inf, 1e-9, -1e-9]
    for k in range(0, len(values) - 2, 3):
        volts = values[k:k + 3]
        cmd = stage.encode(volts)
        for i, m in enumerate(maps):
            code, d = _reference_encode(m, volts[i])
            assert (cmd.codes[i], cmd.directions[i]) == (code, d)
            assert cmd.volts[i] == stage.decode_channel(i, code, d)
