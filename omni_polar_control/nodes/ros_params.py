"""One parameter table per node: declaration with ranges, units, validation.

Each node lists its parameters once as `Param` rows; `declare_all` declares
them with a ``ParameterDescriptor`` (type, description with unit and default,
range, read-only) and `check_update` refuses NaN, inf, out-of-range and
read-only changes with a reason that names the parameter and the value.
`given_values` is what the node was handed at start (its params-file
sections, ``/**`` included, and ``-p``): the tables' `refuse_unread` refuses
those the selected law or plant does not read, so none is silently ignored.
"""

from rcl_interfaces.msg import SetParametersResult

from omni_polar_control.core.params.param_table import Param, coerce

__all__ = ["Param", "check_update", "declare_all", "declare_selected", "given_values"]


def given_values(node):
    """Return ``{name: value}`` of every parameter value ``node`` was given at start.

    rclpy keeps them (params files, ``--ros-args -p``, ``parameter_overrides``)
    in the node's overrides until a ``declare_parameter`` takes one; a name
    never declared stays there, and is otherwise silently dropped.
    """
    overrides = getattr(node, "_parameter_overrides", None)
    if overrides is None:  # rclpy renamed it: say so rather than refuse nothing
        raise RuntimeError("rclpy.node.Node has no _parameter_overrides")
    out = {}
    for name, param in overrides.items():
        value = param.value
        out[name] = value.tolist() if hasattr(value, "tolist") else value
    return out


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
        values[p.name] = coerce(p, value)
    return values


def declare_selected(node, table, selectors, refuse):
    """Declare the rows of ``table`` that the node's selector rows make it read.

    Parameters
    ----------
    node : rclpy.node.Node
    table : sequence of Param
        The node's whole table, selector rows included.
    selectors : sequence of str
        Selector rows (a backend, a plant), in order: each is declared if the
        ones before select it.
    refuse : callable
        ``refuse(selection, given)``: raises for a value ``given`` at start
        for a row the selection does not read (the table's own, naming it).

    Returns
    -------
    values : dict
        ``{name: value}`` of the declared rows.
    rows : tuple of Param
        The declared rows.
    """
    rows = {p.name: p for p in table}
    values = {}
    for name in selectors:
        if rows[name].applies(values):
            values.update(declare_all(node, (rows[name],)))
    refuse(values, given_values(node))
    chosen = tuple(p for p in table if p.applies(values))
    values.update(declare_all(node, [p for p in chosen if p.name not in values]))
    return values, chosen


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
