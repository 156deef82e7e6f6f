"""Every module of both packages imports: a moved or renamed name fails here, not at node start.

Under the core-only check (no ROS on that Python) the layers that need ROS
(``nodes``, ``cli``, the hardware node and its message helpers) are left out
of the list, as `conftest.py` leaves out the ROS test files.
"""

import importlib
import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
NEEDS_ROS = ("omni_polar_control.nodes", "omni_polar_control.cli",
             "omni_polar_hw.hardware_node", "omni_polar_hw.hw_messages",
             "omni_polar_hw.hw_loop")


def package_modules():
    out = []
    for pkg in ("omni_polar_control", "omni_polar_hw"):
        for path in sorted((REPO / pkg).rglob("*.py")):
            parts = list(path.relative_to(REPO).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out.append(".".join(parts))
    if os.environ.get("OMNI_POLAR_CORE_ONLY") == "1":
        out = [m for m in out if not m.startswith(NEEDS_ROS)]
    return out


def test_the_list_covers_the_layers():
    names = package_modules()
    for layer in ("core.control", "core.platform", "core.identification", "plants", "sim"):
        assert any(f"omni_polar_control.{layer}." in m for m in names), layer


@pytest.mark.parametrize("module", package_modules())
def test_module_imports(module):
    importlib.import_module(module)
