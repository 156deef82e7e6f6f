"""Safe parsing of user curves ``r = f(phi)`` with exact derivatives.

`omni_polar_control.core.reference.expression_parser` turns the text into a sympy
expression without ever evaluating the text (its docstring lists what is
accepted). Derivatives come from ``sympy.diff`` on that tree, and the four
functions (f, f', f'', f''') are compiled here into plain Python closures over
``math`` (scalars) and ``numpy`` (arrays) by walking the tree — again without
generating or executing source text.
"""

import math
from dataclasses import dataclass, field

import numpy as np
import sympy

from omni_polar_control.core.errors import ExpressionError
from omni_polar_control.core.reference.expression_parser import PHI, parse_expression, require_real


def _math_abs_sign(x):
    return (x > 0) - (x < 0)


_MATH = {
    sympy.sin: math.sin,
    sympy.cos: math.cos,
    sympy.tan: math.tan,
    sympy.exp: math.exp,
    sympy.log: math.log,
    sympy.Abs: abs,
    sympy.sign: _math_abs_sign,
}
_NUMPY = {
    sympy.sin: np.sin,
    sympy.cos: np.cos,
    sympy.tan: np.tan,
    sympy.exp: np.exp,
    sympy.log: np.log,
    sympy.Abs: np.abs,
    sympy.sign: np.sign,
}


def _compile(expr, lib, vectorised):
    """Return a function of phi evaluating ``expr`` with the functions of ``lib``."""
    if expr == PHI:
        return lambda phi: phi
    if expr.is_number:
        c = float(expr)
        if vectorised:
            return lambda phi: np.full(np.shape(phi), c)
        return lambda phi: c
    if isinstance(expr, sympy.DiracDelta):
        # d/dphi sign(g): zero almost everywhere (abs() has a kink there).
        return _compile(sympy.Integer(0), lib, vectorised)
    args = [_compile(a, lib, vectorised) for a in expr.args]
    if expr.is_Add:
        return _fold(args, lambda a, b: a + b)
    if expr.is_Mul:
        return _fold(args, lambda a, b: a * b)
    if expr.is_Pow:
        base, exponent = args
        ex = expr.args[1]
        if ex == sympy.Rational(1, 2):
            sq = np.sqrt if vectorised else math.sqrt
            return lambda phi: sq(base(phi))
        if ex.is_Integer:
            n = int(ex)
            if n < 0:
                return lambda phi: 1.0 / base(phi) ** (-n)
            return lambda phi: base(phi) ** n
        if vectorised:
            return lambda phi: np.power(base(phi), exponent(phi))
        return lambda phi: math.pow(base(phi), exponent(phi))
    func = lib.get(expr.func)
    if func is None:
        raise ExpressionError(str(expr), -1, f"function {expr.func} cannot be evaluated")
    (arg,) = args
    return lambda phi: func(arg(phi))


def _fold(parts, op):
    if len(parts) > 4:
        # A loop, not nested closures: long sums must not exhaust the stack.
        def many(phi):
            acc = parts[0](phi)
            for g in parts[1:]:
                acc = op(acc, g(phi))
            return acc

        return many
    if len(parts) == 2:
        a, b = parts
        return lambda phi: op(a(phi), b(phi))
    head, rest = parts[0], _fold(parts[1:], op) if len(parts) > 2 else parts[1]
    return lambda phi: op(head(phi), rest(phi))


@dataclass(frozen=True)
class CurveExpression:
    """A parsed curve ``r = f(phi)`` with exact derivatives.

    Attributes
    ----------
    text : str
        The text as given.
    expr : sympy.Expr
        ``f`` as a sympy expression of ``phi``.
    derivatives : tuple of sympy.Expr
        ``(f, f', f'', f''')``.

    Notes
    -----
    Evaluation follows ``math``: a value outside a function's domain (``log``
    of a negative, ``sqrt`` of a negative) raises ``ValueError`` for scalars
    and gives NaN for arrays.
    """

    text: str
    expr: sympy.Expr
    derivatives: tuple = field(repr=False)
    _scalar: tuple = field(repr=False)
    _array: tuple = field(repr=False)

    def f(self, phi):
        """Return ``f(phi)`` [m] for a float ``phi`` [rad]."""
        return float(self._scalar[0](float(phi)))

    def df(self, phi):
        """Return ``f'(phi)`` [m/rad]."""
        return float(self._scalar[1](float(phi)))

    def ddf(self, phi):
        """Return ``f''(phi)`` [m/rad²]."""
        return float(self._scalar[2](float(phi)))

    def d3f(self, phi):
        """Return ``f'''(phi)`` [m/rad³] (the tangent heading's second rate needs it)."""
        return float(self._scalar[3](float(phi)))

    def evaluate(self, phi):
        """Return ``(f, f', f'')`` on an array of angles.

        Parameters
        ----------
        phi : array_like, shape (n,)
            Angles [rad].

        Returns
        -------
        tuple of numpy.ndarray, each shape (n,)
        """
        phi = np.asarray(phi, dtype=float)
        with np.errstate(invalid="ignore", divide="ignore"):
            return tuple(np.asarray(g(phi), dtype=float) for g in self._array[:3])


def parse_curve(text):
    """Parse a user curve and prepare its exact derivatives.

    Parameters
    ----------
    text : str
        E.g. ``"0.2 + 0.15*cos(phi)"`` or ``"r = 5*cos(phi/3) + 6"``.

    Returns
    -------
    CurveExpression

    Raises
    ------
    ExpressionError
        If the text uses anything outside the whitelist, is longer than
        `expression_parser.MAX_LENGTH` or nests deeper than
        `expression_parser.MAX_DEPTH`.
    """
    expr = parse_expression(text)
    ders = [expr]
    for _ in range(3):
        ders.append(sympy.diff(ders[-1], PHI))
        require_real(text, ders[-1])
    scalar = tuple(_compile(d, _MATH, False) for d in ders)
    array = tuple(_compile(d, _NUMPY, True) for d in ders)
    return CurveExpression(text, expr, tuple(ders), scalar, array)
