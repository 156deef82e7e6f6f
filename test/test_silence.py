"""core.control.silence: when a silent subscription with a matched publisher is made anew."""

import pytest

from omni_polar_control.core.control.silence import MAX_BACKOFF, Recreate, SilentInput
from omni_polar_control.core.errors import ParameterError

AFTER = 1.0
TICK = AFTER / 4.0


def _run(watch, t0, t1, publishers=1, tick=TICK):
    """Check every ``tick`` from ``t0`` to ``t1``; return the (time, Recreate) pairs."""
    out, t = [], t0
    while t <= t1 + 1e-9:
        got = watch.due(t, publishers)
        if got is not None:
            out.append((t, got))
        t += tick
    return out


def test_after_s_must_be_positive():
    with pytest.raises(ParameterError, match="after_s"):
        SilentInput("reference", 0.0)


def test_a_heard_input_is_never_recreated():
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    t = 0.0
    while t < 20.0:
        w.heard(t)
        assert w.due(t + 0.01, 1) is None
        t += 0.3
    assert w.recreations == 0


def test_silence_with_a_publisher_recreates_once_after_after_s():
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    got = _run(w, TICK, 1.6)
    assert [t for t, _ in got] == [1.0]
    assert got[0][1] == Recreate("reference", 1.0, True)


def test_no_publisher_no_recreation():
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    assert _run(w, TICK, 30.0, publishers=0) == []
    # A publisher appears: the silence it was not there for counts (nothing was heard).
    assert w.due(30.25, 1) is not None


def test_the_waits_double_up_to_the_cap_and_only_the_first_is_logged():
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    got = _run(w, TICK, 60.0)
    times = [t for t, _ in got]
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert times[0] == pytest.approx(1.0)
    assert gaps[:4] == pytest.approx([2.0, 4.0, 8.0, 8.0])
    assert max(gaps) == pytest.approx(MAX_BACKOFF * AFTER)
    assert [r.first for _, r in got] == [True] + [False] * (len(got) - 1)
    assert got[2][1].silent_s == pytest.approx(7.0)  # counted from the silence's start
    assert w.recreations == len(got)


def test_a_message_after_a_recreation_ends_the_silence_and_the_backoff():
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    assert len(_run(w, TICK, 3.5)) == 2   # at 1 s and 3 s
    w.heard(3.6)
    got = _run(w, 3.75, 5.0)
    assert [(t, r.first) for t, r in got] == [(pytest.approx(4.75), True)]


def test_a_stop_of_the_node_itself_is_no_silence():
    # The node was stopped 3 s (no checks): on resuming its queued messages get after_s.
    w = SilentInput("reference", AFTER)
    w.created(0.0)
    w.heard(0.5)
    assert _run(w, TICK, 0.75) == []
    assert w.due(3.75, 1) is None   # the first check after the stop
    assert w.due(4.0, 1) is None
    w.heard(4.1)                    # the queued messages came
    assert _run(w, 4.25, 5.0) == []
    # Had they not, the recreation comes after_s of awake silence after the resume.
    w2 = SilentInput("reference", AFTER)
    w2.created(0.0)
    w2.heard(0.5)
    _run(w2, TICK, 0.75)
    got = _run(w2, 3.75, 6.0)
    assert got[0][0] == pytest.approx(4.75)
    assert got[0][1].silent_s == pytest.approx(1.25)  # 0.25 s before the stop + 1 s after


def test_first_check_before_created_starts_the_clock():
    w = SilentInput("reference", AFTER)
    assert w.silent_s(5.0) == 0.0
    assert w.due(5.0, 1) is None
    assert w.due(5.25, 1) is None
    assert w.silent_s(5.5) == pytest.approx(0.5)
