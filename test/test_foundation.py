"""Foundation: core import without ROS, install layout, real two-process DDS, lint."""

import os
import pathlib
import shutil
import subprocess
import sys

import pytest

from rosproc import INSTALL, REPO, executable, start, stop

# The ROS-free layers (folders): every module there must import without ROS.
ROS_FREE_LAYERS = ("core", "plants", "sim")


def core_modules():
    pkg = REPO / "omni_polar_control"
    names = []
    for layer in ROS_FREE_LAYERS:
        names += sorted(f"{layer}.{p.stem}" for p in (pkg / layer).glob("*.py")
                        if p.stem != "__init__")
    return names


def test_core_imports_without_rclpy():
    mods = core_modules()
    assert {"core.errors", "core.types", "plants.motor", "sim.simulate"} <= set(mods)
    # A meta-path finder that refuses rclpy and the message packages: if any
    # core module imports them (even indirectly) the import fails loudly.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('rclpy', 'omni_polar_msgs', 'nav_msgs',"
        " 'std_msgs', 'geometry_msgs', 'matplotlib'):\n"
        "            raise ImportError('core imported ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        f"for m in {mods!r}:\n"
        "    __import__('omni_polar_control.' + m)\n"
        "assert 'rclpy' not in sys.modules\n"
        "print('ok', len(sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith("ok")


def test_blocker_catches_a_ros_import():
    # The same check must fail for a module that does import rclpy.
    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] == 'rclpy':\n"
        "            raise ImportError('core imported ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "import omni_polar_control.cli.dds_check\n"
    )
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode != 0 and "core imported rclpy" in out.stderr


def _executables():
    sys.path.insert(0, str(REPO))
    src = (REPO / "setup.py").read_text()
    ns = {}
    start_i = src.index("EXECUTABLES = {")
    exec(compile(src[start_i:src.index("}", start_i) + 1], "setup.py", "exec"), ns)  # noqa: S102
    return ns["EXECUTABLES"]


@pytest.mark.parametrize("pkg", ["omni_polar", "omni_polar_msgs"])
def test_install_layout_package(pkg):
    share = INSTALL / pkg / "share"
    assert (share / "ament_index" / "resource_index" / "packages" / pkg).is_file()
    assert (share / pkg / "package.xml").is_file()


def test_install_layout_executables():
    exes = _executables()
    assert len(exes) >= 7
    for name in exes:
        path = executable(name)
        assert path.is_file(), path
        assert os.access(path, os.X_OK), path


def test_ament_index_finds_both_packages():
    from ament_index_python.packages import get_package_share_directory

    for pkg in ("omni_polar", "omni_polar_msgs"):
        share = pathlib.Path(get_package_share_directory(pkg))
        assert (share / "package.xml").is_file()


def test_config_files_installed():
    share = INSTALL / "omni_polar" / "share" / "omni_polar" / "config"
    repo_cfg = sorted(p.name for p in (REPO / "config").glob("*.yaml"))
    assert sorted(p.name for p in share.glob("*.yaml")) == repo_cfg


@pytest.mark.graph
def test_every_interface_crosses_dds_between_two_processes(tmp_path):
    talker = start([executable("dds_check"), "talk", "--seconds", "30"], 11,
                   log_path=tmp_path / "talk.log")
    try:
        out = subprocess.run([str(executable("dds_check")), "listen", "--seconds", "20"],
                             env={**os.environ, "ROS_DOMAIN_ID": "11",
                                  "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                             capture_output=True, text=True, timeout=60)
    finally:
        stop(talker)
    assert out.returncode == 0, out.stderr
    from omni_polar_control.cli.dds_check import sample_messages

    lines = {ln.split(" ", 1)[0]: ln for ln in out.stdout.splitlines()}
    for topic, msg in sample_messages().items():
        # What the other process received prints exactly as what we built here.
        assert lines[topic] == f"{topic} {type(msg).__name__} {msg!r}"
    assert lines["dds_check/set_pose"].endswith("x=1.5 y=-2.5 theta=0.25")


def test_other_domain_does_not_hear(tmp_path):
    # Domain isolation is what lets graph tests run in parallel safely.
    talker = start([executable("dds_check"), "talk", "--seconds", "10"], 12,
                   log_path=tmp_path / "talk.log")
    try:
        out = subprocess.run([str(executable("dds_check")), "listen", "--seconds", "2"],
                             env={**os.environ, "ROS_DOMAIN_ID": "13",
                                  "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"},
                             capture_output=True, text=True, timeout=60)
    finally:
        stop(talker)
    assert out.returncode == 1
    assert "missing" in out.stderr


def test_workspace_layout_colcon_finds_both(tmp_path):
    # On the robot PC the repo sits in ws/src/omni_polar: colcon must be told
    # both base paths (it does not descend into a package); README says so.
    colcon = shutil.which("colcon")
    assert colcon, "colcon not on PATH (run tools/setup.sh)"
    src = tmp_path / "ws" / "src"
    src.mkdir(parents=True)
    (src / "omni_polar").symlink_to(REPO)
    out = subprocess.run([colcon, "list", "--names-only", "--base-paths", "src/omni_polar",
                          "src/omni_polar/omni_polar_msgs"], cwd=tmp_path / "ws",
                         capture_output=True, text=True, timeout=60)
    assert sorted(out.stdout.split()) == ["omni_polar", "omni_polar_msgs"], out.stderr


def test_lint_ruff():
    ruff = shutil.which("ruff")
    assert ruff, "ruff not on PATH (run tools/setup.sh)"
    out = subprocess.run([ruff, "check", "--no-cache", "."], cwd=REPO, capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr


def test_every_test_file_that_imports_ros_is_listed_for_the_core_check():
    # tools/run_core_tests.sh (Python 3.12, no ROS) leaves out conftest.ROS_TEST_FILES; a
    # new ROS test file missing there would break that check on machines that have 3.12.
    import re

    from conftest import ROS_TEST_FILES

    ros_import = re.compile(r"^\s*(from|import)\s+(rclpy|rosproc|omni_polar_msgs|rcl_interfaces"
                            r"|std_srvs|nav_msgs|lifecycle_msgs|builtin_interfaces|"
                            r"geometry_msgs|diagnostic_msgs|std_msgs)\b", re.M)
    found = sorted(p.name for p in (REPO / "test").glob("test_*.py")
                   if ros_import.search(p.read_text()))
    assert set(found) - set(ROS_TEST_FILES) == set(), found
    assert all((REPO / "test" / f).is_file() for f in ROS_TEST_FILES)
