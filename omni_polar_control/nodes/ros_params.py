"""One parameter table per node: declaration with ranges, units, validation.

Each node lists its parameters once as `Param` rows; `declare_all` declares
them with a ``ParameterDescriptor`` (type, description with unit and default,
range, read-only) and `check_update` refuses NaN, inf, out-of-range and
read-only changes with a reason that names the parameter and the value.
"""

from rcl_interfaces.msg import SetParametersResult

from omni_polar_control.core.params.param_table import Param

__all__ = ["Param", "check_update", "declare_all"]


def declare_all(node, table):
    """Declare every row of ``table`` on ``node``; return ``{name: value}``.

    Raises
    ------
    ValueError
        If a value given at start (params file, ``--ros-args -p``) is invalid;
        the message names the parameter and the value.
    """
    values = {}
    for p in table:
        value = node.declare_parameter(p.name, p.default, p.descriptor()).value
        if isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            value = list(value)
        reason = p.check(value)
        if reason:
            raise ValueError(f"parameter {reason}")
        if isinstance(p.default, float):
            value = float(value)  # an integer given for a float ("rate_hz:=200")
        elif isinstance(p.default, list) and p.default and isinstance(p.default[0], float):
            value = [float(v) for v in value]
        values[p.name] = value
    return values


def check_update(table, params):
    """Validate a parameter update against ``table``: a ``SetParametersResult``."""
    rows = {p.name: p for p in table}
    for param in params:
        row = rows.get(param.name)
        if row is None:
            continue
        value = param.value
        if hasattr(value, "tolist"):
            value = value.tolist()
        reason = row.check(value)
        if reason:
            return SetParametersResult(successful=False, reason=reason)
    return SetParametersResult(successful=True)
