"""CommandGate: timeouts, refusals, e-stop latch, frozen counters, slew bypass, and a fuzz."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from omni_polar_hw.outputs import ChannelMap, CommandRefusal, OutputMode, OutputStage
from omni_polar_hw.safety import CommandGate, Fault, SafetyConfig

DT = 0.01
ZERO = (8192, 8192, 8192)


def gate(**kw):
    g = CommandGate(SafetyConfig(**kw))
    g.set_active(True)
    return g


def test_fresh_command_applied_then_timeout_zeroes_within_one_cycle():
    g = gate(command_timeout_s=0.2, slew_rate=0.0)
    g.submit([6.0, -6.0, 1.5], now=0.0)  # multiples of one DAC step (24 V / 8192)
    out = g.step(0.0, DT)
    assert out.command.volts == (6.0, -6.0, 1.5) and not out.safety_stop
    assert g.step(0.2, DT).command.volts[0] == 6.0  # exactly at the timeout: still fresh
    late = g.step(0.2 + DT, DT)  # the first cycle past it: 0 V
    assert late.command.codes == ZERO and late.faults & Fault.COMMAND_TIMEOUT
    assert late.safety_stop and g.counts["timeouts"] == 1


def test_no_command_yet_is_a_timeout():
    out = gate().step(0.0, DT)
    assert out.command.codes == ZERO and out.faults & Fault.COMMAND_TIMEOUT


def test_age_counts_from_arrival_and_a_far_stamp_is_not_taken():
    # The stamp is the controller's clock, maybe another host's: 0.5 s either way (clocks
    # of two hosts) is within stamp_tolerance_s (0.75 s), so the command drives, and its
    # age counts from arrival: still driving 0.2 s later, 0 V after 0.2 s + one cycle.
    for gap in (0.5, -0.5):
        g = gate(command_timeout_s=0.2, slew_rate=0.0)
        g.submit([5.0, 5.0, 5.0], now=1.0, stamp_age=gap)
        assert g.step(1.0, DT).command.codes != ZERO
        assert g.step(1.2, DT).command.codes != ZERO
        assert g.step(1.2 + DT, DT).command.codes == ZERO
        assert g.last_stamp_gap == gap  # for /diagnostics
    # 1 s off (or no judgement possible): not a fresh word, 0 V, and counted.
    for gap in (1.0, -1.0, math.nan):
        g = gate(command_timeout_s=0.2, slew_rate=0.0)
        g.submit([5.0, 5.0, 5.0], now=1.0, stamp_age=gap)
        assert g.step(1.0, DT).command.codes == ZERO
        assert g.counts["far_stamps"] == 1 and g.counts["commands"] == 0


def test_timeout_bypasses_slew():
    g = gate(slew_rate=100.0)  # 1 V per 10 ms cycle
    lsb = 24.0 / 8192
    for k in range(30):
        g.submit([24.0, 24.0, 24.0], now=k * DT)
        v = g.step(k * DT, DT).command.volts
        # Ramp of 1 V per cycle up to the limit (the top code is one step short of 24 V).
        assert abs(v[0] - min(k + 1.0, 24.0 - lsb)) <= lsb
    out = g.step(29 * DT + 0.3, DT)
    assert out.command.codes == ZERO  # not ramped down: 0 V at once


def test_refused_command_counted_and_zero_until_valid():
    g = gate(slew_rate=0.0)
    g.submit([6.0, 6.0, 6.0], now=0.0)
    assert g.step(0.0, DT).command.volts[0] == 6.0
    assert g.submit([1.0, math.nan, 0.0], now=0.01) is CommandRefusal.NON_FINITE
    out = g.step(0.01, DT)
    assert out.command.codes == ZERO and out.faults & Fault.COMMAND_INVALID
    assert g.submit([1.0, 2.0], now=0.02) is CommandRefusal.WRONG_LENGTH
    assert g.counts["refused"] == 2
    g.submit([3.0, 3.0, 3.0], now=0.03)
    out = g.step(0.03, DT)
    assert out.command.volts[0] == 3.0 and not out.faults & Fault.COMMAND_INVALID


def test_estop_latches_until_cleared():
    g = gate(slew_rate=0.0)
    g.submit([6.0, 6.0, 6.0], now=0.0)
    g.estop()
    out = g.step(0.0, DT)
    assert out.command.codes == ZERO and out.faults & Fault.ESTOP
    g.submit([6.0, 6.0, 6.0], now=0.01)  # ignored while latched
    assert g.step(0.01, DT).command.codes == ZERO
    assert g.counts["ignored"] == 1
    g.clear_estop()
    assert g.step(0.02, DT).command.codes == ZERO  # cleared, but no new command yet
    g.submit([3.0, 3.0, 3.0], now=0.03)
    assert g.step(0.03, DT).command.volts[0] == 3.0


def test_inactive_ignores_commands():
    g = CommandGate(SafetyConfig(slew_rate=0.0))
    g.submit([6.0, 6.0, 6.0], now=0.0)
    assert g.step(0.0, DT).command.codes == ZERO


def test_frozen_counter_fault_above_level_only():
    g = gate(slew_rate=0.0, frozen_voltage=6.0, frozen_cycles=5)
    t = 0.0
    for _ in range(20):  # 2 V: a holding voltage, the wheel may stand still
        g.submit([2.0, 2.0, 2.0], now=t)
        g.step(t, DT)
        assert not any(g.check_frozen([0, 0, 0]))
        t += DT
    for _ in range(5):  # 9 V and wheel 2 never moves: fault on the 5th cycle
        g.submit([9.0, 9.0, 9.0], now=t)
        out = g.step(t, DT)
        assert out.command.volts[0] == 9.0
        frozen = g.check_frozen([10, 0, 10])
        t += DT
    assert frozen == (False, True, False)
    assert g.latched & Fault.COUNTER_FROZEN
    out = g.step(t, DT)
    assert out.command.codes == ZERO and out.faults & Fault.COUNTER_FROZEN
    g.submit([9.0, 9.0, 9.0], now=t)
    assert g.step(t, DT).command.codes == ZERO  # latched until reset
    g.reset()
    g.submit([9.0, 9.0, 9.0], now=t)
    assert g.step(t, DT).command.volts[0] == 9.0


def test_backend_fault_latches():
    g = gate(slew_rate=0.0)
    g.latch_fault(Fault.BACKEND)
    g.submit([9.0, 9.0, 9.0], now=0.0)
    out = g.step(0.0, DT)
    assert out.command.codes == ZERO and out.faults & Fault.BACKEND


# -- fuzz ---------------------------------------------------------------------

finite_or_not = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e308, max_value=1e308),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1e300, 24.0, -24.0, 0.0, -0.0]),
    st.integers(min_value=-(10**30), max_value=10**30),
)
weird = st.one_of(
    st.lists(finite_or_not, min_size=0, max_size=6),
    st.lists(finite_or_not, min_size=3, max_size=3),
    st.tuples(finite_or_not, finite_or_not, finite_or_not),
    st.just(None), st.text(max_size=5), st.lists(st.text(max_size=2), max_size=4),
    st.lists(st.lists(st.floats(), max_size=2), max_size=3), st.booleans(),
    st.lists(st.booleans(), min_size=3, max_size=3),
)
step = st.tuples(
    weird,
    st.floats(min_value=0.0, max_value=0.5),  # time advance
    st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True)),  # stamp age
    st.sampled_from(["none", "none", "none", "estop", "clear", "inactive", "active"]),
)

STAGES = [
    OutputStage(),
    OutputStage([ChannelMap(mode=OutputMode.MAGNITUDE_DIRECTION, card_min=0.0, card_max=10.0,
                            card_full_scale=5.0, sign=-1)] * 3),
]
COUNT = {"commands": 0}


def check_write(stage, cmd):
    for i, (m, code) in enumerate(zip(stage.maps, cmd.codes)):
        assert isinstance(code, int) and 0 <= code <= m.max_code
        assert isinstance(cmd.directions[i], bool)
    assert np.all(np.isfinite(cmd.volts))
    assert np.all(np.abs(cmd.volts) <= stage.limits + 1e-9)
    assert np.allclose(stage.decode(cmd), cmd.volts)


@settings(max_examples=700, deadline=None, suppress_health_check=[HealthCheck.too_slow],
          database=None)
@given(st.lists(step, min_size=15, max_size=20), st.sampled_from([0, 1]),
       st.floats(min_value=0.0, max_value=1e4))
def test_fuzz_commands_never_make_bad_writes(steps, which, slew):
    stage = STAGES[which]
    g = CommandGate(SafetyConfig(slew_rate=slew, frozen_cycles=3), stage)
    g.set_active(True)
    t = 0.0
    for values, adv, age, action in steps:
        if action == "estop":
            g.estop()
        elif action == "clear":
            g.clear_estop()
        elif action == "inactive":
            g.set_active(False)
        elif action == "active":
            g.set_active(True)
        g.submit(values, now=t, stamp_age=age)
        COUNT["commands"] += 1
        t += adv
        out = g.step(t, adv)
        check_write(stage, out.command)
        if out.safety_stop:
            assert out.command.codes == stage.zero().codes
        g.check_frozen([0, 1, 0])
        if g.estopped or not g.active:
            assert out.command.codes == stage.zero().codes


def test_fuzz_volume():
    # Runs after the fuzz above in file order: >= 10,000 commands went through.
    assert COUNT["commands"] >= 10_000 or COUNT["commands"] == 0
