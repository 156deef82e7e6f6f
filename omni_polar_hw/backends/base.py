"""The one interface every hardware backend implements.

A backend owns the device: ``open`` it, ``read_counts`` (three raw 32-bit
counter values), ``write_outputs`` (a `DacCommand`: codes and direction
bits), ``health`` and ``close``. Hardware-specific imports stay inside each
backend module. Errors that mean "the device is gone or lying" are
`BackendError`; the node turns them into a BACKEND fault and 0 V. A
`RecoverableError` (the serial board's reset or lost link) the node may mend
by `Backend.reopen` instead (`omni_polar_hw.hw_recovery`).
"""

import abc
import enum
from dataclasses import dataclass


class BackendError(RuntimeError):
    """The backend cannot do what was asked (device missing, silent, garbled)."""


class BoardFault(enum.Enum):
    """A device fault a reopen can mend (`RecoverableError`); values name it in logs."""

    RESET = "board_reset"  # the board answers as after power-up: unconfigured, counters 0
    LINK_LOST = "link_lost"  # the port went away (unplugged) or the board fell silent


class RecoverableError(BackendError):
    """A `BackendError` that reopening the device may mend (`BoardFault` in ``fault``)."""

    def __init__(self, fault, text):
        super().__init__(text)
        self.fault = BoardFault(fault)


class BackendStatus(enum.Enum):
    """Coarse state reported in diagnostics."""

    CLOSED = "closed"
    OK = "ok"
    DEGRADED = "degraded"  # answered, but only after retries / resyncs
    FAILED = "failed"


@dataclass(frozen=True)
class BackendHealth:
    """A backend's view of itself.

    Attributes
    ----------
    status : BackendStatus
    message : str
        Human-readable detail for /diagnostics.
    errors : int
        Errors seen since open (retries, CRC failures, ...).
    details : dict of str to str
        Extra key/values for /diagnostics.
    """

    status: BackendStatus
    message: str = ""
    errors: int = 0
    details: dict = None


class Backend(abc.ABC):
    """Abstract hardware backend (see module docstring)."""

    #: Short name used in parameters and diagnostics.
    name = "abstract"
    #: Where in `read_counts` the counters latch, as a fraction of its duration: the
    #: reading's stamp and the start of its read->write latency. 0: as it begins (a
    #: register read whose first access latches; the sim, which steps its plant to that
    #: instant first); 0.5: a request a board answers (it latches on the request's
    #: arrival, about half the round trip in).
    latch_fraction = 0.0
    #: Where in `write_outputs` the outputs take the new values, as a fraction of its
    #: duration: the end of the answer's read->write latency. 1: when it returns (the
    #: default: a register write); 0: as it begins (the sim, whose plant takes the
    #: voltage from the instant the call reads its clock); 0.5: a request a board
    #: applies on arrival and then acknowledges.
    apply_fraction = 1.0

    @abc.abstractmethod
    def open(self):
        """Acquire the device; raise `BackendError` with a clear reason if impossible."""

    @abc.abstractmethod
    def read_counts(self):
        """Return the three raw counter values (ints in [0, 2**32)) as a tuple."""

    @abc.abstractmethod
    def write_outputs(self, command):
        """Write a `omni_polar_hw.outputs.DacCommand` to the three channels."""

    @abc.abstractmethod
    def health(self):
        """Return a `BackendHealth`."""

    @abc.abstractmethod
    def close(self):
        """Release the device (callers write 0 V first). Safe to call twice."""

    def reopen(self):
        """Close and open again (a `RecoverableError` being mended); raise `BackendError`."""
        self.close()
        self.open()

    def true_pose(self):
        """Return the true pose ``(x, y, theta)`` [m, m, rad], or None off the simulator."""
        return None

    def idle(self, next_read=None):
        """Use a quiet moment between an answer and the next read (no-op on hardware).

        ``next_read``: the monotonic instant [s] of the next read when nothing but a
        stop can be written before it, else None. The sim advances its plant here
        (to that instant when given, else to now), so the next `read_counts`, which
        is on the sample's path, has no integration left. The hardware node calls
        it only for a backend that overrides it.
        """
        return None

    def __enter__(self):
        self.open()
        return self

    def __exit__(self, *exc):
        self.close()
        return False
