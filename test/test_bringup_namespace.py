"""bringup --namespace: the arguments, the frames, the namespaced params files (no ROS).

The graph itself (two robots in one domain) is run in test_graph_two_robots.py.
"""

import pytest
import yaml

from omni_polar_control.cli.bringup_args import (
    FRAME_PARAMS,
    NODES,
    PROCESSES,
    child_param_args,
    namespaced_params,
    node_overrides,
    parse_args,
    resolve_namespace,
)


@pytest.fixture
def params(tmp_path):
    """Two params files as bringup's defaults are: a '/**' file, then node sections."""
    a, b = tmp_path / "platform.yaml", tmp_path / "sim.yaml"
    a.write_text("/**:\n  ros__parameters:\n    robot.wheel_radius_r: 0.05\n")
    b.write_text("hardware_node:\n  ros__parameters:\n    auto_activate: true\n"
                 "trajectory_node:\n  ros__parameters:\n    scenario: ellipse-robot\n"
                 "/abs_node:\n  ros__parameters:\n    x: 1\n")
    return [a, b]


def test_namespace_is_added_to_the_ros_arguments_once(params):
    args, ros_args = parse_args(["--sim", "--params", *map(str, params), "--namespace", "/r1/"])
    assert args.namespace == "r1"
    assert ros_args == ["--ros-args", "-r", "__ns:=/r1"]
    # Given as a remap instead, it is the graph's namespace too (frames follow), not doubled.
    args, ros_args = parse_args(["--params", *map(str, params), "--ros-args", "-r",
                                 "__ns:=/fleet/r2"])
    assert args.namespace == "fleet/r2" and ros_args.count("-r") == 1
    # No namespace: the ROS arguments are left as they came.
    args, ros_args = parse_args(["--params", *map(str, params)])
    assert args.namespace == "" and ros_args == []


@pytest.mark.parametrize("bad", ["1robot", "r 1", "r-1", "r1//x"])
def test_a_name_ros_refuses_is_refused_with_the_option(params, bad, capsys):
    with pytest.raises(SystemExit):
        parse_args(["--params", *map(str, params), "--namespace", bad])
    assert "--namespace" in capsys.readouterr().err


def test_namespace_and_remap_must_agree():
    assert resolve_namespace("r1", ["--ros-args", "-r", "__ns:=/r1"]) == "r1"
    with pytest.raises(ValueError, match="disagree"):
        resolve_namespace("r1", ["--ros-args", "-r", "__ns:=/r2"])


def test_every_node_gets_its_frames_prefixed(params):
    args, _ = parse_args(["--sim", "--params", *map(str, params), "--namespace", "r1",
                          "-p", "controller_node:frame_id:=map"])
    for node in NODES:
        items = node_overrides(args, node)
        for name, frame in FRAME_PARAMS[node].items():
            assert f"{name}:=r1/{frame}" in items, (node, items)
    # A frame the user names wins: it comes after bringup's own.
    items = node_overrides(args, "controller_node")
    assert items.index("frame_id:=map") > items.index("frame_id:=r1/odom")
    # Every frame parameter of every node, both REP-105 frames between them.
    assert {f for frames in FRAME_PARAMS.values() for f in frames.values()} == {
        "odom", "base_link"}
    args, _ = parse_args(["--params", *map(str, params)])
    assert not any("frame" in i for n in NODES for i in node_overrides(args, n))


def test_params_files_move_their_node_sections_under_the_namespace(params, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    copies = namespaced_params(params, "r1", out)
    assert len(copies) == 2
    first, second = (yaml.safe_load(c.read_text()) for c in copies)
    assert list(first) == ["/**"]  # wildcards stay
    # rcl files "hardware_node" as "/hardware_node": it would not reach /r1/hardware_node.
    assert list(second) == ["/r1/hardware_node", "/r1/trajectory_node", "/abs_node"]
    assert second["/r1/hardware_node"] == {"ros__parameters": {"auto_activate": True}}


def test_overrides_come_last_in_the_nodes_own_section(params, tmp_path):
    args, _ = parse_args(["--sim", "--params", *map(str, params), "--namespace", "r2",
                          "-p", "trajectory_node:scenario:=limacon-robot",
                          "-p", "trajectory_node:goal:=[0.2, 0.0, 1.5]"])
    cmd = child_param_args(args, "trajectory_node", tmp_path)
    files = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--params-file"]
    assert cmd.count("--params-file") == 3 and "-p" not in cmd
    last = yaml.safe_load(open(files[-1]).read())
    values = last["/r2/trajectory_node"]["ros__parameters"]
    # Typed as a -p value would be (YAML): a string, a list of floats, a bool.
    assert values["scenario"] == "limacon-robot"
    assert values["goal"] == [0.2, 0.0, 1.5]
    assert values["autostart"] is False and values["frame_id"] == "r2/odom"
    # Without a namespace: the files as given and node-qualified -p items, as before.
    args, _ = parse_args(["--params", *map(str, params)])
    cmd = child_param_args(args, "hardware_node", tmp_path)
    assert cmd[:4] == ["--params-file", str(params[0]), "--params-file", str(params[1])]
    assert "-p" in cmd


def test_one_process_of_two_nodes_gets_the_overrides_of_both(params, tmp_path):
    # bringup's hardware process hosts hardware_node and odometry_node: each node's own
    # overrides, and only its own, reach it (qualified by node, or in its section).
    nodes = PROCESSES["hardware_odometry"]
    assert set(nodes) == {"hardware_node", "odometry_node"}
    assert sorted(n for ns in PROCESSES.values() for n in ns) == sorted(NODES)
    args, _ = parse_args(["--sim", "--params", *map(str, params),
                          "-p", "odometry_node:slip_fraction:=0.02"])
    cmd = child_param_args(args, nodes, tmp_path)
    items = [cmd[i + 1] for i, a in enumerate(cmd) if a == "-p"]
    assert "hardware_node:auto_activate:=false" in items
    assert "odometry_node:slip_fraction:=0.02" in items
    assert all(i.split(":")[0] in nodes for i in items), items
    args, _ = parse_args(["--sim", "--params", *map(str, params), "--namespace", "r1",
                          "-p", "odometry_node:slip_fraction:=0.02"])
    cmd = child_param_args(args, nodes, tmp_path)
    last = [yaml.safe_load(open(cmd[i + 1]).read()) for i, a in enumerate(cmd)
            if a == "--params-file"][-2:]
    assert last[0]["/r1/hardware_node"]["ros__parameters"]["auto_activate"] is False
    assert last[1]["/r1/odometry_node"]["ros__parameters"] == {
        "odom_frame": "r1/odom", "base_frame": "r1/base_link", "slip_fraction": 0.02}
