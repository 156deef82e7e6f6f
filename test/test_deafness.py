"""DeafWatch: when a process that was stopped is judged deaf to an input (no ROS).

The watch ticks every 25 ms (input_timeout_s 0.1 s / 4); a tick 3 s after the
previous one is the process's own stop. gap_s = 0.1 s, after_s = 1.0 s.
"""

from omni_polar_control.core.control.deafness import DeafWatch

MATCHED = {"pose": True, "wheels": True, "ref": True}


def run(watch, ticks, arrivals, matched=MATCHED):
    """Tick ``watch`` at ``ticks`` [s]; ``arrivals(t)`` gives the dict at t; return verdicts."""
    return [(t, v) for t in ticks if (v := watch.check(t, arrivals(t), matched.get))]


def flowing_until(stop_at, resume_at, deaf=(), period=0.01):
    """Arrivals every ``period`` [s] except during the stop, and never again for ``deaf``."""
    def arrivals(t):
        out = {}
        for name in MATCHED:
            last = t if t < stop_at else (stop_at if t < resume_at or name in deaf else t)
            out[name] = last - last % period
        return out
    return arrivals


def ticks(start, end, step=0.025):
    return [start + i * step for i in range(int((end - start) / step))]


def test_a_stop_after_which_every_input_comes_back_gives_no_verdict():
    w = DeafWatch(0.1, 1.0)
    # Stopped 10.0 -> 13.0; every input arrives again from 13.0 on.
    assert run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0), flowing_until(10.0, 13.0)) == []


def test_an_input_silent_after_the_stop_is_judged_deaf_once_after_after_s():
    w = DeafWatch(0.1, 1.0)
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0), flowing_until(10.0, 13.0, deaf=("ref",)))
    # The first tick after the stop is 13.0: the verdict at the first tick >= 14.0, once.
    assert [v for _, v in got] == [("ref",)]
    assert 14.0 <= got[0][0] < 14.03


def test_both_inputs_of_one_process_are_named():
    w = DeafWatch(0.1, 1.0)
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0),
              flowing_until(10.0, 13.0, deaf=("pose", "wheels")))
    assert [v for _, v in got] == [("pose", "wheels")]


def test_a_publisher_no_longer_matched_is_not_deafness():
    w = DeafWatch(0.1, 1.0)
    gone = {"pose": True, "wheels": True, "ref": False}  # the trajectory node went away
    assert run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0),
               flowing_until(10.0, 13.0, deaf=("ref",)), gone) == []


def test_an_input_that_never_flowed_is_not_judged():
    w = DeafWatch(0.1, 1.0)
    base = flowing_until(10.0, 13.0)

    def arrivals(t):  # no reference yet: the trajectory node has not started
        return {**base(t), "ref": None}
    assert run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0), arrivals) == []


def test_silence_without_a_stop_of_this_process_is_the_holds_business():
    w = DeafWatch(0.1, 1.0)
    # The trajectory node stopped (this process ticked on): no verdict, however long.
    base = flowing_until(0.0, 0.0)

    def arrivals(t):
        return {**base(t), "ref": min(t, 10.0)}
    assert run(w, ticks(9.0, 20.0), arrivals) == []


def test_an_arrival_just_after_the_last_tick_before_the_stop_is_not_a_resume():
    w = DeafWatch(0.1, 1.0)
    base = flowing_until(10.0, 13.0, deaf=("ref",))

    def arrivals(t):  # the reference's last message landed 5 ms after the last tick
        return {**base(t), "ref": 10.005 if t >= 10.0 else base(t)["ref"]}
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0), arrivals)
    assert [v for _, v in got] == [("ref",)]


def test_off_when_after_s_is_zero():
    w = DeafWatch(0.1, 0.0)
    assert run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0),
               flowing_until(10.0, 13.0, deaf=("ref",))) == []


def test_a_second_stop_is_judged_again():
    w = DeafWatch(0.1, 1.0)
    first, second = flowing_until(10.0, 13.0, deaf=("ref",)), flowing_until(16.0, 19.0, ("ref",))

    def arrivals(t):  # deaf after the first stop, heard again from 15.0, deaf after the second
        return first(t) if t < 15.0 else second(t)
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 16.0) + ticks(19.0, 21.0), arrivals)
    assert [(round(t), v) for t, v in got] == [(14, ("ref",)), (20, ("ref",))]


def test_a_remedy_that_did_not_heal_is_judged_again_then_given_up():
    w = DeafWatch(0.1, 1.0, tries=2)
    base = flowing_until(10.0, 13.0, deaf=("ref",))

    def arrivals(t):  # the reference never comes back; the process stops itself 3 s each time
        return base(t)
    # Stop 10 -> 13: deaf at 14; its self-stop 14 -> 17: deaf again at 18; self-stop
    # 18 -> 21: given up (no verdict at 22); heard again would reset the count.
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 14.05) + ticks(17.0, 18.05) + ticks(21.0, 23.0),
              arrivals)
    assert [(round(t), v) for t, v in got] == [(14, ("ref",)), (18, ("ref",))]


def test_the_remedy_that_healed_resets_the_count():
    w = DeafWatch(0.1, 1.0, tries=1)
    first, later = flowing_until(10.0, 13.0, ("ref",)), flowing_until(30.0, 33.0, ("ref",))

    def arrivals(t):  # deaf after the first stop, healed by the self-stop 14 -> 17
        return first(t) if t < 17.0 else later(t)
    got = run(w, ticks(9.0, 10.0) + ticks(13.0, 14.05) + ticks(17.0, 30.0) + ticks(33.0, 35.0),
              arrivals)
    # Healed (heard at 17), then deaf after another stop: judged afresh despite tries=1.
    assert [(round(t), v) for t, v in got] == [(14, ("ref",)), (34, ("ref",))]
