"""bench_soak's figures: windows split by stamp, holds counted from the controller's states."""

import pathlib
import sys
from types import SimpleNamespace

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_soak  # noqa: E402

from omni_polar_msgs.msg import ControllerState  # noqa: E402

RUN, HOLD = ControllerState.STATUS_RUNNING, ControllerState.STATUS_HOLD_ZERO


def _stamped(t, **fields):
    sec = int(t)
    return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(
        sec=sec, nanosec=round((t - sec) * 1e9))), **fields)


def test_windows_take_the_records_of_their_stamps_and_count_hold_entries():
    # 100 Hz for 20 s from t = 1000 s; the latency is 1 ms in the first 10 s, 3 ms after.
    ws = [_stamped(1000 + i / 100, answer_latency=(1e-3 if i < 1000 else 3e-3),
                   missed_samples=i // 200) for i in range(2000)]
    # Running, but held for cycles 300-309 and 1500-1504; one hold in each window.
    status = [HOLD if 300 <= i < 310 or 1500 <= i < 1505 else RUN for i in range(2000)]
    status[:5] = [HOLD] * 5  # a hold before the first RUNNING is the start, not a hold
    cs = [_stamped(1000 + i / 100, status=s) for i, s in enumerate(status)]
    marks = [(1000.0, 0.0, None, 0.0), (1010.0, 0.5, {1: 50.0}, 3.0),
             (1020.0, 1.0, {1: 51.0}, 6.0)]
    rows = bench_soak.windows({"wheel_states": ws, "controller_state": cs}, marks)
    assert [r["heard"] for r in rows] == [1000, 1000]
    assert [r["lat50"] for r in rows] == [1e-3, 3e-3]
    # missed_samples rises by one every 200 readings: 4 in each window (0->4, 5->9).
    assert [r["missed"] for r in rows] == [4, 4]
    assert [(r["holds"], r["held"]) for r in rows] == [(1, 10), (1, 5)]
    v = bench_soak.verdict(rows, {1: "controller_node"}, from_min=0.5)
    assert v["growth"] == {"controller_node": 1.0} and v["holds"] == 2
    assert v["p99_ratio"] == 3.0
    assert "NOT met" in bench_soak.summary(v)  # the p99 tripled and there were holds
