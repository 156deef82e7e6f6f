"""bench_stop's judging of one stop, on a made-up write log (no graph)."""

from benchmarks.stop_runs import DRIVE_S, DRIVING_V, _longest_still, resumed_at


def _writes(spans):
    """Return writes at 100 Hz: ``spans`` of ``(start [s], end [s], volts)``."""
    out = []
    for t0, t1, v in spans:
        out += [(t0 + k * 0.01, [v, -v, 0.0]) for k in range(round((t1 - t0) / 0.01))]
    return out


def test_the_resume_is_the_start_of_the_first_long_enough_run_of_driving_writes():
    # Driving to 10 s, 0 V to 13 s (SIGCONT at 12.9 s), one driving blip at 13.0-13.1 s
    # (shorter than DRIVE_S: not yet driving), 0 V again, driving on from 13.5 s.
    writes = _writes([(0.0, 10.0, 2.0), (10.0, 13.0, 0.0), (13.0, 13.1, 2.0),
                      (13.1, 13.5, 0.0), (13.5, 16.0, 2.0)])
    assert DRIVE_S > 0.1 and 2.0 > DRIVING_V
    assert abs(resumed_at(writes, 12.9) - 13.5) < 1e-9
    # Never driving for DRIVE_S after SIGCONT: no resume.
    assert resumed_at(writes[:1340], 12.9) is None


def test_the_hold_is_seen_as_the_longest_time_between_driving_writes():
    # 0 V written for 3 s, or nothing written for 3 s (a stopped hardware node): the same.
    # Counted from the stop (0.995 s) when the last driving write came before it.
    zero = _writes([(0.0, 1.0, 2.0), (1.0, 4.0, 0.0), (4.0, 5.0, 2.0)])
    gap = _writes([(0.0, 1.0, 2.0), (4.0, 5.0, 2.0)])
    assert abs(_longest_still(zero, 0.5) - 3.01) < 1e-6
    assert abs(_longest_still(gap, 0.5) - 3.01) < 1e-6
    assert abs(_longest_still(zero, 0.995) - 3.005) < 1e-6
