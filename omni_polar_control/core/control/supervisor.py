"""The controller's supervisor: which inputs a law step may use, and when it must hold 0 V.

Free of ROS: the node converts messages and hands the supervisor what they
hold; the supervisor hands back commands and a report per cycle through the
callables it was given (``command``, ``report``, ``log``), and reads the time
from an injected ``clock`` (seconds on the clock the inputs arrive by).

Timing (``sync``, `omni_polar_control.core.sampling`): sample-triggered, each
pose steps the law once, with the wheel state of the same hardware cycle (the
one the pose carries, else the one `SamplePairer` pairs it with); `SampleClock`
gives ``dt`` from the stamps and refuses a duplicate or older reading; the
command names the reading it answers. `Supervisor.watchdog` holds 0 V
(answering no reading) while no sample came for ``input_timeout_s``; a refused
pose or wheel state gives 0 V at once. Free-running (the older scheme, kept for
comparison), `Supervisor.tick` steps on the latest inputs at the node's rate.

Safety rule: if any input is missing, older than ``input_timeout_s`` (judged by
its arrival on the injected clock: a stamp is the sender's clock, maybe another
host's), stamped further than ``stamp_tolerance_s`` from its arrival, or was
refused, the command is 0 V and the status HOLD_ZERO, never a stale law step.
The same while the wheel state says the drives are off (`WheelFault`): the
reason is a `HoldReason` (LINK_LOST when the hardware's samples came and
stopped). Entering a hold freezes the law's adaptation and integrators
(``freeze``); leaving it, or a reference restart (`ReceivedReference`), resets
the law to the pose it then measures, keeping its estimates, with one period
as the first ``dt`` (the whole hold as one step drove 24 V). So does a cycle
coming more than ``input_timeout_s`` after the previous one with no hold
between (the process itself was stopped: its first step on fresh inputs
continued a 3 s old state and drove 24 V).

Each step is split as the law splits it (``step_voltage``, then
``finish_step``): the voltage goes out before the law's remaining work; if
that work fails, a 0 V stop follows at once.
"""

import time

from omni_polar_control.core.control.states import (
    BACKEND_BITS,
    COMMAND_TIMEOUT_BITS,
    ESTOP_BITS,
    INACTIVE_BITS,
    ControllerStatus,
    CycleReport,
    InputLimits,
    WheelFault,
)
from omni_polar_control.core.errors import require_range
from omni_polar_control.core.sampling import SampleClock, SamplePairer, SyncMode
from omni_polar_control.core.types import HoldReason, LimitFlags, Measurement, fast_frozen

__all__ = ["ControllerStatus", "CycleReport", "InputLimits", "Supervisor", "WheelFault"]

ZERO = (0.0, 0.0, 0.0)


def _quiet(text):
    pass


class Supervisor:
    """Inputs, holds and the law's run state of the controller (module doc).

    Parameters
    ----------
    controller
        The law: ``reset``, ``step_voltage``, ``finish_step``, ``last_fault``
        (and ``freeze`` / ``resume`` / ``frozen`` if it has them).
    period : float
        Nominal period [s] (``1 / rate_hz``), > 0.
    sync : SyncMode
    limits : InputLimits
        May be replaced while running.
    reference : ReceivedReference or None
        Where the law's reference comes from; None: the law reads none (it is
        then neither needed nor judged).
    command : callable
        ``command(voltage, reading_cycle, reading_stamp, t)``: hand the
        hardware a voltage (3 floats) answering a reading (cycle 0: none).
    report : callable
        ``report(CycleReport)`` after each cycle.
    clock : callable
        Return now [s]: the clock the inputs' arrivals are judged by.
    warn, error : callable
        ``warn(text)``, ``error(text)``: log a warning, an error; throttled
        here (rclpy keys a logger's throttle, and its severity, by call site).
    timer : callable
        Return a monotonic time [s] for the compute time (``time.perf_counter``).
    """

    def __init__(self, controller, period, sync, limits, reference, command, report, clock,
                 warn=_quiet, error=_quiet, timer=time.perf_counter):
        self.controller = controller
        self.period = require_range("period", period, 0.0, low_open=True)
        self.sync = sync
        self.limits = limits
        self.reference = reference
        self._command, self._report, self._now = command, report, clock
        self._warn, self._error = warn, error
        self._timer = timer
        self._inputs = ("pose", "wheels") if reference is None else ("pose", "wheels", "ref")
        self.pose = self.wheels = self.ref = None   # (stamp, payload)
        self.arrived = {"pose": None, "wheels": None, "ref": None}  # latest [s] on the clock
        self._offset_warned = set()
        self._said = {}             # log key -> when it was last said [s]
        self._sample_arrival = None  # sample-triggered: arrival of the last reading stepped on
        self._pose_reading = None    # free-running: (stamp, cycle) of the latest pose
        self._last_start = None      # free-running: the last tick [s]
        self._last_run = None        # the last cycle [s] (a longer gap restarts the law)
        self.wheel_faults = 0     # WheelFault bits of the latest wheel state
        self.refused = self.overruns = self.cycle = 0
        self.running = False
        self.hold = HoldReason.NONE
        self.clock = SampleClock(period)
        self.pairer = SamplePairer()

    # --------------------------------------------------------------- inputs
    def on_pose(self, got, reading=None, wheels=None, faults=0):
        """Take a pose: ``got`` ``(stamp [s], z)`` or None (refused: 0 V at once).

        ``reading`` is ``(stamp, cycle)`` of the hardware reading it came from
        (the stamp as the command will name it); ``wheels`` ``(stamp [s],
        omega)`` the wheel state it carries (None: pair it with the topic's),
        ``faults`` that wheel state's bits. Sample-triggered, it may step the law.
        """
        if self.sync is SyncMode.FREE_RUNNING or got is None:
            if reading is not None:
                self._pose_reading = reading
            self._keep("pose", got)
            return
        if wheels is not None:  # it carries its wheel state: no pairing, no wait for it
            self.wheel_faults = int(faults)
            self._on_sample((got, reading), wheels)
            return
        pair = self.pairer.add_pose(reading[1], (got, reading))
        if pair is not None:
            self._on_sample(*pair)

    def on_wheels(self, got, cycle=0, faults=None):
        """Take a wheel state ``got`` ``(stamp [s], omega)`` of reading ``cycle``, or None.

        ``faults`` are its bits (None: not known, as for a refused one).
        """
        if faults is not None:
            self.wheel_faults = int(faults)
        if self.sync is SyncMode.FREE_RUNNING or got is None:
            self._keep("wheels", got)
            return
        pair = self.pairer.add_wheels(cycle, got)
        if pair is not None:
            self._on_sample(*pair)

    def on_reference(self, got):
        """Take a reference ``(stamp [s], (ReferenceSample, name))``, or None (refused)."""
        self._keep("ref", got)

    def _keep(self, slot, got):
        if got is None:
            # A refused input also invalidates the previous one: 0 V, not stale data.
            self.refused += 1
            setattr(self, slot, None)
            self._say("refused", f"refused an invalid {slot} message", 1.0)
            if self.sync is SyncMode.SAMPLE_TRIGGERED and slot != "ref":
                self.pairer.reset()  # nothing paired with an older input
                self.run_cycle(self._now(), self.period)  # 0 V now, not at the watchdog
            return
        setattr(self, slot, got)
        self.arrived[slot] = self._now()
        self._check_offset(slot, got[0])

    def _check_offset(self, slot, stamp):
        """Warn once per input when its stamps sit far from its arrival (a clock offset)."""
        gap = self.arrived[slot] - stamp
        if abs(gap) > self.limits.input_timeout_s and slot not in self._offset_warned:
            self._offset_warned.add(slot)
            refused = abs(gap) > self.limits.stamp_tolerance_s
            self._warn(f"the {slot} arrives {gap:+.3f} s from its stamps (clock offset between "
                      f"hosts?): ages count from arrival; "
                      + ("beyond stamp_tolerance_s: refused, 0 V" if refused else "still taken"))

    def _say(self, key, text, throttle_s, error=False):
        """Log ``text`` unless the same ``key`` was said less than ``throttle_s`` ago."""
        now = self._now()
        last = self._said.get(key)
        if last is None or not 0.0 <= now - last < throttle_s:
            self._said[key] = now
            if error:
                self._error(text)
            else:
                self._warn(text)

    # ------------------------------------------------------------- judging
    def stale(self, now):
        """Return the names of the inputs a step at ``now`` [s] may not use."""
        timeout, tolerance = self.limits.input_timeout_s, self.limits.stamp_tolerance_s
        names = []
        for slot in self._inputs:
            item, arrived = getattr(self, slot), self.arrived[slot]
            if item is None or arrived is None or not (now - arrived <= timeout
                                                       and abs(arrived - item[0]) <= tolerance):
                names.append(slot)
        return names

    def hold_reason(self, stale):
        """Return the `HoldReason` of a cycle with ``stale`` inputs (NONE: the law may drive)."""
        f = self.wheel_faults
        if f & ESTOP_BITS:
            return HoldReason.ESTOP
        if f & BACKEND_BITS:
            return HoldReason.BACKEND_FAULT
        if f & INACTIVE_BITS:
            return HoldReason.INACTIVE
        if "pose" in stale or "wheels" in stale:
            # Samples came before and stopped: the hardware or the link to it is gone.
            return HoldReason.LINK_LOST if self.clock.last is not None \
                else HoldReason.INPUT_STALE
        if f & COMMAND_TIMEOUT_BITS:
            return HoldReason.COMMAND_TIMEOUT
        return HoldReason.INPUT_STALE if stale else HoldReason.NONE

    # ----------------------------------------------------------- the cycles
    def _on_sample(self, pose, wheels):
        """Sample-triggered: one law step on a reading (each reading once)."""
        got, reading = pose
        now = self._now()
        tolerance = self.limits.stamp_tolerance_s
        if not (abs(now - got[0]) <= tolerance and abs(now - wheels[0]) <= tolerance):
            # Refused (0 V at once, answering nothing) and kept from the clock: as its
            # newest reading, a stamp from the future made every real one after it "older"
            # and the law held 0 V for good (a single bad pose did it).
            self.pose, self.wheels = got, wheels
            self.arrived["pose"] = self.arrived["wheels"] = now
            self.pairer.reset()
            self.run_cycle(now, self.period)
            self._check_offset("pose", got[0])
            self._check_offset("wheels", wheels[0])
            return
        step = self.clock.accept(reading[1], got[0])
        if step is None:
            return  # seen already, or older than one seen
        self.pose, self.wheels = got, wheels
        self._sample_arrival = self.arrived["pose"] = self.arrived["wheels"] = now
        self.run_cycle(now, step.dt, reading, step.skipped)
        # Only warnings: after the command is out (`stale` judges the same gaps for it).
        self._check_offset("pose", got[0])
        self._check_offset("wheels", wheels[0])
        if step.cycle % 500 == 1 and abs(self.clock.rate_error()) > 0.2:  # rate_hz: a check
            self._say("rate", f"rate_hz is {1.0 / self.period:.1f} Hz but the hardware's "
                      f"readings come at {1.0 / self.clock.period:.1f} Hz: the law runs at "
                      "theirs", 10.0)

    def watchdog(self):
        """Sample-triggered: 0 V, HOLD_ZERO while no sample came for ``input_timeout_s``."""
        now = self._now()
        last = self._sample_arrival  # by arrival: the readings' stamps are the robot's clock
        if last is None or now - last > self.limits.input_timeout_s:
            self.run_cycle(now, self.period)

    def tick(self):
        """Free-running: one control cycle on the latest inputs."""
        now = self._now()
        dt = self.period
        if self._last_start is not None:
            interval = now - self._last_start
            if interval > 1.5 * self.period:
                self.overruns += 1
            dt = min(max(interval, 0.0), 3 * self.period)
        self._last_start = now
        self.run_cycle(now, dt, self._pose_reading if self.pose is not None else None)

    def run_cycle(self, now, dt, reading=None, skipped=0):
        """Judge the inputs, step the law (or hold 0 V), command and report.

        ``reading`` is ``(stamp, cycle)`` of the reading the command answers
        (None: none); ``skipped`` readings before this one count as an overrun.
        """
        t_start = self._timer()
        self.cycle += 1
        last, self._last_run = self._last_run, now
        stale = self.stale(now)
        hold = self.hold_reason(stale)
        if self.running and hold is HoldReason.NONE and last is not None \
                and now - last > self.limits.input_timeout_s:
            # No cycle at all that long (this process stopped, a starved core): no hold was
            # seen, but the law's state is that old. Restart it as after one (it drove 24 V).
            self.running = False
            self._say("gap", f"no cycle for {now - last:.2f} s: the law restarts", 1.0)
        out = None
        if hold is not HoldReason.NONE:
            status = ControllerStatus.HOLD_ZERO if self.running or self.cycle > 1 \
                else ControllerStatus.IDLE
            if self.running:
                what = ", ".join(stale) if stale else "the drives are off"
                self._say("hold", f"hold ({hold.name.lower()}: {what}): 0 V", 1.0)
                freeze = getattr(self.controller, "freeze", None)
                if freeze is not None:
                    freeze()  # nothing learns from a response to volts nobody applies
            self.running = False
            voltage = ZERO
        else:
            voltage = self._drive(now, dt)
        stamp, cycle = reading if reading is not None else (None, 0)
        out_t = now + self.limits.stamp_offset_s  # 0 but in tests of clock offsets
        self._command(voltage, cycle, stamp, out_t)
        if hold is HoldReason.NONE:
            out, status = self._finish()
            if status is ControllerStatus.ERROR and any(voltage):
                # It failed after the voltage went out: 0 V after all, as a stop (cycle 0:
                # the hardware takes it whatever it wrote for this reading).
                self._command(ZERO, 0, None, out_t)
            if out is not None:
                self._answered(out, stamp, cycle, out_t)
        compute = self._timer() - t_start
        if skipped > 0 or compute > self.clock.period:
            self.overruns += 1
        self.hold = hold
        self._report(CycleReport(out_t, status, out, compute, self.overruns, self.cycle, hold,
                                 self.pose, LimitFlags.INPUT_STALE if stale else None))

    # ------------------------------------------------------------- the law
    def _restart(self, meas):
        """(Re)start the law at the measured pose, its estimates kept; resume it."""
        self.controller.reset(meas, keep_estimates=True)
        if getattr(self.controller, "frozen", False):
            self.controller.resume()
        self.running = True

    def _drive(self, now, dt):
        """Step the law up to its voltage (`_finish` gets the output); return the voltage."""
        sample, restarted = self.reference.follow(self.ref, self.pose[0])
        meas = fast_frozen(Measurement, t=now, z=self.pose[1], omega=self.wheels[1])
        if not self.running or restarted:
            self._restart(meas)
            # dt since the last reading stepped on spans the hold: one period, not that
            # (its filters and estimates would take the whole hold as one step: 24 V).
            dt = min(dt, self.period)
        return self.controller.step_voltage(meas, sample, dt)

    def _finish(self):
        """Return ``(ControlOutput, ControllerStatus)`` of the step `_drive` began."""
        out = self.controller.finish_step()
        if self.controller.last_fault:
            self._say("fault", f"law fault: {self.controller.last_fault}: 0 V", 1.0, error=True)
            return out, ControllerStatus.ERROR
        return out, ControllerStatus.RUNNING

    def _answered(self, out, stamp, cycle, t):
        """After a law step's command: nothing more here (the excitation publishes its part)."""
