"""trajectory_node mode velocity: the node side of cmd_vel teleop (nodes/trajectory_teleop.py).

The node in this test's process, its executor never spun: commands are handed to
``on_cmd_vel`` and ticks called by hand. The reference itself is tested without
ROS (test_velocity_reference.py), the graph in test_graph_teleop.py.
"""

import argparse
import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros
DOMAIN = 65


@pytest.fixture
def make_node():
    import rclpy

    from omni_polar_control.nodes.trajectory_node import TrajectoryNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    made = []

    def make(**params):
        from rclpy.parameter import Parameter

        node = TrajectoryNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        made.append(node)
        return node

    yield make
    for n in made:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _stamped(vx=0.0, vy=0.0, wz=0.0, frame="base_link"):
    from geometry_msgs.msg import TwistStamped

    msg = TwistStamped()
    msg.header.frame_id = frame
    msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z = vx, vy, wz
    return msg


def _state(node, z):
    from omni_polar_control.nodes import conversions as conv
    from omni_polar_msgs.msg import ControllerState

    now = node.get_clock().now().nanoseconds * 1e-9
    return conv.controller_state_msg(now, "platform", "practical",
                                     ControllerState.STATUS_RUNNING, None, 1e-4, 0, 1, "odom",
                                     0, pose=(now - 0.002, z))


def test_velocity_mode_takes_precedence_over_the_scenario_and_has_no_ramp(make_node):
    from omni_polar_control.core.reference.velocity_reference import VelocityReference
    from omni_polar_control.nodes.trajectory_teleop import VELOCITY_NAME

    node = make_node(mode="velocity", scenario="ellipse-robot", start_ramp_s=2.0)
    assert isinstance(node.base.reference, VelocityReference)
    assert node.base.name == VELOCITY_NAME
    assert node.base.reference.limits.max_linear_accel == 0.2
    node.on_state(_state(node, (0.01, 0.0, 0.0)))
    node.tick()
    s = node.base.last_sample
    assert s.z_d.tolist() == [0.01, 0.0, 0.0]  # anchored on the robot's pose


def test_commands_in_another_frame_or_not_finite_are_refused(make_node):
    node = make_node(mode="velocity")
    ref = node.base.reference
    node.on_cmd_vel(_stamped(0.1, frame="odom"))
    node.on_cmd_vel(_stamped(math.nan))
    node.on_cmd_vel(_stamped(wz=1e9))
    assert ref.refused == 3 and ref._cmd is None
    node.on_cmd_vel(_stamped(0.1, frame=""))  # an empty frame is base_link
    node.on_cmd_vel(_stamped(0.1))
    assert ref.refused == 3 and ref._cmd == (0.1, 0.0, 0.0)


def test_plain_twist_with_cmd_vel_stamped_false(make_node):
    from geometry_msgs.msg import Twist

    node = make_node(mode="velocity", cmd_vel_stamped=False)
    msg = Twist()
    msg.linear.y = 0.05
    node.on_cmd_vel(msg)
    assert node.base.reference._cmd == (0.0, 0.05, 0.0)


def test_commands_are_ignored_outside_velocity_mode(make_node):
    node = make_node()
    node.on_cmd_vel(_stamped(0.1))  # tracking the scenario: nothing to hand it to
    assert not hasattr(node.base.reference, "refused")


def test_switching_to_velocity_at_run_time_starts_where_the_reference_is(make_node):
    from rclpy.parameter import Parameter

    node = make_node(scenario="", curve="0.2", phi_rate=0.2)
    for _ in range(20):
        node.tick()
    last = node.base.last_sample
    assert last.z_d_dot[1] == pytest.approx(0.2)
    assert node.set_parameters([Parameter("mode", value="velocity")])[0].successful
    node.tick()
    first = node.base.last_sample
    assert node.base.name == "velocity (cmd_vel)"
    # Continuous: a tick on along the circle, braking (no command) at 0.2 m/s^2.
    assert np.allclose(first.z_d, last.z_d, atol=0.05 * 0.2 * 0.2 + 1e-3)
    assert first.z_d_dot[1] == pytest.approx(0.2, abs=0.2 * 0.05 / 0.2 + 1e-3)


def test_bringup_teleop_selects_velocity_mode():
    from omni_polar_control.cli.bringup_args import node_overrides

    args = argparse.Namespace(teleop=True, param=[], namespace="", sim=True, excite=False)
    assert "mode:=velocity" in node_overrides(args, "trajectory_node")
    args.teleop = False
    assert "mode:=velocity" not in node_overrides(args, "trajectory_node")
