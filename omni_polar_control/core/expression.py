"""Safe parsing of user curves ``r = f(phi)`` with exact derivatives.

The text goes through a tokenizer and a Pratt (precedence-climbing) parser
written here; each accepted token builds a node of a sympy expression, so
nothing of the user's text is ever handed to ``eval``, ``exec``, ``sympify``
or ``parse_expr``. Derivatives come from ``sympy.diff`` on that tree, and the
four functions (f, f', f'', f''') are compiled into plain Python closures over
``math`` (scalars) and ``numpy`` (arrays) by walking the tree — again without
generating or executing source text.

Accepted: the variable ``phi``; numbers (``2``, ``0.5``, ``.5``, ``1e-3``);
``+ - * / ^ **`` (``^`` is power, as in the paper); unary ``+``/``-``;
parentheses; the constants ``pi`` and ``e``; the functions of `FUNCTIONS`
(``sin cos tan exp log sqrt abs``). An optional leading ``r =`` is stripped.
"""

import math
import re
from dataclasses import dataclass, field

import numpy as np
import sympy

from omni_polar_control.core.errors import ExpressionError

#: Longest accepted expression [characters].
MAX_LENGTH = 1000
#: Deepest accepted nesting of parentheses, calls and unary operators.
MAX_DEPTH = 40

PHI = sympy.Symbol("phi", real=True)

#: Whitelisted functions: name -> (sympy function, number of arguments).
#: Extend by adding entries whose sympy function `_compile` knows.
FUNCTIONS = {
    "sin": (sympy.sin, 1),
    "cos": (sympy.cos, 1),
    "tan": (sympy.tan, 1),
    "exp": (sympy.exp, 1),
    "log": (sympy.log, 1),
    "sqrt": (sympy.sqrt, 1),
    "abs": (sympy.Abs, 1),
}

#: Whitelisted constants.
CONSTANTS = {"pi": sympy.pi, "e": sympy.E}

_TOKEN = re.compile(
    r"(?P<ws>\s+)"
    r"|(?P<num>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)"
    r"|(?P<name>[A-Za-z_][A-Za-z_0-9]*)"
    r"|(?P<op>\*\*|[-+*/^(),])"
)

# Binding powers of the infix operators; '^' is right-associative.
_INFIX = {"+": 10, "-": 10, "*": 20, "/": 20, "^": 40, "**": 40}
_RIGHT_ASSOC = {"^", "**"}
_UNARY_POWER = 30  # -phi^2 is -(phi^2), 2*-phi is 2*(-phi)


@dataclass(frozen=True)
class _Token:
    kind: str  # "num", "name", "op", "end"
    text: str
    pos: int


def _tokenize(text, offset):
    tokens = []
    pos = 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:
            # Reported when the parser reaches it, so errors come in reading order.
            tokens.append(_Token("bad", text[pos], offset + pos))
            return tokens
        kind = m.lastgroup
        if kind != "ws":
            tokens.append(_Token(kind, m.group(), offset + pos))
        pos = m.end()
    tokens.append(_Token("end", "", offset + len(text)))
    return tokens


class _Parser:
    """Pratt parser over the token list; builds sympy nodes."""

    def __init__(self, full_text, tokens):
        self.full_text = full_text
        self.tokens = tokens
        self.i = 0
        self.depth = 0

    def error(self, token, reason):
        raise ExpressionError(self.full_text, token.pos, reason)

    def peek(self):
        tok = self.tokens[self.i]
        if tok.kind == "bad":
            self.error(tok, f"character {tok.text!r} is not allowed")
        return tok

    def take(self):
        tok = self.tokens[self.i]
        if tok.kind == "bad":
            self.error(tok, f"character {tok.text!r} is not allowed")
        self.i += 1
        return tok

    def expect(self, text):
        tok = self.take()
        if tok.text != text or tok.kind == "end":
            found = "end of input" if tok.kind == "end" else f"{tok.text!r}"
            self.error(tok, f"expected {text!r}, found {found}")
        return tok

    def enter(self, tok):
        self.depth += 1
        if self.depth > MAX_DEPTH:
            self.error(tok, f"nesting deeper than {MAX_DEPTH} levels")

    def parse(self):
        expr = self.expression(0)
        tok = self.peek()
        if tok.kind != "end":
            self.error(tok, f"unexpected {tok.text!r} (expected an operator or the end)")
        return expr

    def expression(self, min_power):
        left = self.prefix()
        while True:
            tok = self.peek()
            if tok.kind != "op" or tok.text not in _INFIX:
                if tok.kind in ("num", "name") or tok.text == "(":
                    self.error(tok, f"unexpected {tok.text!r}: write '*' for products")
                return left
            power = _INFIX[tok.text]
            if power < min_power or (power == min_power and tok.text not in _RIGHT_ASSOC):
                return left
            self.take()
            self.enter(tok)
            next_min = power if tok.text in _RIGHT_ASSOC else power + 1
            right = self.expression(next_min)
            self.depth -= 1
            left = self.combine(tok, left, right)

    def combine(self, tok, left, right):
        op = tok.text
        if op == "+":
            return left + right
        if op == "-":
            return left - right
        if op == "*":
            return left * right
        if op == "/":
            return left / right
        # Guard sympy's exact arithmetic against 9^9^9^9-style blow-ups.
        if right.is_Number and abs(float(right)) > 1000:
            self.error(tok, f"exponent {right} is too large (|n| <= 1000)")
        if left.is_number and right.is_number:
            try:
                value = float(left) ** float(right)
            except (OverflowError, ZeroDivisionError, TypeError):
                value = math.inf
            if not math.isfinite(abs(value)) or abs(value) > 1e300:
                self.error(tok, "power is out of range")
        return left**right

    def prefix(self):
        tok = self.take()
        if tok.kind == "num":
            return self.number(tok)
        if tok.kind == "name":
            return self.name(tok)
        if tok.text in ("-", "+"):
            self.enter(tok)
            operand = self.expression(_UNARY_POWER)
            self.depth -= 1
            return -operand if tok.text == "-" else operand
        if tok.text == "(":
            self.enter(tok)
            inner = self.expression(0)
            self.expect(")")
            self.depth -= 1
            return inner
        if tok.kind == "end":
            self.error(tok, "unexpected end of input (expected a number, phi, a name or '(')")
        self.error(tok, f"unexpected {tok.text!r} (expected a number, phi, a name or '(')")
        return None  # unreachable

    def number(self, tok):
        mantissa, _, exponent = tok.text.lower().partition("e")
        if exponent and abs(int(exponent)) > 300:
            self.error(tok, f"number {tok.text!r} is out of range")
        # Rational keeps decimals exact (0.1 is 1/10), so derivatives are exact.
        value = sympy.Rational(mantissa)
        if exponent:
            value = value * sympy.Integer(10) ** int(exponent)
        return value

    def name(self, tok):
        word = tok.text
        if word == "phi":
            return PHI
        if word in CONSTANTS:
            return CONSTANTS[word]
        if word in FUNCTIONS:
            func, arity = FUNCTIONS[word]
            self.expect("(")
            self.enter(tok)
            args = [self.expression(0)]
            while self.peek().text == ",":
                comma = self.take()
                if len(args) >= arity:
                    self.error(comma, f"{word}() takes {arity} argument(s)")
                args.append(self.expression(0))
            if len(args) != arity:
                self.error(self.peek(), f"{word}() takes {arity} argument(s)")
            self.expect(")")
            self.depth -= 1
            return func(*args)
        allowed = ", ".join(["phi", *CONSTANTS, *FUNCTIONS])
        self.error(tok, f"unknown name {word!r} (allowed: {allowed})")
        return None  # unreachable


def parse_expression(text):
    """Parse ``text`` into a sympy expression of `PHI`.

    Parameters
    ----------
    text : str
        The right-hand side, or ``"r = <expr>"``.

    Returns
    -------
    sympy.Expr

    Raises
    ------
    ExpressionError
        For anything outside the whitelist, naming the token and its position.
    """
    if not isinstance(text, str):
        raise ExpressionError(repr(text), -1, "must be a string")
    if len(text) > MAX_LENGTH:
        raise ExpressionError(text[:40] + "...", -1, f"longer than {MAX_LENGTH} characters")
    body, offset = text, 0
    m = re.match(r"\s*r\s*=", text)
    if m:
        body, offset = text[m.end():], m.end()
    if not body.strip():
        raise ExpressionError(text, len(text), "empty expression")
    parser = _Parser(text, _tokenize(body, offset))
    expr = parser.parse()
    if not isinstance(expr, sympy.Expr) or expr.free_symbols - {PHI}:
        raise ExpressionError(text, -1, "does not evaluate to an expression of phi")
    _require_real(text, expr)
    return expr


def _require_real(text, expr):
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, sympy.I):
        raise ExpressionError(text, -1, "is not a finite real expression (e.g. log(0), sqrt(-1))")


# --- compilation of a sympy tree into closures (no source text, no exec) ---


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
        `MAX_LENGTH` or nests deeper than `MAX_DEPTH`.
    """
    expr = parse_expression(text)
    ders = [expr]
    for _ in range(3):
        ders.append(sympy.diff(ders[-1], PHI))
        _require_real(text, ders[-1])
    scalar = tuple(_compile(d, _MATH, False) for d in ders)
    array = tuple(_compile(d, _NUMPY, True) for d in ders)
    return CurveExpression(text, expr, tuple(ders), scalar, array)
