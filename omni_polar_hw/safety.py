"""The hardware node's command handling and safety logic, free of ROS.

`CommandGate` decides, once per cycle, which voltages reach the DAC. Every
path that is not a fresh, valid command while active and not stopped gives
0 V at once (bypassing the slew limit): no command yet, a command older than
``command_timeout_s``, a refused command, the latched e-stop, a latched fault.
Being pure, it is fuzzed in-process (test_hw_safety.py).
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import require_range
from omni_polar_control.core.types import fast_frozen
from omni_polar_hw.outputs import CommandRefusal, OutputStage, SlewLimiter, validate_command


class Fault(enum.IntFlag):
    """Fault bits; the numbers are ``WheelState.FAULT_*``."""

    NONE = 0
    COUNTER_JUMP = 1
    COUNTER_FROZEN = 2
    BACKEND = 4
    COMMAND_TIMEOUT = 8
    COMMAND_INVALID = 16
    ESTOP = 32
    OVERRUN = 64
    INACTIVE = 128  # only in the last wheel state before the node leaves its active state
    BOARD_RESET = 256  # the board came back unconfigured (a reset): reconfigured, rebased
    LINK_LOST = 512  # the board's port went away or fell silent: reconnecting


#: Faults that stop the node (0 V, error state) until it is reconfigured.
LATCHING = Fault.COUNTER_FROZEN | Fault.BACKEND


@dataclass(frozen=True)
class SafetyConfig:
    """Limits of the command path.

    Attributes
    ----------
    command_timeout_s : float
        Age [s] beyond which the last command is replaced by 0 V, counted from
        its arrival on this node's clock (the sender's clock may be another
        host's, offset by any amount).
    stamp_tolerance_s : float
        A command whose stamp is further than this [s] from its arrival time
        (either way) is not taken: a clock that far off, or a command that old,
        is not a fresh word from the controller. Wider than the offsets seen
        between hosts (0.5 s) and far wider than any path delay.
    slew_rate : float
        Largest |dU/dt| [V/s] of normal commands; 0 = no limit.
    frozen_voltage : float
        |U| [V] at or above which a wheel must turn (not a holding voltage).
    frozen_cycles : int
        Consecutive cycles with |U| >= ``frozen_voltage`` and no count
        change on that wheel that make a COUNTER_FROZEN fault; 0 = off.
    """

    command_timeout_s: float = 0.2
    stamp_tolerance_s: float = 0.75
    slew_rate: float = 480.0
    frozen_voltage: float = 6.0
    frozen_cycles: int = 50

    def __post_init__(self):
        require_range("command_timeout_s", self.command_timeout_s, 0.0, low_open=True)
        require_range("stamp_tolerance_s", self.stamp_tolerance_s, 0.0, low_open=True)
        require_range("slew_rate", self.slew_rate, 0.0)
        require_range("frozen_voltage", self.frozen_voltage, 0.0, low_open=True)
        require_range("frozen_cycles", self.frozen_cycles, 0)


@dataclass(frozen=True)
class CycleOutput:
    """What one cycle writes and why.

    Attributes
    ----------
    command : omni_polar_hw.outputs.DacCommand or None
        Codes to write; ``command.volts`` are the applied model volts [V].
        None: write nothing, the DAC holds (``step(..., hold=True)``).
    faults : Fault
        Bits describing this cycle.
    safety_stop : bool
        True when 0 V was forced (slew limit bypassed).
    """

    command: object
    faults: Fault
    safety_stop: bool


class CommandGate:
    """Validate, age and limit voltage commands; latch e-stop and faults.

    Parameters
    ----------
    config : SafetyConfig
    stage : OutputStage
        The volts-to-codes map, used for every write including 0 V.
    """

    def __init__(self, config=None, stage=None):
        self.config = config or SafetyConfig()
        self.stage = stage or OutputStage()
        self.slew = SlewLimiter(self.config.slew_rate)
        self.active = False
        self.estopped = False
        self.latched = Fault.NONE
        self.suspended = Fault.NONE  # a fault being mended (`suspend`): 0 V, not latched
        self._cmd = None
        self._cmd_time = -math.inf
        self.last_stamp_gap = math.nan  # arrival - stamp of the last command [s] (diagnostics)
        self._invalid = False
        self._timed_out = True
        self._frozen_run = [0, 0, 0]  # cycles driven without a count, per wheel
        self._last_volts = [0.0, 0.0, 0.0]  # what the last write applied [V]
        self._limits = self.stage.limits.tolist()
        self.counts = {"commands": 0, "refused": 0, "timeouts": 0, "ignored": 0, "estops": 0,
                       "far_stamps": 0}

    # -- inputs ---------------------------------------------------------------
    def submit(self, values, now, stamp_age=None):
        """Offer a command received at monotonic time ``now`` [s].

        Parameters
        ----------
        values : object
            The voltages as they arrived.
        now : float
            Receipt time [s] on the loop's monotonic clock.
        stamp_age : float or None
            Arrival time minus the command's own stamp [s], if known. Not an
            age (the stamp is the sender's clock): beyond ``stamp_tolerance_s``
            either way the command is not taken (the last one ages on).

        Returns
        -------
        CommandRefusal
            NONE if accepted; the reason otherwise (the command is then
            replaced by 0 V until a valid one arrives).
        """
        if not self.active or self.estopped or self.latched or self.suspended:
            self.counts["ignored"] += 1
            return CommandRefusal.NONE
        u, why = validate_command(values)
        if why is not CommandRefusal.NONE:
            self.counts["refused"] += 1
            self._invalid = True
            self._cmd = None
            return why
        if stamp_age is not None:
            self.last_stamp_gap = float(stamp_age)
        if stamp_age is not None and not abs(stamp_age) <= self.config.stamp_tolerance_s:
            self.counts["far_stamps"] += 1  # nan too: no judgement possible, not fresh
            return CommandRefusal.NONE
        self.counts["commands"] += 1
        self._invalid = False
        self._cmd = u
        self._cmd_time = now
        return CommandRefusal.NONE

    def estop(self):
        """Latch the e-stop: 0 V from the next write on, commands ignored."""
        if not self.estopped:
            self.counts["estops"] += 1
        self.estopped = True
        self._drop_command()

    def clear_estop(self):
        """Release the e-stop (the only way out); the robot stays at 0 V until a new command."""
        self.estopped = False
        self._drop_command()

    def latch_fault(self, fault):
        """Latch a fault (e.g. BACKEND): 0 V until `reset`."""
        self.latched |= Fault(fault)
        self._drop_command()

    def suspend(self, faults):
        """Hold 0 V and ignore commands for ``faults`` (a fault being mended) until `resume`."""
        self.suspended = Fault(faults)
        self._drop_command()

    def resume(self):
        """End a `suspend`: 0 V until a new command, which the slew limit takes from 0 V."""
        self.suspended = Fault.NONE
        self._drop_command()

    def set_active(self, active):
        """Enter or leave the active state; either way the last command is dropped."""
        self.active = bool(active)
        self._drop_command()

    def reset(self):
        """Forget latched faults and state (on reconfigure)."""
        self.latched = Fault.NONE
        self._frozen_run = [0, 0, 0]
        self._drop_command()

    def _drop_command(self):
        self._cmd = None
        self._cmd_time = -math.inf
        self.slew.reset()

    # -- one cycle ------------------------------------------------------------
    def check_frozen(self, counts_delta):
        """Update the frozen-counter watch with this cycle's count increments.

        The voltages judged are those applied in the previous cycle, which
        the counts just read reflect.

        Parameters
        ----------
        counts_delta : sequence of 3 int
            This reading's accepted count increments.

        Returns
        -------
        tuple of 3 bool
            The wheels that froze.
        """
        n = self.config.frozen_cycles
        level = self.config.frozen_voltage
        # Plain ints and floats: on the sample path numpy's calls on 3 values cost more
        # than the comparisons (measured alone: ~11 us against ~5 us per cycle).
        delta = counts_delta.tolist() if isinstance(counts_delta, np.ndarray) \
            else counts_delta
        volts = self._last_volts
        run = self._frozen_run
        for i in range(3):
            run[i] = run[i] + 1 if abs(volts[i]) >= level and delta[i] == 0 else 0
        frozen = (n > 0 and run[0] >= n, n > 0 and run[1] >= n, n > 0 and run[2] >= n)
        if True in frozen:
            self.latch_fault(Fault.COUNTER_FROZEN)
        return frozen

    def step(self, now, dt, hold=False):
        """Decide this cycle's write.

        Parameters
        ----------
        now : float
            Monotonic time [s] of this cycle (or of a command's arrival).
        dt : float
            Time since the previous write [s] (for the slew limit).
        hold : bool
            The sample-triggered cycle: when the command may stand, write
            nothing (the DAC holds what the last command set; commands are
            written when they arrive) and return ``command=None``. A stop is
            returned (0 V) all the same.

        Returns
        -------
        CycleOutput
        """
        faults = Fault.NONE
        stop = True
        if self.estopped:
            faults |= Fault.ESTOP
        if self.latched:
            faults |= self.latched
        if self.suspended:
            faults |= self.suspended
        if self._invalid:
            faults |= Fault.COMMAND_INVALID
        fresh = self._cmd is not None and (now - self._cmd_time) <= self.config.command_timeout_s
        if self.active and not (self.estopped or self.latched or self.suspended
                                or self._invalid):
            if fresh:
                stop = False
                self._timed_out = False
            else:
                faults |= Fault.COMMAND_TIMEOUT
                if not self._timed_out:
                    self.counts["timeouts"] += 1
                self._timed_out = True
                self._cmd = None
        if stop:
            self.slew.reset()
            cmd = self.stage.zero()
        elif hold:
            return fast_frozen(CycleOutput, command=None, faults=faults, safety_stop=False)
        else:
            dt = float(dt) if math.isfinite(dt) and dt > 0 else 0.0
            # Clamp before the slew so it never winds up; plain floats, as in check_frozen.
            u = [min(max(x, -m), m) for x, m in zip(self._cmd, self._limits)]
            cmd = self.stage.encode(self.slew.step(u, dt))
        self._last_volts = cmd.volts
        # fast_frozen: twice per sample on the way to the write (no __init__ per field).
        return fast_frozen(CycleOutput, command=cmd, faults=faults, safety_stop=stop)
