"""A node's parameter table, row by row, free of ROS at import.

`Param` is one row: name, default (its Python type is the ROS type),
description, SI unit, range, read-only, choices, array length. ``check``
says why a value is refused (naming the parameter and the value);
``descriptor`` builds the ``ParameterDescriptor`` (type, description with
unit and default, range) and imports ``rcl_interfaces`` only then, so the
tables of ROS-free modules (``omni_polar_hw.node_config``) use it too.
Declaring and run-time validation are in `omni_polar_control.nodes.ros_params`.
"""

import math
from dataclasses import dataclass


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
        if scalar and self.low is not None and self.high is not None:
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
