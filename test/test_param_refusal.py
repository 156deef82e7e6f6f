"""A node refuses at start a value for a parameter its law or plant does not read (in-process).

The nodes are made in this process on a context of their own (no graph, no
spinning), given values as a params file and ``--ros-args -p`` would give
them: the refusal names the parameter, the value and the law or plant; what
the node does read is declared, the rest is not.
"""

import pytest

pytestmark = pytest.mark.ros
DOMAIN = 61


@pytest.fixture
def context():
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def make(cls, ctx, *args, params_file=None):
    cli = ["--ros-args"]
    if params_file is not None:
        cli += ["--params-file", str(params_file)]
    for a in args:
        cli += ["-p", a]
    return cls(context=ctx, cli_args=cli)


def test_controller_refuses_a_paper_gain_under_the_platform_law(context):
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_control.nodes.controller_node import ControllerNode

    with pytest.raises(ParameterError) as err:
        make(ControllerNode, context, "controller:=platform", "k1:=4.0")
    text = str(err.value)
    assert text.startswith("k1 is not read by controller platform") and "4.0" in text


def test_controller_refuses_a_value_from_its_params_file_section(context, tmp_path):
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_control.nodes.controller_node import ControllerNode

    f = tmp_path / "p.yaml"
    f.write_text("controller_node:\n  ros__parameters:\n    controller: adaptive\n"
                 "    platform.k1: 2.5\n")
    with pytest.raises(ParameterError, match=r"platform\.k1 is not read by controller adaptive"):
        make(ControllerNode, context, params_file=f)


def test_controller_declares_only_what_its_law_reads(context):
    from omni_polar_control.nodes.controller_node import ControllerNode

    node = make(ControllerNode, context, "controller:=adaptive", "k1:=4.0",
                "voltage_limit_v:=.inf")
    try:
        assert node.get_parameter("k1").value == 4.0 and node.config.k1 == 4.0
        assert node.config.voltage_limit == float("inf")
        assert not node.has_parameter("platform.k1")
        assert node.has_parameter("robot.body_mass_kg")  # the description: everywhere
    finally:
        node.destroy_node()
    node = make(ControllerNode, context)  # the defaults: the platform law
    try:
        assert node.kind_name == "platform" and node.has_parameter("platform.k1")
        assert not node.has_parameter("k1") and not node.has_parameter("lambda_alpha")
    finally:
        node.destroy_node()


def test_hardware_refuses_eq11_rows_on_the_rigid_body_and_sim_rows_off_sim(context):
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_hw.hardware_node import HardwareNode

    with pytest.raises(ParameterError) as err:
        make(HardwareNode, context, "sim.alpha:=0.31")
    assert str(err.value).startswith("sim.alpha is not read by sim.plant rigid_body")
    assert "0.31" in str(err.value)
    with pytest.raises(ParameterError, match="sim.seed is not read by backend serial"):
        make(HardwareNode, context, "backend:=serial", "sim.seed:=4")
    node = make(HardwareNode, context, "sim.plant:=eq11", "sim.alpha:=0.31")
    try:
        assert node.get_parameter("sim.alpha").value == 0.31
        assert not node.has_parameter("serial.port")
    finally:
        node.destroy_node()
