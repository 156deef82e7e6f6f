"""Counter values to wheel angles and speeds (HCTL-2032 32-bit counters).

The counters give unsigned 32-bit values that wrap. Increments are taken as
the modular difference ``((raw - prev + 2**31) mod 2**32) - 2**31``, i.e. the
two's-complement reading of the chips' counts (docs/hardware_notes.md notes this is an
inference from the public drivers, which return unsigned 32 bits); it is
exact as long as a wheel moves less than 2**31 counts in one cycle, which the
jump check below guarantees by a wide margin.

Counts per wheel turn: ``pulses_per_rev * 4 (4X decoding) * gear_ratio``, the
encoders sitting on the motor shafts (docs/hardware_notes.md: 300 pulses, r_g = 20 by
default, 24,000 counts/turn).
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.types import fast_frozen

_WRAP = 1 << 32
_HALF = 1 << 31


class EncoderFault(enum.IntFlag):
    """Per-reading faults of the decoder."""

    NONE = 0
    JUMP = 1  # an increment larger than the wheel can make in the elapsed time


@dataclass(frozen=True)
class EncoderConfig:
    """How the counters relate to the wheels.

    Attributes
    ----------
    pulses_per_rev : int
        Encoder lines per motor turn (300 on the paper's robot).
    quadrature : int
        Counts per line: 4 in the HCTL-2032's 4X mode.
    gear_ratio : float
        Motor turns per wheel turn, r_g (20 by default, docs/hardware_notes.md).
    signs : tuple of 3 ints
        +1 or -1 per wheel, so that a positive count increment means a
        positive wheel speed in the model's convention.
    max_wheel_speed : float
        Fastest physically possible wheel speed [rad/s]; an increment above
        ``max_wheel_speed * dt`` (plus ``jump_margin_counts``) is a fault.
    jump_margin_counts : int
        Allowance [counts] for timing jitter of the read.
    filter_tau : float
        Time constant [s] of a first-order low-pass on the speed; 0 = off.
    """

    pulses_per_rev: int = 300
    quadrature: int = 4
    gear_ratio: float = 20.0
    signs: tuple = (1, 1, 1)
    max_wheel_speed: float = 60.0
    jump_margin_counts: int = 50
    filter_tau: float = 0.0

    def __post_init__(self):
        require_range("pulses_per_rev", self.pulses_per_rev, 1)
        if self.quadrature not in (1, 2, 4):
            raise ParameterError("quadrature", self.quadrature, "must be 1, 2 or 4")
        require_range("gear_ratio", self.gear_ratio, 0.0, low_open=True)
        if len(self.signs) != 3 or any(s not in (1, -1) for s in self.signs):
            raise ParameterError("signs", self.signs, "must be three entries of +1 or -1")
        require_range("max_wheel_speed", self.max_wheel_speed, 0.0, low_open=True)
        require_range("jump_margin_counts", self.jump_margin_counts, 0)
        require_range("filter_tau", self.filter_tau, 0.0)

    @property
    def counts_per_rev(self):
        """Counts per wheel turn (float, since the gear ratio need not be whole)."""
        return self.pulses_per_rev * self.quadrature * self.gear_ratio

    @property
    def rad_per_count(self):
        """Wheel angle of one count [rad]."""
        return 2.0 * math.pi / self.counts_per_rev


def wrap_difference(new, old):
    """Return the signed 32-bit modular difference ``new - old``.

    Parameters
    ----------
    new, old : array_like of int, shape (n,)
        Raw unsigned 32-bit counter values.

    Returns
    -------
    numpy.ndarray of int64, shape (n,)
        Increments in [-2**31, 2**31).
    """
    n = np.asarray(new, dtype=np.int64) & (_WRAP - 1)
    o = np.asarray(old, dtype=np.int64) & (_WRAP - 1)
    return ((n - o + _HALF) % _WRAP) - _HALF


@dataclass(frozen=True)
class EncoderReading:
    """One decoded reading of the three counters.

    Tuples of Python numbers, not arrays: the reading is made once per sample
    on the way to the answer's write, where numpy's calls on 3 values cost more
    than the arithmetic (the message fields take the tuples as they are).

    Attributes
    ----------
    raw : tuple of 3 int
        Counter values as read, in [0, 2**32).
    counts : tuple of 3 int
        Unwrapped sign-corrected counts since `EncoderDecoder.reset`.
    angle : tuple of 3 float
        Wheel angles [rad].
    velocity : tuple of 3 float
        Wheel speeds [rad/s] (filtered if configured).
    delta : tuple of 3 int
        Sign-corrected increments accepted in this reading (0 where a jump
        was rejected).
    faults : EncoderFault
        JUMP if any wheel's increment was impossible.
    jump_mask : tuple of 3 bool
        Which wheels jumped.
    """

    raw: tuple
    counts: tuple
    angle: tuple
    velocity: tuple
    delta: tuple
    faults: EncoderFault
    jump_mask: tuple


class EncoderDecoder:
    """Turn successive raw counter readings into angles and speeds.

    A rejected jump is not accumulated (the count keeps its last good value
    and the new raw value becomes the reference), so one glitch does not
    corrupt the odometry by thousands of counts; the fault is reported and
    the node decides what to do.

    Parameters
    ----------
    config : EncoderConfig
    """

    def __init__(self, config=None):
        self.config = config or EncoderConfig()
        self._sign_list = [int(v) for v in self.config.signs]
        # Taken once (the config is frozen): its properties are a chain of calls.
        self._rpc = self.config.rad_per_count
        self._prev = None
        self._counts = [0, 0, 0]
        self._vel = [0.0, 0.0, 0.0]

    def reset(self, raw):
        """Take ``raw`` (3 ints) as the zero of the accumulated counts."""
        self._prev = _raw_list(raw)
        self._counts = [0, 0, 0]
        self._vel = [0.0, 0.0, 0.0]

    def rebase(self, raw):
        """Take ``raw`` (3 ints) as the reference of the next increment, counts kept.

        After a board reset (counters back at 0) or a replug, the next reading
        continues from the counts accumulated so far: the pose holds.
        """
        self._prev = _raw_list(raw)
        self._vel = [0.0, 0.0, 0.0]

    def held(self):
        """Return the last reading held: counts and angles kept, speeds 0, no increment."""
        counts, rpc = tuple(self._counts), self._rpc
        return EncoderReading(
            raw=tuple(self._prev or (0, 0, 0)), counts=counts,
            angle=tuple(c * rpc for c in counts), velocity=(0.0, 0.0, 0.0), delta=(0, 0, 0),
            faults=EncoderFault.NONE, jump_mask=(False, False, False))

    def max_increment(self, dt):
        """Largest plausible |increment| [counts] within ``dt`` [s]."""
        return self.config.max_wheel_speed * max(dt, 0.0) / self._rpc \
            + self.config.jump_margin_counts

    def update(self, raw, dt):
        """Decode one reading taken ``dt`` seconds after the previous one.

        Parameters
        ----------
        raw : sequence of 3 int
            Raw 32-bit counter values.
        dt : float
            Elapsed time since the previous reading [s], > 0.

        Returns
        -------
        EncoderReading
        """
        new = _raw_list(raw)
        if self._prev is None:
            self.reset(new)
        # Plain ints and floats, wheel by wheel (see EncoderReading).
        prev, counts, vel, signs = self._prev, self._counts, self._vel, self._sign_list
        limit = self.max_increment(dt)
        rpc = self._rpc
        tau = self.config.filter_tau
        a = 1.0 - math.exp(-dt / tau) if dt > 0 and tau > 0 else 0.0
        delta, jump = [0, 0, 0], [False, False, False]
        for i in range(3):
            d = (((new[i] - prev[i] + _HALF) % _WRAP) - _HALF) * signs[i]
            jump[i] = abs(d) > limit
            delta[i] = 0 if jump[i] else d
            counts[i] += delta[i]
            if dt > 0:
                # Exact discretisation of a first-order lag for a sample held over dt.
                speed = vel[i] if jump[i] else delta[i] * rpc / dt
                vel[i] = vel[i] + a * (speed - vel[i]) if tau > 0 else speed
        self._prev = new
        # fast_frozen: the dataclass's __init__ sets each field through object.__setattr__.
        return fast_frozen(
            EncoderReading,
            raw=tuple(new),
            counts=tuple(counts),
            angle=(counts[0] * rpc, counts[1] * rpc, counts[2] * rpc),
            velocity=tuple(vel),
            delta=tuple(delta),
            faults=EncoderFault.JUMP if True in jump else EncoderFault.NONE,
            jump_mask=tuple(jump),
        )


def _raw_list(raw):
    """Return 3 counter values as Python ints in [0, 2**32); raise if not 3."""
    try:
        out = [int(v) & (_WRAP - 1) for v in raw]
    except TypeError:
        raise ParameterError("raw", raw, "must have 3 entries") from None
    if len(out) != 3:
        raise ParameterError("raw", raw, "must have 3 entries")
    return out
