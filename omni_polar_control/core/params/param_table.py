"""A node's parameter table, row by row, free of ROS at import.

`Param` is one row: name, default (its Python type is the ROS type),
description, SI unit, range, read-only, choices, array length, whether inf
means "no limit", and ``when``: the values of the node's selector rows (the
law, the backend, the plant) under which the row is read at all. ``check``
says why a value is refused (naming the parameter and the value);
``descriptor`` builds the ``ParameterDescriptor`` (type, description with
unit and default, range) and imports ``rcl_interfaces`` only then, so the
tables of ROS-free modules (``omni_polar_hw.node_config``) use it too.
Declaring and run-time validation are in `omni_polar_control.nodes.ros_params`.

The schema functions below are the one mapping from rows to configurations:
`select` keeps the rows a selection reads, `refuse_unread` refuses a value
given for any other row (naming the parameter, the value and what does not
read it), `coerce` types a value as its row, and `fields_from` turns
``{name: value}`` into a dataclass's keyword arguments.
"""

import math
from dataclasses import dataclass, fields

from omni_polar_control.core.errors import ParameterError

#: The one encoding of "no limit" for a limit row with ``unlimited=True``.
UNLIMITED = math.inf


@dataclass(frozen=True)
class Param:
    """One row of a node's parameter table.

    Attributes
    ----------
    name : str
        Parameter name.
    default : bool, int, float, str or list
        Default value; its Python type fixes the ROS type.
    description : str
        What it means.
    unit : str
        SI unit, or ``"-"`` for none.
    low, high : float or None
        Inclusive range for numbers (each element for arrays).
    read_only : bool
        Geometry and wiring: fixed after start.
    choices : tuple of str
        Allowed values of a string parameter (empty: any).
    length : int or None
        Required length of an array parameter.
    unlimited : bool
        The value ``inf`` (`UNLIMITED`) is accepted and means no limit.
    when : tuple of (str, tuple of str)
        ``(selector row, values)`` pairs: the row is read (declared) only
        while every selector has one of its values; empty = always.
    """

    name: str
    default: object
    description: str
    unit: str = "-"
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    choices: tuple = ()
    length: int | None = None
    unlimited: bool = False
    when: tuple = ()

    def applies(self, selection):
        """Return whether the row is read under ``selection`` ({selector row: value})."""
        return all(selection.get(name) in values for name, values in self.when)

    def ros_type(self):
        """Return the ``ParameterType`` constant of the default's type."""
        from rcl_interfaces.msg import ParameterType

        d = self.default
        if isinstance(d, bool):
            return ParameterType.PARAMETER_BOOL
        if isinstance(d, int):
            return ParameterType.PARAMETER_INTEGER
        if isinstance(d, float):
            return ParameterType.PARAMETER_DOUBLE
        if isinstance(d, str):
            return ParameterType.PARAMETER_STRING
        if isinstance(d, (list, tuple)) and d and isinstance(d[0], str):
            return ParameterType.PARAMETER_STRING_ARRAY
        if isinstance(d, (list, tuple)) and d and isinstance(d[0], int):
            return ParameterType.PARAMETER_INTEGER_ARRAY
        return ParameterType.PARAMETER_DOUBLE_ARRAY

    def descriptor(self):
        """Return the ``ParameterDescriptor`` shown by ``ros2 param describe``."""
        from rcl_interfaces.msg import (
            FloatingPointRange,
            IntegerRange,
            ParameterDescriptor,
            ParameterType,
        )

        rng = ""
        if self.low is not None or self.high is not None:
            rng = f"; range [{self.low}, {self.high}]"
        if self.choices:
            rng = f"; one of {', '.join(self.choices)}"
        if self.unlimited:
            rng += "; inf = unlimited"
        # Floats take integers too ("rate_hz:=200", "ros2 param set ... k1 4"):
        # dynamic typing lets them through; `check` still refuses other types.
        floats = self.ros_type() in (ParameterType.PARAMETER_DOUBLE,
                                     ParameterType.PARAMETER_DOUBLE_ARRAY)
        desc = ParameterDescriptor(
            name=self.name, type=self.ros_type(), read_only=self.read_only,
            description=f"{self.description} [{self.unit}] (default {self.default!r}{rng})",
            dynamic_typing=floats,
        )
        scalar = self.ros_type() in (ParameterType.PARAMETER_DOUBLE,
                                     ParameterType.PARAMETER_INTEGER)
        # An unlimited row has no descriptor range: rclpy would refuse inf (`check` keeps it).
        if scalar and not self.unlimited and self.low is not None and self.high is not None:
            if self.ros_type() == ParameterType.PARAMETER_DOUBLE:
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
            else:
                desc.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
        return desc

    def check(self, value):
        """Return None if ``value`` is acceptable, else the reason it is not."""
        if not self._type_ok(value):
            return f"{self.name} must be of the type of {self.default!r}, got {value!r}"
        values = list(value) if isinstance(value, (list, tuple)) else [value]
        if self.length is not None and isinstance(value, (list, tuple)) \
                and len(values) != self.length:
            return f"{self.name} must have {self.length} entries, got {len(values)}"
        if self.choices and value not in self.choices:
            return f"{self.name} must be one of {', '.join(self.choices)}, got {value!r}"
        for v in values:
            if isinstance(v, bool) or isinstance(v, str):
                continue
            if self.unlimited and v == UNLIMITED:
                continue
            if isinstance(v, float) and not math.isfinite(v):
                return f"{self.name} must be finite, got {value!r}"
            if self.low is not None and v < self.low:
                return f"{self.name} must be >= {self.low} {self.unit}, got {value!r}"
            if self.high is not None and v > self.high:
                return f"{self.name} must be <= {self.high} {self.unit}, got {value!r}"
        return None

    def _type_ok(self, value):
        d = self.default
        if isinstance(d, (list, tuple)):
            return isinstance(value, (list, tuple)) and all(
                _scalar_ok(d[0] if d else 0.0, v) for v in value)
        return _scalar_ok(d, value)


def _scalar_ok(default, v):
    if isinstance(default, bool) or isinstance(default, str) or isinstance(default, int):
        return type(v) is type(default)
    # A float parameter: any number but a bool.
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def coerce(row, value):
    """Return ``value`` typed as ``row``'s default (an int for a float, a list for an array)."""
    if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
        value = list(value)
    if isinstance(row.default, float) and isinstance(value, (int, float)) \
            and not isinstance(value, bool):
        return float(value)  # an integer given for a float ("rate_hz:=200")
    if isinstance(row.default, list) and row.default and isinstance(row.default[0], float):
        return [float(v) for v in value]
    return value


def select(table, selection):
    """Return the rows of ``table`` read under ``selection`` ({selector row: value})."""
    return tuple(p for p in table if p.applies(selection))


def refuse_unread(table, selection, given, what):
    """Raise if ``given`` sets a row of ``table`` that ``selection`` does not read.

    Parameters
    ----------
    table : sequence of Param
        The node's whole table.
    selection : dict
        ``{selector row: value}`` (the law, the backend, the plant).
    given : dict
        ``{name: value}`` set for the node (a params file, ``-p``).
    what : callable
        ``what(row) -> str``: the law or plant that does not read ``row``,
        for the message.

    Raises
    ------
    ParameterError
        Naming the parameter, the value and what does not read it.
    """
    for p in table:
        if p.name in given and not p.applies(selection):
            raise ParameterError(p.name, given[p.name], f"is not read by {what(p)}: remove it")


def defaults(table):
    """Return ``{name: default}`` of ``table``."""
    return {p.name: p.default for p in table}


def fields_from(cls, values, prefix="", names=None):
    """Return the keyword arguments of dataclass ``cls`` that ``values`` sets.

    Field ``f`` takes ``values[prefix + f]`` (or ``values[names[f]]``) when
    present; arrays become tuples (`coerce` gave them their rows' element type).
    """
    names = names or {}
    out = {}
    for f in fields(cls):
        key = names.get(f.name, prefix + f.name)
        if key in values:
            v = values[key]
            out[f.name] = tuple(v) if isinstance(v, list) else v
    return out
