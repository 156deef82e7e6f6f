"""Bad inputs for the graph fuzzer (`benchmarks.fuzz_runs`): messages, bytes, parameter values.

Messages are mutations of a template (the last real message heard on the
topic, else a default one), walked through the generated class's field list
(``get_fields_and_field_types``): one leaf or every leaf set to NaN, inf, a
huge number, an integer's extreme, an empty or long string; ``header`` given
a wrong frame or a stamp from the past or the future (or a nanosecond count
beyond a second); sequences cut short or made long. Bytes (for the two topics
the nodes read raw, and for every topic in `bytes_kinds`): random bytes, the
serialized template cut short, or with junk after it. Parameter values are
built from each parameter's descriptor: out of its range (parsed from the
description the tables write, ``range [low, high]`` and ``one of``), NaN and
inf, every wrong type, and a value of no type at all (``PARAMETER_NOT_SET``).
"""

import copy
import math
import re

SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1e9, -1e9, 5e-324, -0.0)
INT_LIMITS = {"int8": 7, "int16": 15, "int32": 31, "int64": 63}
UINT_LIMITS = {"uint8": 8, "byte": 8, "char": 8, "octet": 8, "uint16": 16, "uint32": 32,
               "uint64": 64}
FLOATS = ("double", "float", "float64", "float32")
WRONG_FRAMES = ("", "wrong_frame", "map", "odom ", "x" * 300, "base_link\u00e9")
#: Mutations of a typed message; the publish step adds duplicates and reordering.
MESSAGE_KINDS = ("one_value", "all_values", "frame", "stamp_past", "stamp_future",
                 "stamp_nanosec", "array", "duplicate", "reorder")
#: Mutations as bytes (raw topics only unless asked).
BYTES_KINDS = ("random_bytes", "truncated_bytes", "oversized_bytes")


def message_class(type_name):
    """Return the class of ``pkg/msg/Name``."""
    import importlib

    pkg, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def _base(field_type):
    """Return ``(base type, kind, length)``: kind is scalar, array (fixed) or sequence."""
    m = re.fullmatch(r"sequence<([^,>]+)(?:, *\d+)?>", field_type)
    if m:
        return m.group(1), "sequence", None
    m = re.fullmatch(r"(.+)\[(\d+)\]", field_type)
    if m:
        return m.group(1), "array", int(m.group(2))
    return field_type, "scalar", None


def _is_message(base):
    return "/" in base


def leaves(msg, prefix=""):
    """Return ``[(path, base type, kind, length)]`` of every non-message field of ``msg``."""
    out = []
    for name, ftype in msg.get_fields_and_field_types().items():
        base, kind, length = _base(ftype)
        path = f"{prefix}{name}"
        if _is_message(base):
            if kind == "scalar":
                out += leaves(getattr(msg, name), path + ".")
            else:
                out.append((path, base, kind, length))  # a list of messages: resized only
        else:
            out.append((path, base, kind, length))
    return out


def _owner(msg, path):
    *head, last = path.split(".")
    for part in head:
        msg = getattr(msg, part)
    return msg, last


def bad_scalar(rng, base):
    """Return one bad value of the scalar type ``base``."""
    if base in FLOATS:
        return rng.choice(SPECIAL_FLOATS)
    if base in INT_LIMITS:
        b = INT_LIMITS[base]
        return rng.choice((-(2 ** b), 2 ** b - 1, -1, 0))
    if base in UINT_LIMITS:
        return rng.choice((0, 2 ** UINT_LIMITS[base] - 1, 1))
    if base == "boolean":
        return rng.random() < 0.5
    if base in ("string", "wstring"):
        return rng.choice(WRONG_FRAMES)
    return None


def _set_leaf(rng, msg, leaf):
    path, base, kind, length = leaf
    owner, name = _owner(msg, path)
    if kind == "scalar":
        value = bad_scalar(rng, base)
        if value is not None:
            setattr(owner, name, value)
    elif kind == "array" and not _is_message(base):
        values = [bad_scalar(rng, base) for _ in range(length)]
        if None not in values:
            setattr(owner, name, values)
    elif kind == "sequence" and not _is_message(base):
        n = rng.choice((0, 1, 2, 4, 7, 100))
        values = [bad_scalar(rng, base) for _ in range(n)]
        if None not in values:
            setattr(owner, name, values)


def _stamps(msg):
    """Return the ``builtin_interfaces/Time`` fields of ``msg`` (headers' first)."""
    out = []
    for name, ftype in msg.get_fields_and_field_types().items():
        if ftype == "builtin_interfaces/Time":
            out.append(getattr(msg, name))
        elif ftype == "std_msgs/Header":
            out.insert(0, getattr(msg, name).stamp)
    return out


def mutate(rng, template, kind, now_s):
    """Return a copy of ``template`` mutated by ``kind`` (one of `MESSAGE_KINDS`)."""
    msg = copy.deepcopy(template)
    fields = leaves(msg)
    header = getattr(msg, "header", None)
    stamps = _stamps(msg)
    if kind == "one_value" or (kind in ("frame",) and header is None):
        _set_leaf(rng, msg, rng.choice(fields))
    elif kind == "all_values":
        for leaf in fields:
            _set_leaf(rng, msg, leaf)
    elif kind == "frame":
        header.frame_id = rng.choice(WRONG_FRAMES)
    elif kind in ("stamp_past", "stamp_future", "stamp_nanosec"):
        if not stamps:
            _set_leaf(rng, msg, rng.choice(fields))
        for stamp in stamps:
            if kind == "stamp_past":
                sec = rng.choice((0, 1, int(now_s) - 10 ** 6, int(now_s) - 5, -(2 ** 31)))
            elif kind == "stamp_future":
                sec = rng.choice((int(now_s) + 5, int(now_s) + 10 ** 6, 2 ** 31 - 1))
            else:
                sec = int(now_s)
            stamp.sec = sec
            stamp.nanosec = rng.choice((999_999_999, 2 ** 32 - 1)) if kind == "stamp_nanosec" \
                else rng.randrange(10 ** 9)
    elif kind == "array":
        arrays = [f for f in fields if f[2] == "sequence" and not _is_message(f[1])]
        if arrays:
            _set_leaf(rng, msg, rng.choice(arrays))
        else:
            _set_leaf(rng, msg, rng.choice(fields))
    return msg


def mutate_bytes(rng, serialized, kind):
    """Return bad bytes: random, ``serialized`` cut short, or with junk after it."""
    if kind == "random_bytes":
        return bytes(rng.getrandbits(8) for _ in range(rng.choice((0, 1, 3, 4, 8, 64, 300))))
    if kind == "truncated_bytes":
        return serialized[:rng.randrange(max(1, len(serialized)))]
    junk = bytes(rng.getrandbits(8) for _ in range(rng.choice((1, 8, 64, 4096))))
    if rng.random() < 0.5:  # a length field made huge (the first sequence's count)
        return serialized + junk
    body = bytearray(serialized)
    pos = 4 + 4 * rng.randrange(max(1, (len(body) - 4) // 4))
    body[pos:pos + 4] = (rng.getrandbits(32)).to_bytes(4, "little")
    return bytes(body) + junk


# -- parameters ------------------------------------------------------------------------
def declared_range(descriptor):
    """Return ``(low, high, choices, unlimited)`` of a descriptor (table text or ROS range)."""
    low = high = None
    if descriptor.floating_point_range:
        low = descriptor.floating_point_range[0].from_value
        high = descriptor.floating_point_range[0].to_value
    elif descriptor.integer_range:
        low = descriptor.integer_range[0].from_value
        high = descriptor.integer_range[0].to_value
    m = re.search(r"range \[([^,\]]+), ([^\]]+)\]", descriptor.description)
    if m:
        def num(s):
            return None if s.strip() == "None" else float(s)
        low, high = num(m.group(1)), num(m.group(2))
    m = re.search(r"one of ([^)]*)\)", descriptor.description)
    choices = tuple(c.strip() for c in m.group(1).split(";")[0].split(",")) if m else ()
    return low, high, choices, "inf = unlimited" in descriptor.description


def bad_parameter_values(descriptor, current):
    """Return ``[(label, ParameterValue)]``: values the parameter must refuse.

    ``current`` is its ``ParameterValue``. Out of range (the declared one, and
    ±1e308 for a number without one), NaN and inf (inf left out for an
    unlimited row), every wrong type, a wrong-length or NaN array, and no type.
    """
    from rcl_interfaces.msg import ParameterType as T
    from rcl_interfaces.msg import ParameterValue

    def pv(t, **kw):
        return ParameterValue(type=t, **kw)

    low, high, choices, unlimited = declared_range(descriptor)
    t = current.type
    out = [("not_set", pv(T.PARAMETER_NOT_SET))]
    wrong = {
        T.PARAMETER_BOOL: pv(T.PARAMETER_BOOL, bool_value=True),
        T.PARAMETER_INTEGER: pv(T.PARAMETER_INTEGER, integer_value=7),
        T.PARAMETER_DOUBLE: pv(T.PARAMETER_DOUBLE, double_value=math.nan),
        T.PARAMETER_STRING: pv(T.PARAMETER_STRING, string_value="fuzz"),
        T.PARAMETER_BYTE_ARRAY: pv(T.PARAMETER_BYTE_ARRAY, byte_array_value=[b"\x01"]),
        T.PARAMETER_STRING_ARRAY: pv(T.PARAMETER_STRING_ARRAY, string_array_value=["a"]),
    }
    numeric = t in (T.PARAMETER_INTEGER, T.PARAMETER_DOUBLE)
    for wt, value in wrong.items():
        if wt == t:
            continue
        if t == T.PARAMETER_DOUBLE and wt == T.PARAMETER_INTEGER and low is None:
            continue  # an integer is a valid double, and 7 may be in range
        if t == T.PARAMETER_DOUBLE and wt == T.PARAMETER_INTEGER:
            value = pv(T.PARAMETER_INTEGER, integer_value=int(high) + 1 if high is not None
                       and math.isfinite(high) else int(low) - 1)
        out.append((f"type_{wt}", value))
    if t == T.PARAMETER_DOUBLE:
        specials = [("nan", math.nan), ("-inf", -math.inf)]
        if not unlimited:
            specials.append(("inf", math.inf))
        if low is not None and math.isfinite(low):
            specials.append(("below", low - 1.0 - abs(low)))
        if high is not None and math.isfinite(high):
            specials.append(("above", high + 1.0 + abs(high)))
        if low is None and high is None:
            specials += [("huge", 1e308), ("-huge", -1e308)]
        out += [(label, pv(t, double_value=v)) for label, v in specials]
    elif t == T.PARAMETER_INTEGER:
        ints = []
        if low is not None:
            ints.append(("below", int(low) - 1))
        if high is not None:
            ints.append(("above", int(high) + 1))
        if low is None and high is None:
            ints += [("huge", 2 ** 62), ("-huge", -(2 ** 62))]
        out += [(label, pv(t, integer_value=v)) for label, v in ints]
    elif t == T.PARAMETER_STRING and choices:
        out.append(("not_a_choice", pv(t, string_value="not-a-choice")))
    elif t == T.PARAMETER_DOUBLE_ARRAY:
        n = len(current.double_array_value)
        out += [("array_nan", pv(t, double_array_value=[math.nan] * max(n, 1))),
                ("array_short", pv(t, double_array_value=[0.0] * max(n - 1, 0))),
                ("array_long", pv(t, double_array_value=[0.0] * (n + 50))),
                ("scalar_for_array", pv(T.PARAMETER_DOUBLE, double_value=1.0))]
        if low is not None and math.isfinite(low):
            out.append(("array_below", pv(t, double_array_value=[low - 1.0 - abs(low)] * n)))
    elif t == T.PARAMETER_INTEGER_ARRAY:
        n = len(current.integer_array_value)
        out += [("array_short", pv(t, integer_array_value=[0] * max(n - 1, 0))),
                ("array_long", pv(t, integer_array_value=[0] * (n + 50))),
                ("array_huge", pv(t, integer_array_value=[2 ** 62] * max(n, 1)))]
    if not numeric and t not in (T.PARAMETER_DOUBLE_ARRAY, T.PARAMETER_INTEGER_ARRAY):
        out.append(("double_nan", pv(T.PARAMETER_DOUBLE, double_value=math.nan)))
    return out


def value_is_bad(label):
    """Whether accepting a value of ``label`` is a defect (not merely unusual)."""
    return label not in ("huge", "-huge", "array_long", "array_short", "array_huge")
