"""The safe curve parser: what it refuses, and that its derivatives are exact."""

import builtins
import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ExpressionError, ParameterError
from omni_polar_control.core.reference.expression import parse_curve
from omni_polar_control.core.reference.expression_parser import MAX_DEPTH, MAX_LENGTH

CURVES = [
    "r = 5*cos(phi/3) + 6",
    "5 * cos(4*phi) + 8",
    "0.20 + 0.15*cos(phi)",
    "1/sqrt(cos(phi)^2/0.2^2 + sin(phi)^2/0.3**2)",
    "exp(0.1*phi) * (2 + sin(phi))",
    "log(3 + tan(phi/4)) + abs(phi - 7)^1.5",
    "-phi^2 + 2^-1 + e^(phi/10) + pi",
    "1e-3*phi^3 + .5",
]


def _fd(g, x, h=1e-5):
    # Central difference: error O(h²) ~ 1e-10 times the third derivative.
    return (g(x + h) - g(x - h)) / (2 * h)


@pytest.mark.parametrize("text", CURVES)
def test_derivatives_match_finite_differences(text):
    c = parse_curve(text)
    for phi in np.linspace(-2.0, 3.0, 11):
        for g, dg in ((c.f, c.df), (c.df, c.ddf), (c.ddf, c.d3f)):
            assert dg(phi) == pytest.approx(_fd(g, phi), rel=1e-6, abs=1e-6)


@pytest.mark.parametrize("text", CURVES)
def test_array_evaluation_matches_scalar(text):
    c = parse_curve(text)
    phi = np.linspace(-2.0, 3.0, 7)
    f, df, ddf = c.evaluate(phi)
    assert f.shape == (7,)
    np.testing.assert_allclose(f, [c.f(p) for p in phi], rtol=1e-12)
    np.testing.assert_allclose(df, [c.df(p) for p in phi], rtol=1e-12)
    np.testing.assert_allclose(ddf, [c.ddf(p) for p in phi], rtol=1e-12)


def test_values_and_precedence():
    # -phi^2 is -(phi^2); ^ is right-associative: 2^3^2 = 2^9 = 512.
    assert parse_curve("-phi^2").f(3.0) == pytest.approx(-9.0)
    assert parse_curve("2^3^2").f(0.0) == pytest.approx(512.0)
    assert parse_curve("2**3**2").f(0.0) == pytest.approx(512.0)
    assert parse_curve("1 - 2 - 3").f(0.0) == pytest.approx(-4.0)
    assert parse_curve("8/4/2").f(0.0) == pytest.approx(1.0)
    assert parse_curve("2*-phi").f(1.5) == pytest.approx(-3.0)
    assert parse_curve("  r=  phi + 1 ").f(1.0) == pytest.approx(2.0)
    assert parse_curve("1e-3").f(0.0) == pytest.approx(1e-3)
    assert parse_curve("sqrt(abs(phi))").f(-4.0) == pytest.approx(2.0)
    assert parse_curve("e").f(0.0) == pytest.approx(math.e)


@pytest.mark.parametrize(
    ("text", "position", "what"),
    [
        ("__import__('os').system('x')", 0, "__import__"),
        ("phi.real", 3, "'.'"),
        ("(phi).__class__", 5, "'.'"),
        ("'phi'", 0, "'"),
        ("x + 1", 0, "'x'"),
        ("sin(phi, 2)", 7, "argument"),
        ("1, 2", 1, "','"),
        ("2phi", 1, "'*'"),
        ("phi[0]", 3, "'['"),
        ("lambda: 0", 0, "lambda"),
        ("eval('1')", 0, "eval"),
        ("cos phi", 4, "phi"),
        ("phi +", 5, "end of input"),
        ("(phi", 4, "')'"),
        ("sin", 3, "'('"),
        ("1e999", 0, "range"),
        ("9^9^9^9", 3, "too large"),
    ],
)
def test_refused_inputs_name_token_and_position(text, position, what):
    with pytest.raises(ExpressionError) as err:
        parse_curve(text)
    assert err.value.position == position
    assert what in str(err.value)
    assert isinstance(err.value, ValueError)


def test_refuses_long_deep_and_non_real():
    with pytest.raises(ExpressionError, match="longer than"):
        parse_curve("phi+" * (MAX_LENGTH // 4) + "1")
    with pytest.raises(ExpressionError, match="nesting"):
        parse_curve("(" * (MAX_DEPTH + 1) + "phi" + ")" * (MAX_DEPTH + 1))
    with pytest.raises(ExpressionError, match="nesting"):
        parse_curve("-" * (MAX_DEPTH + 1) + "phi")
    with pytest.raises(ExpressionError, match="finite real"):
        parse_curve("log(0) + phi")
    with pytest.raises(ExpressionError, match="finite real"):
        parse_curve("sqrt(-1)")
    with pytest.raises(ExpressionError, match="empty"):
        parse_curve("r = ")
    with pytest.raises(ExpressionError, match="string"):
        parse_curve(3.0)


def test_nothing_is_executed():
    # If parsing or evaluation ever reached eval/exec/compile, these traps would
    # record it (sympy itself is imported already, so its import-time use is not seen).
    calls = []
    saved = {n: getattr(builtins, n) for n in ("eval", "exec", "compile")}

    def trap(name):
        def f(*args, **kwargs):
            calls.append(name)
            return saved[name](*args, **kwargs)

        return f

    try:
        for name in saved:
            setattr(builtins, name, trap(name))
        c = parse_curve("r = 5*cos(phi/3) + 6 + abs(phi)^1.5 + log(2+sin(phi))")
        values = (c.f(0.5), c.ddf(0.5), c.d3f(0.5))
        with pytest.raises(ExpressionError):
            parse_curve("__import__('os').system('touch pwned')")
    finally:
        for name, fn in saved.items():
            setattr(builtins, name, fn)
    assert calls == []
    assert all(math.isfinite(v) for v in values)


def test_long_sum_does_not_exhaust_the_stack():
    text = " + ".join(f"sin({k}*phi)" for k in range(1, 60))
    c = parse_curve(text)
    assert c.f(0.3) == pytest.approx(sum(math.sin(k * 0.3) for k in range(1, 60)))


def test_core_errors_survive_pickling():
    # A benchmark worker's error crosses to the parent process by pickle: it must come back
    # as the same error with the same fields (the default pickling passed only the message
    # to __init__, and the parent's result thread died on the TypeError).
    import pickle

    for err in (ParameterError("kp[1]", -2.0, "must be > 0"),
                ExpressionError("r +* 2", 3, "unexpected '*'")):
        back = pickle.loads(pickle.dumps(err))
        assert type(back) is type(err) and str(back) == str(err)
        assert back.reason == err.reason
