"""One implementation of each formula, read from the source (AST), and `fast_frozen`'s call sites.

- the angle branch ``angle + 2 pi k`` (``k`` by ``round`` or ``floor``) is written
  once, in `kinematics.unwrap_near`;
- the SE(2) arc of a constant body twist (``(1 - cos a) / a``) once, in
  `odometry.arc_chord` (under `odometry.se2_step`, the one dead-reckoning step);
- the polar transform is `kinematics.PolarFrame`: no other module spells out its
  ``sqrt(3)/2`` columns;
- every ``fast_frozen(Cls, ...)`` call gives each field of the dataclass ``Cls``
  by keyword (it skips ``__init__``, so a missing field would be an instance
  without the attribute, found only when read).
"""

import ast
import dataclasses
import math
import pathlib
import re

import numpy as np
import pytest

from omni_polar_control.core import kinematics as km
from omni_polar_control.core.paper import law_engine
from omni_polar_control.core.paper.law_result import LawResult

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("omni_polar_control", "omni_polar_hw")
ROUNDING = re.compile(r"\b(round|floor|rint|around|ceil|trunc|fix)\(")
TWO_PI = re.compile(r"2(\.0*)?\s*\*\s*(math|np|numpy)\.pi|\b_?two_pi\b|\btau\b", re.IGNORECASE)


def sources():
    for package in PACKAGES:
        for path in sorted((REPO / package).rglob("*.py")):
            yield path, ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def enclosing_functions(tree):
    """Map each node of ``tree`` to the name of the innermost function holding it (or None)."""
    owner = {}

    def visit(node, name):
        for child in ast.iter_child_nodes(node):
            func = isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
            inner = child.name if func else name
            owner[child] = inner
            visit(child, inner)

    visit(tree, None)
    return owner


def branch_formulas(tree):
    """Return the expressions adding ``2 pi`` times a rounded number."""
    return [node for node in ast.walk(tree) if isinstance(node, ast.BinOp | ast.AugAssign)
            and ROUNDING.search(ast.unparse(node)) and TWO_PI.search(ast.unparse(node))]


def arc_formulas(tree):
    """Return the expressions ``(1 - cos a) / a`` (the SE(2) arc's ``V`` matrix)."""
    found = []
    for node in ast.walk(tree):
        if (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)
                and isinstance(node.left, ast.BinOp) and isinstance(node.left.op, ast.Sub)
                and re.fullmatch(r"1(\.0*)?", ast.unparse(node.left.left))
                and re.fullmatch(r"(math\.|np\.)?cos\((\w+)\)", ast.unparse(node.left.right))
                and ast.unparse(node.left.right).endswith(f"({ast.unparse(node.right)})")):
            found.append(node)
    return found


def places(finder, allowed):
    """Return ``{"module:function": lines}`` where ``finder`` hits, less the ``allowed`` one."""
    found = {}
    for path, tree in sources():
        owner = enclosing_functions(tree)
        rel = path.relative_to(REPO).as_posix()
        for node in finder(tree):
            key = f"{rel}:{owner.get(node)}"
            if key != allowed:
                found.setdefault(key, []).append(node.lineno)
    return found


@pytest.mark.parametrize("snippet", [
    "a + 2.0 * math.pi * round((phi - a) / (2.0 * math.pi))",
    "angle + _TWO_PI * round((near - angle) / _TWO_PI)",
    "yaw += 2 * math.pi * round((t - yaw) / (2 * math.pi))",
    "x - TWO_PI * math.floor(x / TWO_PI + 0.5)",
    "x - math.tau * np.floor(x / math.tau)",
])
def test_the_branch_search_finds_each_spelling(snippet):
    # The four copies this replaced, and numpy's spelling: the search sees each.
    assert branch_formulas(ast.parse(snippet))


def test_one_unwrap():
    assert places(branch_formulas, "omni_polar_control/core/kinematics.py:unwrap_near") == {}
    assert branch_formulas(ast.parse((REPO / "omni_polar_control/core/kinematics.py")
                                     .read_text(encoding="utf-8")))


def test_one_se2_arc():
    assert arc_formulas(ast.parse("v = (1.0 - math.cos(a)) / a"))
    assert places(arc_formulas, "omni_polar_control/core/odometry.py:arc_chord") == {}


def test_one_polar_transform():
    # The columns s, c of T and P need sqrt(3)/2: only kinematics spells it (sc_vectors).
    hits = [path.relative_to(REPO).as_posix() for path, tree in sources()
            if path.name != "kinematics.py"
            and re.search(r"_SIN60|sqrt\(3(\.0*)?\)\s*/\s*2", path.read_text(encoding="utf-8"))]
    assert hits == []


def test_unwrap_ties_and_errors():
    assert km.unwrap_near(math.pi, 0.0) == math.pi  # a tie goes to the larger value
    assert km.unwrap_near(-math.pi, 0.0) == math.pi
    for bad in (math.nan, math.inf, "x", None):
        with pytest.raises(km.ParameterError, match="angle"):
            km.unwrap_near(bad, 0.0)
        with pytest.raises(km.ParameterError, match="near"):
            km.unwrap_near(0.0, bad)


def test_polar_frame_at_the_pole_gives_non_finite_not_an_exception():
    frame = km.PolarFrame(0.0, 0.3, 0.23)
    assert not math.isfinite(frame.t_inv((1.0, 2.0, 3.0))[1])
    assert not math.isfinite(frame.t_inv_dot(0.5, 0.2, (1.0, 2.0, 3.0))[1])
    assert frame.t((1.0, 2.0, 3.0)) == pytest.approx(km.t_matrix(0.0, 0.3, 0.23) @ [1, 2, 3])


def test_polar_frame_inverse_and_rate_agree_with_numpy():
    rng = np.random.default_rng(3)
    for r, delta, r_dot, delta_dot in rng.uniform(0.1, 2.0, size=(20, 4)):
        frame = km.PolarFrame(r, delta, 0.23)
        x = tuple(rng.normal(size=3))
        t = np.linalg.inv(np.asarray(km.t_matrix(r, delta, 0.23)))
        np.testing.assert_allclose(frame.t_inv(x), t @ x, rtol=1e-12, atol=1e-12)
        h = 1e-6  # central difference of T^-1 along the rates
        d = (np.linalg.inv(km.t_matrix(r + h * r_dot, delta + h * delta_dot, 0.23))
             - np.linalg.inv(km.t_matrix(r - h * r_dot, delta - h * delta_dot, 0.23))) / (2 * h)
        np.testing.assert_allclose(frame.t_inv_dot(r_dot, delta_dot, x), d @ x, atol=1e-6)


# --- fast_frozen ---------------------------------------------------------------------------


def dataclass_fields():
    """Return ``{class name: [(module path, field names)]}`` of every dataclass in the packages."""
    out = {}
    for path, tree in sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef) and any(
                    "dataclass" in ast.unparse(d) for d in node.decorator_list):
                names = {s.target.id for s in node.body if isinstance(s, ast.AnnAssign)
                         and isinstance(s.target, ast.Name)
                         and "ClassVar" not in ast.unparse(s.annotation)}
                out.setdefault(node.name, []).append((path, names))
    return out


def fast_frozen_calls():
    """Yield ``(where, class name, keyword names or None if ``**`` is used)`` of each call."""
    for path, tree in sources():
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and ast.unparse(node.func).endswith("fast_frozen")
                    and node.args):
                keys = [k.arg for k in node.keywords]
                where = f"{path.relative_to(REPO).as_posix()}:{node.lineno}"
                yield where, ast.unparse(node.args[0]), None if None in keys else set(keys)


def test_fast_frozen_call_sites_set_every_field():
    fields = dataclass_fields()
    calls = list(fast_frozen_calls())
    # The law's result, the controller's output, the simulator's measurement at least.
    assert {c[1] for c in calls} >= {"LawResult", "ControlOutput", "Measurement"}
    for where, cls, keys in calls:
        assert keys is not None, f"{where}: fast_frozen({cls}, **...) hides which fields it sets"
        defs = fields.get(cls, [])
        assert len(defs) == 1, f"{where}: {cls} is no single dataclass of the packages ({defs})"
        want = defs[0][1]
        assert keys == want, (f"{where}: fast_frozen({cls}) misses {sorted(want - keys)}, "
                              f"sets unknown {sorted(keys - want)}")


def test_the_field_search_sees_a_missing_field():
    code = ("from dataclasses import dataclass\n@dataclass(frozen=True)\nclass A:\n"
            "    x: float\n    y: float = 0.0\n")
    tree = ast.parse(code + "a = fast_frozen(A, x=1.0)\n")
    call = next(n for n in ast.walk(tree) if isinstance(n, ast.Call)
                and ast.unparse(n.func) == "fast_frozen")
    cls = next(n for n in ast.walk(tree) if isinstance(n, ast.ClassDef))
    want = {s.target.id for s in cls.body if isinstance(s, ast.AnnAssign)}
    assert {k.arg for k in call.keywords} != want


def test_law_result_has_every_field():
    z, w = [1.3, 0.4, 1.2], [3.0, -2.0, 1.5]
    res = law_engine.evaluate(z, w, [1.2, 0.35, 1.5], [0.01, 0.05, 0.0], [0.0] * 3, 0.4, 0.4,
                              L=0.23, R=0.0508, kp=[7.5] * 3, k1=3.0, k2=3.0,
                              lambda_alpha=2.0, lambda_beta=2.0)
    assert set(vars(res)) == {f.name for f in dataclasses.fields(LawResult)}
