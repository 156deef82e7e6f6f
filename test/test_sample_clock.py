"""The sample clock without ROS: which command the hardware writes, and what the law sees.

The hardware side (`omni_polar_hw.sample_sync`) runs here with the real
command gate and output stage on a fake clock (a 10 ms period: readings at
0, 10, 20 ms ...); the controller side (`omni_polar_control.core.sampling`)
with stamps chosen so each expected ``dt`` is exact.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.sampling import SampleClock, SamplePairer, SyncMode
from omni_polar_hw.outputs import OutputStage
from omni_polar_hw.safety import CommandGate, Fault, SafetyConfig
from omni_polar_hw.sample_sync import AnswerTracker, SampledWrites

T = 0.01  # hardware period [s]


def writes(mode=SyncMode.SAMPLE_TRIGGERED, timeout=0.2):
    # No slew limit: a written command is exactly its volts (to the DAC step).
    gate = CommandGate(SafetyConfig(command_timeout_s=timeout, slew_rate=0.0), OutputStage())
    gate.set_active(True)
    return SampledWrites(gate, AnswerTracker(mode, T), T)


def volts(cmd):
    return None if cmd is None else [round(v, 2) for v in cmd.volts]


def read(w, cycle, dt=T):
    """Cycle ``cycle`` reads at (cycle - 1) T; return what the cycle itself writes."""
    t = (cycle - 1) * T
    out = w.on_cycle(t, dt, cycle, t)
    if out.command is not None:
        w.written(t)
    return out


def command(w, u, reading, t):
    cmd = w.on_command([u, u, u], reading, t)
    if cmd is not None:
        w.written(t)
    return volts(cmd)


def test_a_command_answering_a_stale_reading_is_not_written():
    w = writes()
    # Before any command the cycle writes 0 V (nothing fresh to hold).
    out = read(w, 1)
    assert out.safety_stop and out.faults & Fault.COMMAND_TIMEOUT
    assert command(w, 1.0, 1, 0.0012) == [1.0, 1.0, 1.0]
    for c in (2, 3):
        assert read(w, c).command is None  # sample-triggered: the cycle writes nothing
    # Reading 3 is the newest (read at 20 ms). An answer to reading 1 is two behind: stale.
    assert command(w, 1.5, 1, 0.0205) is None
    assert w.tracker.counts["stale"] == 1
    # The one before the newest (a slow link), nothing newer written yet: written.
    assert command(w, 2.0, 2, 0.021) == [2.0, 2.0, 2.0]
    assert command(w, 3.0, 3, 0.0215) == [3.0, 3.0, 3.0]
    # Reading 2 again, now that the answer to 3 is on the DAC: stale, and the gate
    # never saw it (the DAC keeps 3 V at the next cycle's stop check too).
    assert command(w, 9.0, 2, 0.022) is None
    assert w.tracker.counts["stale"] == 2
    assert read(w, 4).command is None
    assert [round(v, 2) for v in w.gate._last_volts] == [3.0, 3.0, 3.0]
    # A command answering no reading (a stop, a tool) is written when it arrives.
    assert command(w, 0.0, 0, 0.031) == [0.0, 0.0, 0.0]
    assert w.tracker.counts["stale"] == 2


def test_one_missed_sample_holds_the_last_voltage_and_is_counted():
    w = writes()
    read(w, 1)
    assert command(w, 5.0, 1, 0.0012) == [5.0, 5.0, 5.0]
    # Reading 2 (10 ms) gets no answer; reading 3 (20 ms) is before its deadline (25 ms),
    # reading 4 (30 ms) after it: the miss is counted then, once.
    for c in (2, 3):
        out = read(w, c)
        assert out.command is None and not out.safety_stop  # nothing written: the DAC holds
    assert w.tracker.counts["missed"] == 0
    assert command(w, 6.0, 3, 0.0213) == [6.0, 6.0, 6.0]   # reading 3 answered in time
    # Reading 2's own answer can no longer come (it would be stale): missed, once.
    assert w.tracker.counts["missed"] == 1
    out = read(w, 4)
    assert out.command is None and out.faults == Fault.NONE
    assert w.tracker.counts == {"missed": 1, "stale": 0, "answered": 2}
    # Reading 4 gets no answer at all: counted when its deadline (45 ms) has passed.
    read(w, 5)
    assert w.tracker.counts["missed"] == 1
    read(w, 6)
    assert w.tracker.counts["missed"] == 2
    # The latencies booked are read -> write of the answers: 1.2 ms, 1.3 ms.
    assert list(w.tracker.latencies) == pytest.approx([0.0012, 0.0013])


def test_zero_volts_only_after_the_command_timeout():
    w = writes(timeout=0.05)
    read(w, 1)
    command(w, 5.0, 1, 0.001)
    held = [read(w, c) for c in range(2, 6)]    # 10..40 ms: younger than 50 ms
    assert all(o.command is None for o in held)
    out = read(w, 7)                            # 60 ms: the command is 59 ms old
    assert out.safety_stop and volts(out.command) == [0.0, 0.0, 0.0]
    assert out.faults & Fault.COMMAND_TIMEOUT


def test_free_running_writes_at_the_cycle_and_books_the_first_write_of_each_answer():
    w = writes(SyncMode.FREE_RUNNING)
    read(w, 1)
    assert command(w, 4.0, 1, 0.004) is None            # kept for the next cycle
    out = read(w, 2)                                    # 10 ms: written now
    assert volts(out.command) == [4.0, 4.0, 4.0]
    read(w, 3)                                          # the same command again
    assert list(w.tracker.latencies) == pytest.approx([0.01])  # once, read 1 -> 10 ms
    assert w.tracker.counts == {"missed": 0, "stale": 0, "answered": 0}


def test_estop_and_refused_commands_still_stop_at_once():
    w = writes()
    read(w, 1)
    assert command(w, 5.0, 1, 0.001) == [5.0, 5.0, 5.0]
    read(w, 2)
    # A refused command (NaN) answering the newest reading: 0 V now, not a hold.
    cmd = w.on_command([math.nan, 0.0, 0.0], 2, 0.011)
    assert volts(cmd) == [0.0, 0.0, 0.0]
    w.written(0.011)
    w.gate.estop()
    out = read(w, 3)
    assert out.safety_stop and out.faults & Fault.ESTOP
    assert w.on_command([5.0, 5.0, 5.0], 3, 0.021) is None  # ignored while e-stopped


def test_the_law_sees_each_sample_once_and_dt_follows_the_stamps():
    clock = SampleClock(nominal_period=T)
    # (cycle, stamp): a duplicate, an older one, a 12 ms gap and a skipped reading.
    offers = [(1, 100.000), (2, 100.012), (2, 100.012), (1, 100.000), (3, 100.020),
              (5, 100.041), (6, 100.050)]
    steps = [clock.accept(c, s) for c, s in offers]
    seen = [s for s in steps if s is not None]
    assert [s.cycle for s in seen] == [1, 2, 3, 5, 6]                     # each once
    assert [s.dt for s in seen] == pytest.approx([T, 0.012, 0.008, 0.021, 0.009])
    assert [s.skipped for s in seen] == [0, 0, 0, 1, 0]
    assert clock.counts["duplicates"] == 2 and clock.counts["skipped"] == 1
    assert clock.overrun(seen[3], 0.0) and not clock.overrun(seen[4], 0.001)
    # Period per reading: 12, 8, 10.5, 9 ms; the median is 9.75 ms.
    assert clock.period == pytest.approx(0.00975)
    # A long gap is capped at three nominal periods (one huge step would be wrong too).
    assert clock.accept(7, 101.0).dt == pytest.approx(3 * T)
    # The hardware restarted (cycle 1 again, later stamp): a first sample, nominal dt.
    again = clock.accept(1, 102.0)
    assert again.first and again.dt == T and clock.counts["restarts"] == 1
    # Unnumbered samples (cycle 0): by their stamps alone, no restart.
    assert clock.accept(0, 102.007).dt == pytest.approx(0.007)
    assert clock.accept(0, 102.007) is None
    assert clock.counts["restarts"] == 1


def test_poses_pair_with_the_wheel_state_of_their_own_cycle():
    p = SamplePairer()
    assert p.add_wheels(1, "w1") is None
    assert p.add_wheels(2, "w2") is None
    assert p.add_pose(1, "p1") == ("p1", "w1")     # not the newest: its own
    assert p.add_pose(3, "p3") is None             # its wheel state is not there yet
    assert p.add_wheels(3, "w3") == ("p3", "w3")   # ... it completes the pair
    # The wheel state of cycle 5 was lost: when 6 arrives, pose 5 takes the newest older.
    assert p.add_pose(5, "p5") is None
    assert p.add_wheels(6, "w6") == ("p5", "w3")
    assert p.add_pose(0, "p0") == ("p0", "w6")     # not from a wheel state: the newest
    assert p.counts == {"paired": 3, "unmatched": 1}


def test_sync_mode_parse_names_the_parameter():
    assert SyncMode.parse(" Free_Running ") is SyncMode.FREE_RUNNING
    with pytest.raises(ValueError, match="sync must be one of free_running, sample_triggered"):
        SyncMode.parse("sometimes")


def test_offline_delay_splits_into_whole_samples_and_a_fraction():
    from omni_polar_control.sim.simulate import SimOptions

    assert SimOptions(delay_s=0.0015).delay_split(0.01) == (0, pytest.approx(0.0015))
    assert SimOptions(delay_steps=1, delay_s=0.0125).delay_split(0.01) == (
        2, pytest.approx(0.0025))
    assert SimOptions(delay_steps=2).delay_split(0.01) == (2, 0.0)


def test_a_sub_sample_delay_shifts_the_voltage_within_the_period():
    # A scripted law answers 6 V from t = 0, f = 0. With a 3 ms delay the wheels are
    # driven for the last 7 ms of the first 10 ms period, so after it Eq. 11 gives
    # omega = alpha U / beta (1 - exp(-beta t_on)) with t_on = 7 ms; no delay: 10 ms;
    # a whole period of delay: 0.
    from omni_polar_control.core.controllers import ControllerConfig, Preset
    from omni_polar_control.core.types import ControlOutput
    from omni_polar_control.sim.scenarios import SCENARIOS
    from omni_polar_control.sim.simulate import Disturbance, SimOptions, simulate

    class Six:
        def reset(self, m):
            pass

        def step(self, m, r, dt):
            z = np.zeros(3)
            return ControlOutput(np.full(3, 6.0), z, z, z, {}, 0, 1.0)

    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=0.02, settle_time_s=0.0)
    speeds = {}
    for d in (0.0, 0.003, 0.01):
        res = simulate(sc, None, ControllerConfig.preset(Preset.PAPER),
                       SimOptions(delay_s=d, disturbance=Disturbance.NONE), controller=Six())
        speeds[d] = res.omega[1, 0]  # true wheel speed at the start of the second period
    alpha, beta = sc.plant.alpha, sc.plant.beta
    for d, on in ((0.0, 0.01), (0.003, 0.007), (0.01, 0.0)):
        expected = alpha * 6.0 / beta * (1.0 - math.exp(-beta * on))
        assert speeds[d] == pytest.approx(expected, rel=1e-6), d


def test_bag_report_takes_the_latency_and_counts_from_the_wheel_states(tmp_path):
    from types import SimpleNamespace

    from omni_polar_control.cli.report import sample_clock
    from omni_polar_control.sim.run_files import write_latency_histogram

    # 101 wheel states (cycles 1..101, each reporting its own reading's answer, 10 ms
    # apart but for a 15 ms stall before cycle 81): latencies 1.00, 1.01, ... 2.00 ms, one
    # NaN (a missed sample: none answered), missed / stale counters from 3 / 1 to 5 / 1,
    # one cycle flagged FAULT_OVERRUN (64).
    def stamp(i):
        t = 0.01 * i + (0.015 if i >= 80 else 0.0)
        return SimpleNamespace(stamp=SimpleNamespace(sec=int(t), nanosec=round(t % 1 * 1e9)))

    msgs = [SimpleNamespace(answer_latency=(1.0 + 0.01 * i) * 1e-3, missed_samples=3,
                            stale_commands=1, faults=0, cycle=i + 1, answered_cycle=i + 1,
                            header=stamp(i)) for i in range(101)]
    msgs[50].answer_latency, msgs[50].answered_cycle = math.nan, 0
    msgs[-1].missed_samples, msgs[7].faults = 5, int(Fault.OVERRUN)
    clock = sample_clock({"wheel_states": [(0.0, m) for m in msgs]})
    assert clock["latency_samples"] == 100
    # Nearest rank of the 100 finite values (1.00 .. 2.00 ms without 1.50): index 50 of
    # 0..99 is 1.51 ms, index 98 is 1.99 ms.
    assert clock["latency_p50_ms"] == pytest.approx(1.51)
    assert clock["latency_p99_ms"] == pytest.approx(1.99)
    assert clock["latency_max_ms"] == pytest.approx(2.0)
    assert (clock["missed_samples"], clock["stale_commands"], clock["overrun_cycles"]) == (2, 0, 1)
    # The traces for the offline simulator, reading by reading from cycle 1.
    lat, iv = clock["latency_trace_s"], clock["interval_trace_s"]
    assert len(lat) == 101 and math.isnan(lat[50])
    assert lat[:2] == pytest.approx((1.00e-3, 1.01e-3)) and lat[-1] == pytest.approx(2.0e-3)
    assert len(iv) == 100 and iv[79] == pytest.approx(0.025)
    assert iv[:79] + iv[80:] == pytest.approx((0.01,) * 99)
    path = write_latency_histogram(clock["latency_s"], tmp_path / "latency.png")
    assert path.stat().st_size > 1000
    assert write_latency_histogram([math.nan], tmp_path / "none.png") is None


def test_a_reading_from_the_future_is_refused_and_the_real_ones_go_on():
    # The odometry took a wheel state stamped 1e6 s ahead as its last, then dropped every
    # real one as old (found by reading after the graph fuzzer hit the same in the
    # controller, benchmarks/fuzz_runs.py).
    from omni_polar_control.core.sampling import reading_in_order

    now = 1000.0
    assert reading_in_order(now - 0.01, None, now, 0.75)
    assert not reading_in_order(now + 1e6, now - 0.01, now, 0.75)
    assert not reading_in_order(math.nan, None, now, 0.75)
    assert not reading_in_order(now - 0.02, now - 0.01, now, 0.75)  # older: as before
    assert reading_in_order(now + 0.5, now - 0.01, now, 0.75)  # a clock 0.5 s ahead
    assert reading_in_order(now, now - 0.01, now, 0.75)
