"""The reference ticks between controller states, at its own rate on average (`TickPhase`).

No ROS: the test plays the trajectory node's part. It hands `TickPhase` each
controller state's arrival, ticks when told to, and fires the one-shot timer
at the instant it is armed for. ``rate_hz`` 100: period P = 10 ms.
"""

from omni_polar_control.core.reference.tick_phase import PhaseAction, TickPhase

P = 0.01


class Timer:
    """The node's use of `TickPhase`: its ticks, and the shot the timer is armed for."""

    def __init__(self):
        self.phase = TickPhase(P)
        self.ticks = []
        self.shot = None  # [s] when the armed shot fires
        self.actions = []

    def tick(self, t):
        self.phase.ticked(t)
        self.ticks.append(t)

    def on_timer(self, t):
        was_shot = self.phase.on_timer()
        self.shot = None
        self.tick(t)
        return was_shot

    def on_state(self, t):
        action, delay = self.phase.after_state(t)
        self.actions.append(action)
        if action is PhaseAction.TICK:
            self.tick(t)
        elif action is PhaseAction.SHOT:
            assert delay > 0.0 and self.shot is None
            self.shot = t + delay
        else:
            assert delay == 0.0

    def run(self, state_times, end):
        """Deliver states at ``state_times`` [s], firing an armed shot when its time comes."""
        for t in state_times:
            self.fire_until(t)
            self.on_state(t)
        self.fire_until(end)

    def fire_until(self, t):
        if self.shot is not None and self.shot <= t:
            assert self.on_timer(self.shot)


def test_the_tick_moves_between_controller_states():
    timer = Timer()
    assert not timer.on_timer(0.0)  # a tick at the timer's phase: the schedule's next at P
    # States every P, 0.6 P after it. The first (no gap known yet) is 0.4 P before
    # the next tick is due, more than a quarter period early: no tick, the timer
    # restarted (a period from now, the fallback). The second, at 1.6 P, plans its
    # tick 0.4 of the gap on, at 2.0 P, past the due one: armed. From then on each
    # state plans one 0.4 P after it: 3.0, 4.0 P.
    timer.run([0.6 * P], 0.6 * P)
    assert timer.ticks == [0.0] and timer.actions == [PhaseAction.RESTART]
    assert not timer.phase.shot
    timer.run([(0.6 + k) * P for k in range(1, 4)], 4.2 * P)
    assert [round(t / P, 3) for t in timer.ticks] == [0.0, 2.0, 3.0, 4.0]
    assert timer.actions[1:] == [PhaseAction.SHOT] * 3
    assert not timer.phase.shot and timer.shot is None  # back at the period: the fallback


def test_faster_states_keep_the_reference_at_its_rate():
    timer = Timer()
    # A controller at 500 Hz: a state every 0.2 P, from 0 to 99.8 P. The first ticks
    # at once (no gap known); each later one plans a tick 0.4 of the gap (0.08 P) on,
    # taken when that is at most a quarter period before the due one: from the states
    # at 0.8, 1.8, ... 99.8 P, ticks at 0.88, 1.88, ... 99.88 P: 101, one per period (a
    # tick per 0.8 P would be 125).
    timer.run([k * 0.2 * P for k in range(500)], 101 * P)
    ticks = timer.ticks
    gaps = [b - a for a, b in zip(ticks, ticks[1:])]
    assert len(ticks) == 101, len(ticks)
    assert timer.actions[0] is PhaseAction.TICK
    assert abs(ticks[1] - 0.88 * P) < 1e-9 and abs(ticks[-1] - 99.88 * P) < 1e-9, ticks
    assert min(gaps) >= 0.88 * P - 1e-9, min(gaps)


def test_an_armed_shot_is_left_alone_and_the_schedule_never_crowds():
    phase = TickPhase(P)
    phase.ticked(0.0)
    assert phase.after_state(0.5 * P) == (PhaseAction.RESTART, 0.0)
    action, delay = phase.after_state(1.5 * P)  # gap P: 0.4 P on, past the due tick at P
    assert action is PhaseAction.SHOT and abs(delay - 0.4 * P) < 1e-12
    # A state while the shot is armed changes nothing; its gap still counts for the next.
    assert phase.after_state(1.6 * P) == (PhaseAction.NONE, 0.0)
    assert phase.on_timer() and not phase.on_timer()  # the shot fired; then the period
    # A delay is at most half a period, and the next tick due at least half a period on.
    phase.ticked(1.9 * P)
    assert abs(phase.due - 2.4 * P) < 1e-12  # max(P + P, 1.9 P + 0.5 P)
    action, delay = phase.after_state(10 * P)
    assert action is PhaseAction.SHOT and abs(delay - 0.5 * P) < 1e-12
