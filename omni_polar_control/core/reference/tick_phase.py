"""The reference's tick phase: each tick between two controller states (no ROS).

`TickPhase` times each tick from the controller state before it, 0.4 of the
gap to the next one on, so that the reference's publish and the controller's
handling of it come between two samples, not on the path from a reading to
the command answering it; the timer ticks by itself only when no state came
for a period. The node owns the timer and does what `TickPhase.after_state`
returns (a `PhaseAction`); times are the node's clock [s].
"""

import enum


class PhaseAction(enum.Enum):
    """What the node does with its timer after a controller state (`TickPhase.after_state`)."""

    NONE = 0     # a tick is armed already: leave the timer
    TICK = 1     # tick now, then restart the timer (a period from now)
    SHOT = 2     # arm the timer for one tick after the returned delay
    RESTART = 3  # no tick due: restart the timer, the fallback a period from now


class TickPhase:
    """Where each tick falls: between two controller states, at ``rate_hz`` on average.

    A controller state goes out just after the controller's step, and the next
    one a controller period later: half-way between them the path from a
    reading to its command is furthest off. At the timer's own phase a tick fell
    on that path in a quarter of the runs, and the reference's publish and its
    handling in the controller delayed those commands by ~0.8 ms. Each planned
    tick may come a quarter period early, so the rate holds on average whatever
    the controller's rate.

    Parameters
    ----------
    period : float
        The tick period [s] (1 / rate_hz).
    """

    def __init__(self, period):
        self.period = period
        self.due = None        # time [s] of the next tick on the schedule
        self._last_state = None  # time [s] the last controller state arrived
        self.shot = False      # the timer is armed for one tick between two states

    def after_state(self, now):
        """Return ``(action, delay [s])`` for a controller state arriving at ``now`` [s].

        ``delay`` is the shot's (0 for the other actions). After `PhaseAction.SHOT`
        the timer fires once at ``now + delay``; its callback calls `on_timer`.
        """
        gap = None if self._last_state is None else now - self._last_state
        self._last_state = now
        if self.shot:
            return PhaseAction.NONE, 0.0
        # 0.4, not half: the shot's timer wakes ~1 ms late on these machines.
        delay = 0.0 if gap is None else min(0.4 * gap, 0.5 * self.period)
        if self.due is None or now + delay >= self.due - 0.25 * self.period:
            if delay <= 0.0:
                return PhaseAction.TICK, 0.0
            self.shot = True
            return PhaseAction.SHOT, delay
        return PhaseAction.RESTART, 0.0

    def on_timer(self):
        """Note that the timer fired; return True if it was a shot (put it back at the period)."""
        shot, self.shot = self.shot, False
        return shot

    def ticked(self, now):
        """Note a tick at ``now`` [s]: the next is due a period on, at least half a period."""
        self.due = now + self.period if self.due is None \
            else max(self.due + self.period, now + 0.5 * self.period)
