"""Model volts to DAC codes: per-channel maps, clamping, slew limit, validation.

The controller speaks in the model voltage U of Eq. 11 (±24 V on the paper's
robot). The card speaks in its own output range (e.g. ±10 V on a PIO-DA
channel, 14-bit codes) and the drivers may want either a bipolar voltage or
a magnitude with a separate direction input (common on brushless drivers
taking speed commands). This module is the one place where that map lives;
every backend receives a `DacCommand` built here, so the sim sees the same
quantisation as the card.
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.types import fast_frozen, floats3_or_none


class OutputMode(enum.Enum):
    """How a channel drives its motor driver."""

    BIPOLAR = "bipolar"
    MAGNITUDE_DIRECTION = "magnitude_direction"

    @classmethod
    def parse(cls, text):
        """Return the mode named ``text`` or raise `ParameterError`."""
        try:
            return cls(str(text).strip().lower())
        except ValueError:
            names = ", ".join(m.value for m in cls)
            raise ParameterError("output_mode", text, f"must be one of {names}") from None


class CommandRefusal(enum.Enum):
    """Why a voltage command was refused (or NONE)."""

    NONE = 0
    WRONG_LENGTH = 1
    NOT_NUMERIC = 2
    NON_FINITE = 3


def _code_of(v, low, span, levels, top):
    """Return the nearest valid code of a card voltage ``v`` [V] (range ``low`` + ``span``)."""
    return min(max(round((v - low) / span * levels), 0), top)


def _card_volts_of(code, low, span, levels):
    """Return the card voltage [V] of ``code``."""
    return low + span * code / levels


def _directed(u, direction, high_is_negative):
    """Return magnitude ``u`` signed by a direction bit (magnitude/direction mode)."""
    return -abs(u) if bool(direction) == high_is_negative else abs(u)


@dataclass(frozen=True)
class ChannelMap:
    """The map of one channel from model volts to a DAC code.

    Attributes
    ----------
    mode : OutputMode
    model_limit : float
        |U| is clamped to this [V, model]; it maps to ``card_full_scale``.
    card_full_scale : float
        Card output [V] for ``U = model_limit`` (> 0).
    card_min, card_max : float
        Card output [V] at code 0 and at code ``2**bits`` (the jumpered
        range: ±10 V bipolar, 0–10 V unipolar, ...).
    bits : int
        DAC resolution (14 on the PIO-DA cards).
    sign : int
        +1, or -1 when the driver's wiring reverses the motor.
    direction_high_is_negative : bool
        In MAGNITUDE_DIRECTION mode: the direction bit is set for U < 0 if
        True (else for U > 0).
    """

    mode: OutputMode = OutputMode.BIPOLAR
    model_limit: float = 24.0
    card_full_scale: float = 10.0
    card_min: float = -10.0
    card_max: float = 10.0
    bits: int = 14
    sign: int = 1
    direction_high_is_negative: bool = True

    def __post_init__(self):
        require_range("model_limit", self.model_limit, 0.0, low_open=True)
        require_range("card_full_scale", self.card_full_scale, 0.0, low_open=True)
        require_range("bits", self.bits, 1, 24)
        if not self.card_max > self.card_min:
            raise ParameterError("card_max", self.card_max, f"must be > card_min {self.card_min}")
        if self.sign not in (1, -1):
            raise ParameterError("sign", self.sign, "must be +1 or -1")
        low = 0.0 if self.mode is OutputMode.MAGNITUDE_DIRECTION else -self.card_full_scale
        if low < self.card_min or self.card_full_scale > self.card_max:
            raise ParameterError(
                "card_full_scale", self.card_full_scale,
                f"must fit the card range [{self.card_min}, {self.card_max}] V",
            )

    @property
    def max_code(self):
        """Largest valid code, ``2**bits - 1``."""
        return (1 << self.bits) - 1

    def code_of_card_volts(self, v):
        """Return the nearest valid code for a card voltage ``v`` [V]."""
        return _code_of(v, self.card_min, self.card_max - self.card_min, 1 << self.bits,
                        self.max_code)

    def card_volts_of_code(self, code):
        """Return the card voltage [V] of ``code``."""
        return _card_volts_of(code, self.card_min, self.card_max - self.card_min,
                              1 << self.bits)


@dataclass(frozen=True)
class DacCommand:
    """What a backend writes: one code and one direction bit per channel.

    Attributes
    ----------
    codes : tuple of 3 int
        DAC codes, each in ``[0, 2**bits - 1]``.
    directions : tuple of 3 bool
        Direction bits (always False in BIPOLAR mode).
    volts : tuple of 3 float
        Model voltages [V] these codes represent (after clamping and
        quantisation): what is reported as applied.
    """

    codes: tuple
    directions: tuple
    volts: tuple


class OutputStage:
    """Encode model voltages with one `ChannelMap` per wheel.

    Parameters
    ----------
    maps : sequence of 3 ChannelMap
    """

    def __init__(self, maps=None):
        maps = tuple(maps) if maps is not None else (ChannelMap(),) * 3
        if len(maps) != 3:
            raise ParameterError("maps", maps, "must have 3 channel maps")
        self.maps = maps
        self.limits = np.array([m.model_limit for m in maps])
        self._constants = [
            (m.sign, m.model_limit, m.card_full_scale / m.model_limit,
             m.mode is OutputMode.BIPOLAR, m.direction_high_is_negative, m.card_min,
             m.card_max - m.card_min, 1 << m.bits, m.max_code, m.card_full_scale)
            for m in maps]

    def encode(self, volts):
        """Return the `DacCommand` for ``volts`` (shape (3,), model V).

        Values are clamped to each channel's ``model_limit``; a non-finite
        entry becomes 0 V (callers validate first; this is the last line).
        """
        # Plain floats and each channel's constants taken once (`_constants`): on the
        # command path numpy's calls on 3 values and the attribute lookups cost more than
        # the arithmetic. The ChannelMap methods' own functions, so the same codes.
        u = _floats3(volts)
        codes, dirs, applied = [], [], []
        for x, (sign, lim, scale, bipolar, neg, low, span, levels, top, full) in zip(
                u, self._constants):
            if not math.isfinite(x):
                x = 0.0
            ui = sign * min(max(x, -lim), lim)
            v = ui * scale if bipolar else abs(ui) * scale
            code = _code_of(v, low, span, levels, top)
            d = not bipolar and ui != 0 and (ui < 0) == neg
            out = _card_volts_of(code, low, span, levels) * lim / full
            if not bipolar:
                out = _directed(out, d, neg)
            codes.append(int(code))
            dirs.append(bool(d))
            applied.append(sign * out)
        return fast_frozen(DacCommand, codes=tuple(codes), directions=tuple(dirs),
                           volts=tuple(applied))  # no __init__ per field on the command path

    def decode_channel(self, i, code, direction):
        """Return the model voltage [V] that ``code`` and ``direction`` apply on wheel ``i``."""
        m = self.maps[i]
        card = m.card_volts_of_code(code)
        u = card * m.model_limit / m.card_full_scale
        if m.mode is OutputMode.MAGNITUDE_DIRECTION:
            u = _directed(u, direction, m.direction_high_is_negative)
        return m.sign * u

    def decode(self, command):
        """Return the model voltages [V], shape (3,), that a `DacCommand` applies."""
        return np.array(
            [self.decode_channel(i, c, d)
             for i, (c, d) in enumerate(zip(command.codes, command.directions))]
        )

    def zero(self):
        """Return the command for 0 V on every wheel."""
        return self.encode((0.0, 0.0, 0.0))


def validate_command(values, n=3):
    """Check a voltage command before anything uses it.

    Parameters
    ----------
    values : object
        Whatever arrived (a sequence of numbers, normally).
    n : int
        Required length.

    Returns
    -------
    (list of float or None, CommandRefusal)
        The command as ``n`` Python floats [V] and NONE, or None and the reason.
    """
    try:
        seq = list(values)
    except TypeError:
        return None, CommandRefusal.NOT_NUMERIC
    if len(seq) != n:
        return None, CommandRefusal.WRONG_LENGTH
    out = []
    for v in seq:
        if isinstance(v, (bool, np.bool_)):
            return None, CommandRefusal.NOT_NUMERIC
        try:
            x = float(v)
        except (TypeError, ValueError, OverflowError):
            return None, CommandRefusal.NOT_NUMERIC
        if not math.isfinite(x):
            return None, CommandRefusal.NON_FINITE
        out.append(x)
    return out, CommandRefusal.NONE


class SlewLimiter:
    """Limit the rate of change of normal commands [V/s].

    Safety stops do not go through `step`: they call `reset` with zeros, so
    0 V is applied at once.

    Parameters
    ----------
    rate : float
        Largest |dU/dt| [V/s]; ``inf`` or 0 disables the limit.
    """

    def __init__(self, rate):
        rate = float(rate)
        if math.isnan(rate) or rate < 0:
            raise ParameterError("slew_rate", rate, "must be >= 0 (0 or inf: off)")
        self.rate = math.inf if rate == 0 else rate
        self._value = [0.0, 0.0, 0.0]

    @property
    def value(self):
        """The last value [V], shape (3,) (a copy)."""
        return np.array(self._value)

    def reset(self, value=None):
        """Jump to ``value`` (default zeros) without limiting."""
        self._value = [0.0, 0.0, 0.0] if value is None else _floats3(value)

    def step(self, target, dt):
        """Move toward ``target`` (3 values) by at most ``rate * dt``; return the new value.

        Returns a list of 3 floats [V]: plain floats on the command path, where
        numpy's calls on 3 values cost more than the arithmetic (the same IEEE
        operations, NaN propagating alike).
        """
        target = _floats3(target)
        if math.isinf(self.rate):
            self._value = target
        else:
            d = self.rate * max(float(dt), 0.0)
            self._value = [v + min(max(t - v, -d), d) for t, v in zip(target, self._value)]
        return list(self._value)


def _floats3(values):
    """Return 3 values as a new list of Python floats (ParameterError if not 3 numbers)."""
    out = floats3_or_none(np.ravel(values) if isinstance(values, np.ndarray) else values)
    if out is None:
        raise ParameterError("values", values, "must be 3 numbers")
    return out
