"""Plain little-endian CDR from a message's field list: the one writer and reader of wire.py.

`Layout` compiles a message's fields (flattened, as `message_fields` lists
those of a generated class) into segments and packs and unpacks them;
`check_layout` compares a declaration with a class's list, so wire.py's
hand-declared forms fail at import when a ``.msg`` changes (`WireLayoutError`).
The format is the one wire.py's module doc describes.
"""

import importlib
import struct

from omni_polar_control.core.errors import OmniPolarError

_HEAD = b"\x00\x01\x00\x00"
_LE_PLAIN = b"\x00\x01"
_COUNT = struct.Struct("<I")
_PRIMITIVES = {"boolean": "?", "octet": "B", "char": "B", "uint8": "B", "int8": "b",
               "uint16": "H", "int16": "h", "uint32": "I", "int32": "i", "uint64": "Q",
               "int64": "q", "float": "f", "double": "d"}


class WireLayoutError(OmniPolarError):
    """A message's fields are not those this module writes (a ``.msg`` was edited).

    Parameters
    ----------
    message : str
        The message type, e.g. ``"omni_polar_msgs/PolarPose"``.
    declared, actual : list of (str, str)
        ``(field, type)`` as this module declares them and as the generated class has them.
    """

    def __init__(self, message, declared, actual):
        self.message, self.declared, self.actual = message, list(declared), list(actual)
        diff = next((i for i, (a, b) in enumerate(zip(self.declared, self.actual)) if a != b),
                    min(len(self.declared), len(self.actual)))
        want = self.declared[diff] if diff < len(self.declared) else "nothing"
        got = self.actual[diff] if diff < len(self.actual) else "nothing"
        super().__init__(f"{message}: field {diff} is {got!r}, but nodes/wire.py writes "
                         f"{want!r} there: update its declaration of {message}")


def _fixed(type_name):
    """``(struct code, alignment)`` of a primitive or a fixed array of one, or None."""
    base, _, count = type_name.partition("[")
    code = _PRIMITIVES.get(base)
    if code is None or (count and not count[:-1].isdigit()):
        return None
    return (count[:-1] if count else "") + code, struct.calcsize(code)


class Layout:
    """A message's CDR form, compiled from its flattened fields.

    The fields become segments: a run of fixed fields is one ``struct.Struct``
    (``"run"``: a tuple of values; it starts aligned to its first field, and no
    later field in it aligns wider, so its padding is the same wherever it
    starts), a ``"string"`` (a str), a ``"sequence<double>"`` (floats) or a
    ``"sequence<string>"`` (strs). `pack` and `unpack` take and give one value
    per segment, in order.

    Parameters
    ----------
    fields : sequence of (str, str)
        ``(name, type)`` as ``get_fields_and_field_types`` names the types.
    """

    def __init__(self, fields):
        self.fields = tuple(fields)
        self.segments = []  # (kind, alignment, struct or None)
        code, align, at = "", 0, 0
        for name, type_name in self.fields:
            fixed = _fixed(type_name)
            if fixed is not None and code and fixed[1] <= align:
                pad = (-at) % fixed[1]
                code += "x" * pad + fixed[0]
                at = struct.calcsize("<" + code)
                continue
            if code:
                self.segments.append(("run", align, struct.Struct("<" + code)))
                code = ""
            if fixed is not None:
                code, align = fixed
                at = struct.calcsize("<" + code)
            elif type_name in ("string", "sequence<double>", "sequence<string>"):
                self.segments.append((type_name, 4, None))
            else:
                raise WireLayoutError(name, [(name, "a type nodes/wire.py writes")],
                                      [(name, type_name)])
        if code:
            self.segments.append(("run", align, struct.Struct("<" + code)))

    def pack(self, values):
        """Return the serialized message of one value per segment (header included)."""
        parts, n = [_HEAD], 0
        append = parts.append
        for (kind, align, st), value in zip(self.segments, values):
            pad = -n % align
            if pad:
                append(_ZEROS[pad])
                n += pad
            if st is not None:
                b = st.pack(*value)
            elif kind == "string":
                b = _string(value)
            elif kind == "sequence<string>":
                b = _strings(value)
            else:
                b = _COUNT.pack(len(value))
                if value:  # the values 8-aligned after the count (none: no padding)
                    b += _ZEROS[-(n + 4) % 8] + struct.pack(f"<{len(value)}d", *value)
            append(b)
            n += len(b)
        return b"".join(parts)

    def unpack(self, data):
        """Return one value per segment of plain little-endian CDR ``data``, or None.

        None: another encapsulation, or bytes cut short or malformed. A string is
        returned as a str, a sequence as a list.
        """
        if data[:2] != _LE_PLAIN:
            return None
        out, n, body = [], 0, memoryview(data)[4:]
        try:
            for kind, align, st in self.segments:
                n += (-n) % align
                if kind == "run":
                    out.append(st.unpack_from(body, n))
                    n += st.size
                    continue
                (count,) = _COUNT.unpack_from(body, n)
                n += 4
                if kind == "string":
                    if count < 1 or len(body) < n + count or body[n + count - 1] != 0:
                        return None
                    out.append(bytes(body[n:n + count - 1]).decode(errors="replace"))
                    n += count
                elif kind == "sequence<double>":
                    if count:
                        n += (-n) % 8
                    out.append(list(struct.unpack_from(f"<{count}d", body, n)))
                    n += 8 * count
                else:
                    return None  # no reader needs a sequence of strings
        except struct.error:
            return None
        return out


_ZEROS = [bytes(k) for k in range(8)]


def _string(text):
    b = text.encode()
    return _COUNT.pack(len(b) + 1) + b + b"\0"


def _strings(texts):
    """Return a sequence of strings as CDR from a 4-aligned offset (each string 4-aligned)."""
    out = _COUNT.pack(len(texts))
    for text in texts:
        out += _ZEROS[-len(out) % 4] + _string(text)
    return out


def message_fields(msg_class):
    """Return a generated message class's fields flattened as `Layout` takes them.

    A nested message (``pkg/Type``) is imported and its fields follow under
    ``name.``; every other type is named as ``get_fields_and_field_types`` does.
    """
    out = []
    for name, type_name in msg_class.get_fields_and_field_types().items():
        pkg, slash, sub = type_name.partition("/")
        if slash and "<" not in type_name and "[" not in type_name:
            nested = getattr(importlib.import_module(f"{pkg}.msg"), sub)
            out.extend((f"{name}.{n}", t) for n, t in message_fields(nested))
        else:
            out.append((name, type_name))
    return out


def check_layout(message, declared, actual):
    """Raise `WireLayoutError` unless ``declared`` fields are ``actual`` (both as (name, type))."""
    if list(declared) != list(actual):
        raise WireLayoutError(message, declared, actual)
