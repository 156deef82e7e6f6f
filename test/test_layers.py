"""The layers: every import of the package, read from the source (AST).

The layer of a module is its folder: ``omni_polar_control/<layer>/...``;
``omni_polar_hw`` sits beside ``nodes``. A module may import its own layer or
a lower one, never a higher one; the module graph has no circle; nothing under
``core``, ``plants`` or ``sim`` imports rclpy or a message package; matplotlib
only inside functions (the drawing ones), never at a module's top.

Inside ``core`` the same rule holds between its units (``core/__init__.py``):
the foundation modules, then ``control``, then ``paper`` / ``platform`` /
``reference`` / ``fusion`` (which never import each other), ``params``,
``identification``, and the factory at the top.
"""

import ast
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("omni_polar_control", "omni_polar_hw")
ORDER = ("core", "plants", "sim", "nodes", "cli")
RANK = {name: i for i, name in enumerate(ORDER)}
RANK["hw"] = RANK["nodes"]
ROS_FREE = {"core", "plants", "sim"}
ROS_ROOTS = {"rclpy", "rosidl_runtime_py", "omni_polar_msgs", "std_msgs", "nav_msgs",
             "geometry_msgs", "sensor_msgs", "diagnostic_msgs", "lifecycle_msgs", "std_srvs",
             "tf2_ros", "tf2_msgs", "builtin_interfaces", "ament_index_python"}


def module_name(path):
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


#: Unit of the core -> its rank; a module imports its own unit or a lower rank.
CORE_UNITS = {"foundation": 0, "control": 1, "paper": 2, "platform": 2, "reference": 2,
              "fusion": 2,
              "params": 3, "identification": 4, "top": 5}
FOUNDATION = {"errors", "types", "kinematics", "odometry", "sampling"}
TOP = {"presets", "controllers"}


def core_unit(module):
    """Return the core unit of ``module`` (None outside the core or for the package itself)."""
    parts = module.split(".")
    if parts[:2] != ["omni_polar_control", "core"] or len(parts) < 3:
        return None
    head = parts[2]
    if head in FOUNDATION:
        return "foundation"
    if head in TOP:
        return "top"
    return head


def core_violations(edges):
    """Return the imports inside the core that go up or sideways between its units."""
    bad = []
    for mod, targets in edges.items():
        src = core_unit(mod)
        if src is None:
            continue
        for target, line in targets:
            dst = core_unit(target)
            if dst is None or dst == src:
                continue
            if CORE_UNITS[dst] >= CORE_UNITS[src]:
                bad.append(f"{mod}:{line} ({src}) imports {target} ({dst})")
    return bad


def layer_of(module):
    parts = module.split(".")
    if parts[0] == "omni_polar_hw":
        return "hw"
    if len(parts) >= 2 and parts[1] in RANK:
        return parts[1]
    return None


def all_modules():
    mods = {}
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            mods[module_name(path)] = path
    return mods


def imports_of(path, module):
    """Yield ``(imported module, line, inside_function)`` for every import in ``path``."""
    tree = ast.parse(path.read_text(), str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    func_lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for sub in ast.walk(node):
                if isinstance(sub, (ast.Import, ast.ImportFrom)):
                    func_lines.add(sub.lineno)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno, node.lineno in func_lines
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[:len(anchor) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            yield base, node.lineno, node.lineno in func_lines
            for alias in node.names:  # ``from pkg import module`` names a module too
                yield f"{base}.{alias.name}", node.lineno, node.lineno in func_lines


def project_edges():
    mods = all_modules()
    edges = {}
    for mod, path in mods.items():
        out = edges.setdefault(mod, set())
        for target, line, _ in imports_of(path, mod):
            if target in mods and target != mod:
                out.add((target, line))
    return mods, edges


def test_every_module_has_a_layer():
    mods = all_modules()
    homeless = [m for m in mods if m not in PACKAGES and layer_of(m) is None]
    assert homeless == [], "modules outside the layer folders: " + ", ".join(homeless)
    # Each layer folder exists and holds code: the order above is the tree's.
    for name in ORDER:
        assert any(layer_of(m) == name and m.count(".") >= 2 for m in mods), name


def test_no_upward_import():
    _, edges = project_edges()
    bad = []
    for mod, targets in edges.items():
        src = layer_of(mod)
        for target, line in targets:
            dst = layer_of(target)
            if src is None or dst is None:
                continue
            if RANK[dst] > RANK[src] or (src == "nodes" and dst == "hw"):
                bad.append(f"{mod}:{line} ({src}) imports {target} ({dst})")
    assert bad == [], "\n".join(bad)


def test_core_units_import_downward_only():
    mods, edges = project_edges()
    units = {core_unit(m) for m in mods} - {None}
    assert units <= set(CORE_UNITS), units - set(CORE_UNITS)
    assert core_violations(edges) == []


def test_the_core_check_sees_a_sideways_and_an_upward_import():
    # paper and platform share a rank: one importing the other is refused, as
    # is identification reaching up to the factory; a downward import passes.
    edges = {"omni_polar_control.core.paper.law": {("omni_polar_control.core.platform.model", 3)},
             "omni_polar_control.core.identification.fit": {
                 ("omni_polar_control.core.controllers", 5),
                 ("omni_polar_control.core.kinematics", 6)}}
    bad = core_violations(edges)
    assert len(bad) == 2 and "platform.model" in bad[0] and "controllers" in bad[1]


def test_no_import_circle():
    _, edges = project_edges()
    graph = {m: {t for t, _ in ts} for m, ts in edges.items()}
    # A package's __init__ is what ``import pkg.sub`` runs first: not an edge back.
    state, stack, circles = {}, [], []

    def visit(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt in PACKAGES or nxt.endswith(tuple("." + n for n in ORDER)):
                continue
            if state.get(nxt) == 1:
                circles.append(stack[stack.index(nxt):] + [nxt])
            elif nxt not in state:
                visit(nxt)
        stack.pop()
        state[node] = 2

    for mod in sorted(graph):
        if mod not in state:
            visit(mod)
    assert circles == [], "\n".join(" -> ".join(c) for c in circles)


@pytest.mark.parametrize("layer", sorted(ROS_FREE))
def test_ros_free_layers_import_no_ros(layer):
    mods = all_modules()
    bad = []
    for mod, path in mods.items():
        if layer_of(mod) != layer:
            continue
        for target, line, inside in imports_of(path, mod):
            root = target.split(".")[0]
            if root in ROS_ROOTS:
                bad.append(f"{mod}:{line} imports {target}")
            if root == "matplotlib" and not inside:
                bad.append(f"{mod}:{line} imports matplotlib at module level (draw in a function)")
    assert bad == [], "\n".join(bad)


def test_law_modules_never_draw():
    # Plotting stays out of the control law and its helpers altogether.
    mods = all_modules()
    for mod, path in mods.items():
        if layer_of(mod) == "core":
            roots = {t.split(".")[0] for t, _, _ in imports_of(path, mod)}
            assert "matplotlib" not in roots, mod


def test_the_checker_sees_an_upward_and_a_function_local_import(tmp_path):
    # The reader must find imports inside functions and relative ones, or the
    # rules above would pass vacuously.
    src = ("import math\n"
           "def f():\n"
           "    from omni_polar_control.cli import bringup\n"
           "    from . import law\n")
    path = tmp_path / "x.py"
    path.write_text(src)
    found = list(imports_of(path, "omni_polar_control.core.x"))
    assert ("omni_polar_control.cli.bringup", 3, True) in found
    assert ("omni_polar_control.core.law", 4, True) in found
    assert ("math", 1, False) in found
    assert layer_of("omni_polar_control.cli.bringup") == "cli"
    assert RANK["cli"] > RANK["core"]
