"""One robot description: its defaults are written once, in the core (no ROS).

`robot_description.ROBOT`'s defaults come from `Geometry` and `PlatformParams`;
``config/platform.yaml``'s ``/**:`` section (for every node) holds only what a
robot measures differently, and the node files never restate ``robot.*``.
"""

import math
import pathlib
import re

import pytest
import yaml

from omni_polar_control.cli.bringup_args import (
    default_params,
    node_overrides,
    override_args,
    params_file_args,
    parse_args,
)
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.params import robot_description as rd
from omni_polar_control.core.platform.description import VARIANT_FIELDS
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_hw.node_config import PARAMETERS, build

REPO = pathlib.Path(__file__).resolve().parent.parent
CONFIG = REPO / "config"

# Every spelling a node section ever used for these quantities (the last
# dotted part of a key): a restatement under any of them would be a second,
# possibly disagreeing, statement of the robot.
QUANTITIES = {
    "L": r"wheel_distance_l|wheel_base|wheel_distance",
    "R": r"wheel_radius_r|wheel_radius",
    "pulses per rev": r"pulses_per_rev",
    "quadrature": r"quadrature",
    "gear ratio": r"gear_ratio",
    "counts per wheel turn": r"counts_per_wheel_rev|counts_per_rev",
}


def config_keys():
    """Return ``[(file, section, key)]`` of every parameter in config/*.yaml."""
    out = []
    for path in sorted(CONFIG.glob("*.yaml")):
        for section, body in yaml.safe_load(path.read_text()).items():
            for key in body["ros__parameters"]:
                out.append((path.name, section, key))
    return out


def test_config_never_restates_geometry_or_encoder_resolution():
    keys = config_keys()
    assert {f for f, _, _ in keys} <= {"platform.yaml", "sim.yaml", "robot.yaml"}
    for name, pattern in QUANTITIES.items():
        hits = [(f, s, k) for f, s, k in keys if re.fullmatch(pattern, k.rsplit(".", 1)[-1])]
        # Only platform.yaml's "/**" may state one (a measured robot), and once.
        assert len(hits) <= 1, (name, hits)
        assert all(h[:2] == ("platform.yaml", "/**") for h in hits), (name, hits)


def test_platform_yaml_states_only_description_rows_that_differ():
    doc = yaml.safe_load((CONFIG / "platform.yaml").read_text())
    assert list(doc) == ["/**"]
    values = doc["/**"]["ros__parameters"]
    rows = {p.name: p for p in rd.ROBOT}
    assert set(values) <= set(rows)
    for name, value in values.items():
        assert rows[name].check(value) is None, rows[name].check(value)
        assert value != rows[name].default, f"{name}: restates the default"
    # The node files restate none of it.
    for name in ("sim.yaml", "robot.yaml"):
        for section, body in yaml.safe_load((CONFIG / name).read_text()).items():
            assert not [k for k in body["ros__parameters"] if k.startswith("robot.")], section
    # 300 lines x 4 x gear 20 = 24000 counts per wheel turn.
    assert rd.counts_per_wheel_rev({**rd.DEFAULTS, **values}) == 24000.0


def test_description_defaults_are_the_platform_model_defaults():
    d = rd.DEFAULTS
    built = PlatformParams(geometry=rd.geometry(d), **rd.platform_fields(d))
    assert built == PlatformParams()
    # The motor constants make a lifted wheel respond with the nominal Eq. 11
    # alpha, beta (PlatformParams.from_free_wheel(0.4, 0.4) gives these defaults).
    alpha, beta = built.free_wheel_alpha_beta()
    assert alpha == pytest.approx(d["robot.drive.alpha_nominal"], rel=1e-12)
    assert beta == pytest.approx(d["robot.drive.beta_nominal"], rel=1e-12)
    # Every PlatformParams field but geometry, the per-wheel spread and the variants is described.
    fields = set(PlatformParams.__dataclass_fields__) - {"geometry", "wheel_spread",
                                                         *VARIANT_FIELDS}
    assert set(rd.PLATFORM_FIELDS) == fields


def test_description_rows_are_read_only_with_units():
    names = [p.name for p in rd.ROBOT]
    assert len(names) == len(set(names))
    assert all(p.read_only and p.unit and p.name.startswith("robot.") for p in rd.ROBOT)


def test_hardware_node_encoder_and_sim_plant_follow_the_description():
    names = {p.name for p in PARAMETERS}
    assert names >= set(rd.DEFAULTS)
    assert not names & {"encoder.pulses_per_rev", "encoder.quadrature", "encoder.gear_ratio"}
    cfg = build({"robot.wheel_distance_l": 0.25, "robot.wheel_radius_r": 0.05,
                 "robot.encoder.pulses_per_rev": 500, "robot.drive.alpha_nominal": 0.6,
                 "sim.plant": "eq11"})
    # 500 x 4 x 20 = 40000 counts per wheel turn, decoded and simulated alike.
    assert cfg.encoder.counts_per_rev == 40000 and cfg.sim.encoder.counts_per_rev == 40000
    assert (cfg.sim.geometry.L, cfg.sim.geometry.R) == (0.25, 0.05)
    assert cfg.sim.motor.alpha == 0.6 and cfg.sim.motor.beta == 0.4
    # Plant truth set on purpose (a test hiding the real plant) wins.
    cfg = build({"robot.wheel_distance_l": 0.25, "sim.wheel_base": 0.24, "sim.beta": 0.0,
                 "sim.plant": "eq11"})
    assert cfg.sim.geometry.L == 0.24 and cfg.sim.motor.beta == 0.0
    for name, bad in (("sim.wheel_base", 0.0), ("sim.alpha", -0.5)):
        with pytest.raises(ParameterError, match=re.escape(name)):
            build({name: bad, "sim.plant": "eq11"})


def test_shipped_configs_build_the_same_robot_on_every_node():
    platform = yaml.safe_load((CONFIG / "platform.yaml").read_text())["/**"]["ros__parameters"]
    platform = {**rd.DEFAULTS, **platform}
    for name in ("sim.yaml", "robot.yaml"):
        hw = yaml.safe_load((CONFIG / name).read_text())["hardware_node"]["ros__parameters"]
        cfg = build({**platform, **hw})
        assert cfg.sim.geometry == rd.geometry(platform)
        assert cfg.encoder.counts_per_rev == rd.counts_per_wheel_rev(platform)
    assert rd.count_resolution(platform) == pytest.approx(2 * math.pi / 24000.0)


def test_bringup_takes_several_params_files_in_order(tmp_path):
    files = [tmp_path / f"{n}.yaml" for n in "abc"]
    for f in files:
        f.write_text("{}\n")
    a, b, c = (str(f) for f in files)
    for argv in (["--params", a, b, c], ["--params", a, "--params", b, c],
                 ["--params", a, "--params", b, "--params", c]):
        args, ros_args = parse_args([*argv, "--ros-args", "-r", "x:=y"])
        assert args.params == files and ros_args == ["--ros-args", "-r", "x:=y"]
    assert params_file_args(files) == ["--params-file", a, "--params-file", b,
                                       "--params-file", c]
    assert default_params(CONFIG, sim=True) == [CONFIG / "platform.yaml", CONFIG / "sim.yaml"]
    assert default_params(CONFIG, sim=False) == [CONFIG / "platform.yaml",
                                                 CONFIG / "robot.yaml"]
    with pytest.raises(SystemExit):
        parse_args(["--params", a, str(tmp_path / "missing.yaml")])


def test_bringup_overrides_name_their_node(tmp_path):
    # A plain "-p auto_activate:=false" is filed under "/**", which ROS applies
    # before the node's own section once platform.yaml's "/**" came first: the
    # node file's "auto_activate: true" would win. Named, it comes last and wins.
    (tmp_path / "a.yaml").write_text("{}\n")
    args, _ = parse_args(["--sim", "--params", str(tmp_path / "a.yaml"),
                          "-p", "trajectory_node:scenario:=limacon-robot"])
    assert override_args(args, "hardware_node") == [
        "-p", "hardware_node:auto_activate:=false", "-p", "hardware_node:backend:=sim"]
    assert override_args(args, "trajectory_node") == [
        "-p", "trajectory_node:autostart:=false", "-p", "trajectory_node:scenario:=limacon-robot"]
    # The single process gives them to each node itself (no rcl filing).
    assert node_overrides(args, "trajectory_node") == ["autostart:=false",
                                                        "scenario:=limacon-robot"]


@pytest.mark.ros  # the node modules import rclpy
def test_every_node_declares_the_whole_description():
    from omni_polar_control.nodes.controller_params import FIXED
    from omni_polar_control.nodes.odometry_node import PARAMS as ODOMETRY
    from omni_polar_control.nodes.trajectory_node import PARAMS as TRAJECTORY

    for table in (FIXED, ODOMETRY, TRAJECTORY, PARAMETERS):
        names = [p.name for p in table]
        assert len(names) == len(set(names))
        assert set(names) >= set(rd.DEFAULTS)
        # The old per-node names are gone (a file still setting them would be ignored).
        assert not set(names) & {"wheel_distance_l", "wheel_radius_r", "counts_per_wheel_rev"}
