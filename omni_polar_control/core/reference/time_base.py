"""The reference's time base: start, pause, hold, rejoin, and the tick's phase (no ROS).

`ReferenceTimeBase` is what the trajectory node runs; the node only converts
messages and drives its timer. Both clocks are injected: ``clock`` is the
node's time [s] (the one its timer and stamps count on), ``monotonic`` the
clock arrival times are judged on (``time.monotonic`` in the node).

Time base: ``ref_time`` starts at 0 on `ReferenceTimeBase.start` (or at
construction with ``running``), advances with the clock while RUNNING, stands
still while PAUSED (the sample then holds z_d with zero rates, kind
REGULATION), and returns to 0 on `ReferenceTimeBase.restart` or a new
reference. The controller re-arms its soft start whenever the reference's
time goes backwards or its name changes, so a restart blends from the robot's
actual pose instead of jumping. Before the first start nothing is published.

The reference waits for the robot: while the controller holds 0 V (its state
says HOLD_ZERO with a hold reason: e-stop, command timeout, a fault, a lost
link, a stale input) or its state is silent for ``input_timeout_s`` (judged
by arrival times: a stopped process, a cut link), the time base stands still
(HELD: tracking's time offset grows by the hold time, a path's parameter
waits). When the controller drives again the reference resumes by itself,
from rest (a `start_ramp.StartRamp`), while the controller soft-starts from
the pose the robot then has. With the drives off the robot coasts on past the
held point (30-60 mm on the robot ellipse), so the reference first rejoins
its path at the point nearest the robot's pose (the pose each controller
state carries; `rejoin`), no further on than it would have gone without the
hold: resumed behind the robot, the soft start pulled it back and the
reversal asked for 10-13.6 V. After an e-stop, ``wait_after_estop`` (the
default) leaves it PAUSED until `start`, as a person releasing an e-stop
expects. A tick far later than planned (the node was stopped or starved)
counts no time; whether it was a hold is the controller's word (its queued
states).

Path following follows the controller's ``speed_scale``: the path parameter
advances only as fast as the wheels allow.

Where each tick falls is `tick_phase`'s.
"""

import enum
import math
import time

import numpy as np

from omni_polar_control.core.reference.rejoin import rejoin
from omni_polar_control.core.sampling import stamp_plausible
from omni_polar_control.core.types import HoldReason, ReferenceKind, ReferenceSample

FRESH_S = 0.05  # [s] a pose later than the quickest by more than this is an old one
# [s] A pose stamped further ahead of this clock than this is refused: the controller's
# default stamp_tolerance_s (it refuses such readings itself, so no real pose is).
AHEAD_S = 0.75


class RunState(enum.Enum):
    """Where the reference's time base is."""

    IDLE = 0
    RUNNING = 1
    PAUSED = 2
    HELD = 3  # the controller holds (or is silent): resumes by itself when it drives


class _Quiet:
    """A logger that says nothing (the default of `ReferenceTimeBase`)."""

    def info(self, _text):
        """Say nothing."""

    def warning(self, _text):
        """Say nothing."""


class ReferenceTimeBase:
    """The reference's time, run state and hold handling (see the module doc).

    Parameters
    ----------
    reference : object
        A reference of `references` (``sample(t)``, ``advance(dt, scale)``,
        optionally ``reset()`` and ``resume(t)``).
    name : str
        Its name, published with each sample.
    period : float
        Tick period [s] (> 0): the step of the rejoin search and the limit on
        one tick's advance (5 periods).
    clock : callable
        ``clock() -> float``: the node's time [s].
    monotonic : callable, optional
        ``monotonic() -> float`` [s]: the clock arrivals are judged on.
    running : bool
        Start RUNNING (``autostart``) rather than IDLE.
    input_timeout_s : float
        Controller states silent this long [s]: the reference waits; a tick
        later than this counts no time.
    follow_speed_scale : bool
        Advance with the controller's ``speed_scale`` (else at 1).
    wait_after_estop : bool
        After an e-stop stay PAUSED until `start` (else resume by itself).
    log : object, optional
        With ``info(str)`` and ``warning(str)``; silent by default.
    """

    def __init__(self, reference, name, period, clock, monotonic=time.monotonic, *,
                 running=True, input_timeout_s=0.2, follow_speed_scale=True,
                 wait_after_estop=True, log=None):
        self.reference, self.name = reference, name
        self.period = period
        self._clock, self._monotonic = clock, monotonic
        self.input_timeout_s = input_timeout_s
        self.follow_speed_scale = follow_speed_scale
        self.wait_after_estop = wait_after_estop
        self.log = _Quiet() if log is None else log
        self.state = RunState.RUNNING if running else RunState.IDLE
        self.ref_time = 0.0
        self.speed_scale = 1.0
        self._last_tick = None
        self._held = None
        self.controller_holds = False  # the last controller state: a hold (or silence)
        self._state_arrival = None     # monotonic arrival of the last controller state
        self.holds = 0                 # holds the reference waited through
        self.pose_z = None             # the robot's latest pose (r, phi, theta)
        self.pose_fresh = False        # it arrived as quickly as poses can
        self._min_gap = math.inf       # least arrival - stamp of a pose [s]
        self.refused_poses = 0         # poses stamped more than AHEAD_S ahead (not kept)
        self._resume_pending = False   # the controller drives; waiting for a fresh pose
        self._hold_since = None        # clock time the time base stopped (held or paused)
        self._stalled = None           # (last tick, wake-up) of the latest stall
        self.last_sample = None        # the last sample a tick returned (kept over a switch)

    # ------------------------------------------------------------ commands
    def start(self):
        """Start, or resume after a pause (the time base continues).

        While the controller holds, the reference is HELD: it goes on when the
        controller drives again. Idempotent: a second start while running
        changes nothing (bringup retries ``~/start`` when a reply goes missing).
        """
        if self.state in (RunState.HELD, RunState.RUNNING):
            return
        if self.controller_holds and self.state is not RunState.IDLE:
            self.state = RunState.HELD
            return
        if self.state is RunState.PAUSED:
            self._rejoin()
            if hasattr(self.reference, "resume"):
                # The robot stands at the held z_d: leave it from rest, as at the start.
                self.reference.resume(self.ref_time)
        self.state = RunState.RUNNING
        self._held = None
        # The time base runs from now: no idle or paused time gets counted.
        self._last_tick = self._clock()

    def pause(self):
        """Freeze the time base (the robot holds the current z_d); return whether it was.

        Refused (False) unless RUNNING or HELD; a held reference stays paused
        after its hold.
        """
        if self.state not in (RunState.RUNNING, RunState.HELD):
            return False
        self.state = RunState.PAUSED
        return True

    def restart(self):
        """Reset the time base and the path parameter; keep the run state."""
        self.ref_time = 0.0
        self._held = None
        self._hold_since = None  # a restart's reference does not rejoin an older hold
        # Time 0 is now: the next tick adds only what elapsed since, not the
        # time of a slow switch (parsing a curve) before it.
        self._last_tick = self._clock()
        if hasattr(self.reference, "reset"):
            self.reference.reset()
        if self.state is RunState.PAUSED:
            self.state = RunState.HELD if self.controller_holds else RunState.RUNNING

    def switch(self, reference, name):
        """Run ``reference`` (named ``name``) from its time 0, keeping the run state."""
        self.reference, self.name = reference, name
        self.restart()

    # ------------------------------------------------------ controller state
    def on_state(self, pose, speed_scale, holds, reason):
        """Take one controller state: its pose, ``speed_scale`` and hold.

        Parameters
        ----------
        pose : tuple or None
            ``(stamp [s], (r, phi, theta))`` the controller stepped on; None
            when it carries none (or another frame's).
        speed_scale : float
            The share of its speed the path may keep (non-finite: ignored).
        holds : bool
            The controller holds 0 V.
        reason : int
            Its `HoldReason`.
        """
        self._state_arrival = self._monotonic()
        if pose is not None:
            self._keep_pose(pose)
        if math.isfinite(speed_scale):
            self.speed_scale = min(1.0, max(0.0, speed_scale))
        self._controller_holds(holds, reason)

    def _keep_pose(self, got):
        """Keep the robot's pose ``(stamp [s], z)``: where a held reference rejoins its path.

        It comes with each controller state (the pose that cycle stepped on), not
        from ``polar_pose``: a subscriber there woke with the controller at each
        sample and delayed its command (p99 2.6 against 2.0 ms, docs/results.md).
        """
        now = self._clock()
        if not stamp_plausible(got[0], now, AHEAD_S):
            # Taken, its gap would stay the least for good: no pose after it fresh, and a
            # hold never resumed (a fuzzed state stamped 10^6 s ahead did it).
            self.refused_poses += 1
            return
        gap = now - got[0]
        self.pose_z = got[1]
        # Fresh: arrived as soon as the quickest pose did (arrival minus stamp, the clock
        # offset between hosts cancelling). After a stall here the socket still holds
        # poses from the hold's start, read first: rejoined on one, the reference stayed
        # behind the robot (12.9 V).
        self._min_gap = min(self._min_gap, gap)
        self.pose_fresh = gap - self._min_gap <= FRESH_S
        if self.pose_fresh and self._resume_pending:
            self._resume_pending = False
            self._resume()

    def _mark_hold(self, now):
        """Note when the time base stopped (after a stall here: at the tick before it)."""
        if self._hold_since is None:
            stalled = self._stalled[0] if self._stalled is not None else None
            self._hold_since = now if stalled is None else stalled

    def _rejoin(self):
        """Move the held reference on to the path point nearest the robot (it coasted)."""
        if self.pose_z is None or self._hold_since is None:
            return
        horizon = max(0.0, self._clock() - self._hold_since)
        t_new = rejoin(self.reference, self.ref_time, self.pose_z, horizon, self.period)
        if t_new != self.ref_time:
            self.log.info(f"the robot coasted on: the reference rejoins its path "
                          f"{t_new - self.ref_time:.3f} s further on")
            self._hold_since += t_new - self.ref_time  # what is left of the horizon
            self.ref_time = t_new
        self._held = None  # the held sample is now the rejoined point

    def _controller_holds(self, holds, reason):
        """Follow the controller's hold: RUNNING -> HELD (or PAUSED) -> RUNNING."""
        if holds and not self.controller_holds:
            self.controller_holds = True
            if self.state is RunState.RUNNING:
                self.holds += 1
                wait = reason == HoldReason.ESTOP and self.wait_after_estop
                self.state = RunState.PAUSED if wait else RunState.HELD
                self._mark_hold(self._clock())
                self.log.warning(
                    f"the controller holds 0 V (hold reason {reason}): the reference waits"
                    + (" for ~/start" if wait else ""))
        elif holds and self.state is RunState.HELD and reason == HoldReason.ESTOP \
                and self.wait_after_estop:
            self.state = RunState.PAUSED  # a hold that turned into an e-stop
        elif not holds and self.controller_holds:
            self.controller_holds = False
            if self.pose_fresh or self.pose_z is None:
                self._resume()
            else:
                self._resume_pending = True  # on the next fresh pose

    def _resume(self):
        """Rejoin the path where the robot is and go on if HELD: the controller drives."""
        if self.controller_holds:
            return  # it held again meanwhile
        # The controller soft-starts from the robot's pose now: toward the path
        # point the robot coasted to, not back to the held one.
        if self.state in (RunState.HELD, RunState.PAUSED):
            self._rejoin()
        if self.state is RunState.HELD:
            self.state = RunState.PAUSED
            self.start()  # from rest (start_ramp_s), the time base from now
            self.log.info(f"the controller drives: resuming at t = {self.ref_time:.3f} s")

    # ------------------------------------------------------------------ tick
    def tick(self, now):
        """Advance the time base to ``now`` [s]; return the sample to publish (None: IDLE)."""
        late = self._last_tick is not None and now - self._last_tick > self.input_timeout_s
        dt = 0.0 if self._last_tick is None else min(now - self._last_tick, 5 * self.period)
        prev_tick = self._last_tick
        self._last_tick = now
        if self.state is RunState.IDLE:
            return None
        arrival = self._state_arrival
        timeout = self.input_timeout_s
        if late:
            # This node was stopped or starved: no time counted for the gap. Whether the
            # robot waited is the controller's word (it holds once the reference is stale;
            # its held states are queued for this node), and silence counts from now. Taken
            # as a hold by itself, a 0.2 s stall of the machine with the controller driving
            # restarted the reference from rest under a moving robot: 24 V of braking.
            dt = 0.0
            self._stalled = (prev_tick, now)
            if self._hold_since is not None:  # a hold its queued states began on waking
                self._hold_since = min(self._hold_since, prev_tick)
            self._state_arrival = self._monotonic()
        elif arrival is not None and self._monotonic() - arrival > timeout:
            # The controller silent: the robot is not following.
            self._controller_holds(True, HoldReason.LINK_LOST)
        if self.state is RunState.RUNNING:
            self._hold_since = None
            if self._stalled is not None and now - self._stalled[1] > 2.0 * timeout:
                self._stalled = None  # its queued states are read by now
            scale = self.speed_scale if self.follow_speed_scale else 1.0
            self.reference.advance(dt, scale)
            self.ref_time += dt
            sample = self.reference.sample(self.ref_time)
            if sample is not None:  # None: a velocity reference with no pose yet
                self.last_sample = sample
            return sample
        self._mark_hold(now)
        if self._held is None:
            s = self.reference.sample(self.ref_time)
            if s is None:
                return None
            z3 = np.zeros(3)
            self._held = ReferenceSample(self.ref_time, s.z_d, z3, z3.copy(),
                                         ReferenceKind.REGULATION, s.path_parameter)
        self.last_sample = self._held
        return self._held
