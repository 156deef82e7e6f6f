"""What a person or a tool looks at, on the running sim graph (bringup --sim).

One graph for the file: the reference's curve on ``reference_path`` (transient-local:
a subscriber that joins late gets it, its points on the scenario's curve as the core
computes it), ``desired_pose`` and ``travelled_path``; the controller's and the
trajectory's statuses on ``/diagnostics``; ``joint_states`` equal to the wheel states
of the same readings; after an e-stop the latched ``estop_state`` seen by a late
subscriber and the controller's status naming the hold within 1.5 s of its first held
cycle (both by the messages' own stamps); a new scenario republishes ``reference_path``.
"""

import math
import os
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from omni_polar_control.core.reference.path_points import reference_points
from omni_polar_control.nodes.conversions_fields import quaternion_to_yaw
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_msgs.msg import ControllerState, WheelState
from rosproc import Listener, call_idempotent, executable, start, stop, wait_for

pytestmark = pytest.mark.graph

DOMAIN = int(os.environ.get("OMNI_POLAR_VIEW_DOMAIN", "147"))  # no other test uses 147
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
SCENARIO = SCENARIOS["ellipse-robot"]  # the trajectory node's default scenario


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def off_curve(x, y, curve=SCENARIO.curve):
    """|r - f(phi)| [m] of a point about the pole (polar_origin 0, 0)."""
    return abs(math.hypot(x, y) - curve.f(math.atan2(y, x)))


def call(listener, srv_type, name, request):
    # estop and set_parameters: the same if a lost answer makes it resend.
    return call_idempotent(listener.node, srv_type, name, request)


def late(listener, msg_type, topic, timeout=10.0):
    """Subscribe now, transient-local, and return the first message (None: none came)."""
    got = []
    sub = listener.node.create_subscription(msg_type, topic, got.append, LATCHED)
    try:
        wait_for(lambda: got, timeout)
        return got[0] if got else None
    finally:
        listener.node.destroy_subscription(sub)


def statuses(listener, suffix):
    return [(stamp(arr), st) for _, arr in listener.get("/diagnostics") for st in arr.status
            if st.name.endswith(suffix)]


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    log = tmp_path_factory.mktemp("view") / "bringup.log"
    proc = start([executable("bringup"), "--sim", "--status-period", "0"], DOMAIN,
                 log_path=log)
    lis = Listener(DOMAIN, {"/diagnostics": DiagnosticArray, "joint_states": JointState,
                            "wheel_states": WheelState, "controller_state": ControllerState,
                            "desired_pose": PoseStamped, "travelled_path": Path})

    def driving():
        recs = lis.get("wheel_states")[-5:]
        return len(recs) == 5 and any(abs(v) > 0.05 for _, m in recs for v in m.applied_voltage)

    try:
        assert wait_for(driving, 40.0), log.read_text()
        yield lis, log
    finally:
        lis.close()
        stop(proc)


def test_a_late_subscriber_gets_the_reference_path_on_the_curve(graph):
    lis, log = graph
    path = late(lis, Path, "reference_path")
    assert path is not None, log.read_text()
    assert path.header.frame_id == "odom" and len(path.poses) > 100
    assert max(off_curve(p.pose.position.x, p.pose.position.y) for p in path.poses) < 1e-6
    assert all(p.header.frame_id == "odom" for p in path.poses)
    # The core's points, as they are: positions and the held heading.
    want = reference_points(SCENARIO.make_reference(), 0.005, 2000)
    assert len(path.poses) == len(want)
    for p, (x, y, theta) in zip(path.poses, want):
        assert (p.pose.position.x, p.pose.position.y) == pytest.approx((x, y), abs=1e-12)
        assert quaternion_to_yaw(p.pose.orientation) == pytest.approx(theta, abs=1e-9)
    # The desired pose is on the curve too, and the travelled path grows behind the robot.
    def travelled_grew():
        recs = lis.get("travelled_path")
        return lis.get("desired_pose") and recs and len(recs[-1][1].poses) >= 3

    assert wait_for(travelled_grew, 5.0)
    pose = lis.get("desired_pose")[-1][1]
    assert pose.header.frame_id == "odom"
    assert off_curve(pose.pose.position.x, pose.pose.position.y) < 1e-6
    travelled = lis.get("travelled_path")[-1][1].poses
    steps = [math.hypot(b.pose.position.x - a.pose.position.x,
                        b.pose.position.y - a.pose.position.y)
             for a, b in zip(travelled, travelled[1:])]
    assert steps and min(steps) >= 0.01 - 1e-12  # travelled_path_spacing_m


def test_diagnostics_have_the_controller_and_the_trajectory(graph):
    lis, log = graph
    # Two more of each since the robot drives: the last one's rate counts driving cycles only.
    seen = {n: len(statuses(lis, n)) for n in ("controller_node: controller",
                                               "trajectory_node: reference")}
    assert wait_for(lambda: all(len(statuses(lis, n)) >= k + 2 for n, k in seen.items()),
                    5.0), log.read_text()
    _, ctl = statuses(lis, "controller_node: controller")[-1]
    values = {kv.key: kv.value for kv in ctl.values}
    assert ctl.level == b"\x00" and ctl.message.startswith("running"), ctl
    assert float(values["rate_hz_achieved"]) > 50.0
    assert {"overruns", "compute_p99_ms", "estimate_at_bound"} <= set(values)
    _, ref = statuses(lis, "trajectory_node: reference")[-1]
    values = {kv.key: kv.value for kv in ref.values}
    assert ref.level == b"\x00" and values["state"] == "running"
    assert values["mode"] == "tracking" and float(values["reference_time_s"]) > 0.0


def test_joint_states_are_the_wheel_states_of_the_same_readings(graph):
    lis, _ = graph
    assert wait_for(lambda: len(lis.get("joint_states")) > 10, 5.0)
    wheels = {stamp(m): m for _, m in lis.get("wheel_states")}
    pairs = [(j, wheels[stamp(j)]) for _, j in lis.get("joint_states") if stamp(j) in wheels]
    assert len(pairs) > 5
    for j, w in pairs:
        assert list(j.name) == ["wheel_1", "wheel_2", "wheel_3"]
        assert list(j.position) == list(w.angle) and list(j.velocity) == list(w.velocity)
        assert list(j.effort) == list(w.applied_voltage)


def test_an_estop_is_latched_for_late_subscribers_and_named_by_the_controller(graph):
    lis, log = graph
    assert late(lis, Bool, "estop_state").data is False
    assert call(lis, Trigger, "/hardware_node/estop", Trigger.Request()).success
    time.sleep(0.5)
    assert late(lis, Bool, "estop_state").data is True, log.read_text()

    def first_estop_hold():
        held = [stamp(m) for _, m in lis.get("controller_state")
                if m.hold_reason == ControllerState.HOLD_ESTOP]
        return min(held) if held else None

    assert wait_for(first_estop_hold, 5.0)
    t_hold = first_estop_hold()
    assert wait_for(lambda: [t for t, st in statuses(lis, "controller_node: controller")
                             if st.level == b"\x01" and "estop" in st.message], 3.0)
    warned = min(t for t, st in statuses(lis, "controller_node: controller")
                 if st.level == b"\x01" and "estop" in st.message)
    assert t_hold <= warned <= t_hold + 1.5, (t_hold, warned)


def test_a_new_scenario_republishes_the_reference_path(graph):
    lis, log = graph
    req = SetParameters.Request(parameters=[
        Parameter("scenario", value="limacon-robot").to_parameter_msg()])
    res = call(lis, SetParameters, "/trajectory_node/set_parameters", req)
    assert res.results[0].successful, res.results[0].reason
    path = late(lis, Path, "reference_path")
    curve = SCENARIOS["limacon-robot"].curve
    assert len(path.poses) > 100, log.read_text()
    assert max(off_curve(p.pose.position.x, p.pose.position.y, curve) for p in path.poses) \
        < 1e-6
