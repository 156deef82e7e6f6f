"""The offline simulator replays a graph's sample instants and answer latencies (no ROS).

`ReplayedTiming` follows the hardware node's answer rule: written on arrival
if it answers the newest reading or the one before it and no newer reading was
answered yet; the DAC holds the last voltage between writes.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.types import ControlOutput, LimitFlags
from omni_polar_control.sim.options import Disturbance, SimOptions
from omni_polar_control.sim.replayed_timing import ReplayedTiming
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import simulate

DT = 0.01
A, B = (1.0, 2.0, 3.0), (-1.0, -2.0, -3.0)
ZERO = (0.0, 0.0, 0.0)


def _spans(segments):
    return [(u, pytest.approx(s, abs=1e-12)) for u, s in segments]


def test_an_answer_is_written_at_its_latency_and_the_last_voltage_holds_before():
    rep = ReplayedTiming([0.002], DT)
    rep.offer(0, 0.0, A)
    # 0 V until the write at 2 ms, then A for the 8 ms left of the period.
    assert rep.segments(0, 0.0) == _spans([(ZERO, 0.002), (A, 0.008)])
    # No answer to reading 1 yet in [0.01, 0.012): A holds.
    rep.offer(1, DT, B)
    assert rep.segments(1, DT) == _spans([(A, 0.002), (B, 0.008)])


def test_a_late_answer_overtaken_by_a_newer_one_is_not_written():
    # Reading 0's answer takes 15 ms (after reading 1), reading 1's 1 ms: reading 1's is
    # written at 11 ms; reading 0's, arriving at 15 ms, answers an older reading: refused.
    rep = ReplayedTiming([0.015, 0.001], DT)
    rep.offer(0, 0.0, A)
    assert rep.segments(0, 0.0) == _spans([(ZERO, DT)])  # a missed sample: the DAC holds 0 V
    rep.offer(1, DT, B)
    assert rep.segments(1, DT) == _spans([(ZERO, 0.001), (B, 0.009)])
    assert (rep.written, rep.refused) == (1, 1)


def test_an_answer_after_the_reading_after_next_or_none_is_never_written():
    rep = ReplayedTiming([0.025, math.inf, math.nan], DT)
    for k in range(3):
        rep.offer(k, k * DT, A)
        assert rep.segments(k, k * DT) == _spans([(ZERO, DT)])
    assert (rep.written, rep.refused) == (0, 3)


def test_a_stalled_reading_holds_the_voltage_and_moves_the_deadline():
    # Reading 1 comes 25 ms after reading 0 (a stall), reading 2 10 ms later: reading 0's
    # answer at 20 ms is still before the reading after next (35 ms) and is written.
    rep = ReplayedTiming([0.020, 0.001, 0.001], DT, intervals_s=[0.025, 0.010, 0.010])
    assert [rep.interval(k) for k in range(3)] == [0.025, 0.010, 0.010]
    rep.offer(0, 0.0, A)
    assert rep.segments(0, 0.0) == _spans([(ZERO, 0.020), (A, 0.005)])
    rep.offer(1, 0.025, B)
    assert rep.segments(1, 0.025) == _spans([(A, 0.001), (B, 0.009)])


class _Recorder:
    """A stand-in law: 1 V on every wheel; keeps the dt it was given."""

    def __init__(self):
        self.dts = []

    def reset(self, meas):
        pass

    def step(self, meas, ref, dt):
        self.dts.append(dt)
        z3 = np.zeros(3)
        return ControlOutput(np.ones(3), z3, z3, z3, {}, LimitFlags.NONE, 1.0)


def test_the_law_steps_at_the_replayed_instants():
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=0.05, settle_time_s=0.0)
    law = _Recorder()
    opts = SimOptions(latency_trace_s=(0.001,), interval_trace_s=(0.010, 0.040, 0.012))
    res = simulate(sc, None, ControllerConfig.preset(Preset.PRACTICAL), opts, controller=law)
    # Readings at 0, 10, 50, 62, 72 ms; dt from the stamps, 30 ms (3 periods) at most.
    np.testing.assert_allclose(res.t, [0.0, 0.010, 0.050, 0.062, 0.072])
    np.testing.assert_allclose(law.dts, [0.010, 0.010, 0.030, 0.012, 0.010])


def test_a_constant_trace_is_the_constant_delay():
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=3.0, settle_time_s=0.0)
    cfg = ControllerConfig.preset(Preset.PRACTICAL)
    one = simulate(sc, ControllerKind.ADAPTIVE, cfg, SimOptions(delay_s=0.003))
    trace = simulate(sc, ControllerKind.ADAPTIVE, cfg, SimOptions(latency_trace_s=(0.003,)))
    np.testing.assert_allclose(trace.z, one.z, rtol=0, atol=1e-12)


def test_a_trace_of_missing_answers_never_drives():
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=1.0, settle_time_s=0.0)
    cfg = ControllerConfig.preset(Preset.PRACTICAL)
    opts = SimOptions(latency_trace_s=(math.inf,), disturbance=Disturbance.NONE)
    res = simulate(sc, ControllerKind.ADAPTIVE, cfg, opts)
    assert np.max(np.abs(res.voltage_cmd)) > 0.1  # the law asked for volts
    np.testing.assert_array_equal(res.voltage, 0.0)  # none was written
    assert np.max(np.abs(res.z - res.z[0])) < 1e-12  # the robot never moved


@pytest.mark.parametrize("opts", [dict(latency_trace_s=()), dict(latency_trace_s=(0.001, -1.0)),
                                  dict(latency_trace_s=[0.001]),
                                  dict(latency_trace_s=(0.001,), delay_s=0.002)])
def test_a_bad_trace_is_refused_by_name(opts):
    with pytest.raises(ParameterError, match="latency_trace_s"):
        SimOptions(**opts).validate()


@pytest.mark.parametrize("opts", [dict(interval_trace_s=(0.01,)),
                                  dict(latency_trace_s=(0.001,), interval_trace_s=(0.01, 0.0))])
def test_a_bad_interval_trace_is_refused_by_name(opts):
    with pytest.raises(ParameterError, match="interval_trace_s"):
        SimOptions(**opts).validate()
