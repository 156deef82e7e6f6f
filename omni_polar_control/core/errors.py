"""Errors of the core: ``ValueError`` subclasses that name the bad argument."""


class OmniPolarError(ValueError):
    """Base class of every error the core raises for bad input."""


class ParameterError(OmniPolarError):
    """A parameter is out of range, non-finite or of the wrong shape.

    Parameters
    ----------
    name : str
        The argument or parameter name, e.g. ``"kp[1]"``.
    value : object
        The value that was refused.
    reason : str
        What the value must be, e.g. ``"must be > 0"``.
    """

    def __init__(self, name, value, reason):
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"{name} {reason}, got {value!r}")

    def __reduce__(self):
        # Rebuilt from its own fields (the default uses the one message argument): a
        # benchmark worker's error must reach the parent process intact.
        return type(self), (self.name, self.value, self.reason)


class ExpressionError(OmniPolarError):
    """A curve expression could not be parsed or uses something not allowed.

    Parameters
    ----------
    text : str
        The whole expression.
    position : int
        Character offset of the offending token (0-based), or -1.
    reason : str
        What is wrong.
    """

    def __init__(self, text, position, reason):
        self.text = text
        self.position = position
        self.reason = reason
        where = f" at position {position}" if position >= 0 else ""
        super().__init__(f"curve expression {text!r}: {reason}{where}")

    def __reduce__(self):
        return type(self), (self.text, self.position, self.reason)


def require_finite(name, value):
    """Return ``float(value)``, or raise `ParameterError` if it is not finite."""
    import math

    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be a number") from None
    if not math.isfinite(x):
        raise ParameterError(name, value, "must be finite")
    return x


def require_range(name, value, low=None, high=None, *, low_open=False, high_open=False):
    """Return ``float(value)`` checked against ``[low, high]`` (or open ends).

    Raises
    ------
    ParameterError
        If the value is not finite or outside the range; the message names
        ``name``, the value and the range.
    """
    x = require_finite(name, value)
    if low is not None and (x < low or (low_open and x == low)):
        raise ParameterError(name, value, f"must be {'>' if low_open else '>='} {low}")
    if high is not None and (x > high or (high_open and x == high)):
        raise ParameterError(name, value, f"must be {'<' if high_open else '<='} {high}")
    return x
