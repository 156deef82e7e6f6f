"""The tokenizer and parser of user curves: text -> sympy expression of ``phi``.

The text goes through a tokenizer and a Pratt (precedence-climbing) parser
written here; each accepted token builds a node of a sympy expression, so
nothing of the user's text is ever handed to ``eval``, ``exec``, ``sympify``
or ``parse_expr``. `omni_polar_control.core.reference.expression` differentiates and
compiles the result.

Accepted: the variable ``phi``; numbers (``2``, ``0.5``, ``.5``, ``1e-3``);
``+ - * / ^ **`` (``^`` is power, as in the paper); unary ``+``/``-``;
parentheses; the constants ``pi`` and ``e``; the functions of `FUNCTIONS`
(``sin cos tan exp log sqrt abs``). An optional leading ``r =`` is stripped.
"""

import math
import re
from dataclasses import dataclass

import sympy

from omni_polar_control.core.errors import ExpressionError

#: Longest accepted expression [characters].
MAX_LENGTH = 1000
#: Deepest accepted nesting of parentheses, calls and unary operators.
MAX_DEPTH = 40

PHI = sympy.Symbol("phi", real=True)

#: Whitelisted functions: name -> (sympy function, number of arguments).
#: Extend by adding entries whose sympy function ``expression._compile`` knows.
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
    require_real(text, expr)
    return expr


def require_real(text, expr):
    """Raise `ExpressionError` if ``expr`` holds an infinity, NaN or the imaginary unit."""
    if expr.has(sympy.zoo, sympy.nan, sympy.oo, sympy.I):
        raise ExpressionError(text, -1, "is not a finite real expression (e.g. log(0), sqrt(-1))")
