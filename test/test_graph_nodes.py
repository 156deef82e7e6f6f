"""Each node alone over real DDS: its services and run-time parameters.

The test drives the node from its own rclpy node (the `Listener`): it calls
the node's services (``set_parameters`` as ``ros2 param set`` does, the
trajectory's ``~/start``/``~/pause``/``~/restart``, the odometry's
``~/set_pose``) and, for the odometry, publishes the wheel states and pose
corrections itself, so every expected value is computed here from inputs
the test chose. One node per test, one test after another.
"""

import math
import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.srv import GetParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from std_srvs.srv import Trigger

from omni_polar_msgs.msg import PolarPose, PolarReference, WheelState
from omni_polar_msgs.srv import SetPose
from rosproc import Listener, call_idempotent, executable, start, stop, wait_for

pytestmark = pytest.mark.graph


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def now_stamp(offset=0.0):
    from builtin_interfaces.msg import Time

    t = time.time() + offset
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def call(listener, srv_type, name, request, timeout=10.0):
    """Call a service from the listener's node (its thread spins); return the response."""
    client = listener.node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f"{name} never appeared"
        future = client.call_async(request)
        assert wait_for(future.done, timeout), f"{name} did not answer"
        return future.result()
    finally:
        listener.node.destroy_client(client)


def set_params(listener, node, atomically=False, **values):
    """Set parameters of ``node``; return the list of SetParametersResult."""
    srv = SetParametersAtomically if atomically else SetParameters
    req = srv.Request(parameters=[Parameter(k, value=v).to_parameter_msg()
                                  for k, v in values.items()])
    suffix = "set_parameters_atomically" if atomically else "set_parameters"
    res = call_idempotent(listener.node, srv, f"/{node}/{suffix}", req)
    return [res.result] if atomically else list(res.results)


def get_param(listener, node, name):
    res = call_idempotent(listener.node, GetParameters, f"/{node}/get_parameters",
                          GetParameters.Request(names=[name]))
    return Parameter.from_parameter_msg(ParameterMsg(name=name, value=res.values[0])).value


@pytest.fixture
def node_proc(request, tmp_path):
    """Start ``(executable, domain, extra ros args)`` and a Listener on its domain."""
    name, domain, extra, topics = request.param
    proc = start([executable(name), "--ros-args", *extra], domain,
                 log_path=tmp_path / f"{name}.log")
    listener = Listener(domain, topics)
    try:
        yield proc, listener, tmp_path
    finally:
        listener.close()
        assert stop(proc) == 0, (tmp_path / f"{name}.log").read_text()


# ----------------------------------------------------------------- controller
@pytest.mark.parametrize("node_proc", [("controller_node", 81, ["-p", "rate_hz:=200", "-p",
                                                              "controller:=adaptive"], {})],
                         indirect=True)
def test_controller_gains_validated_at_run_time(node_proc):
    _proc, lis, _tmp = node_proc
    # Up with an integer for a float parameter (bringup -p controller_node:rate_hz:=200).
    assert get_param(lis, "controller_node", "rate_hz") == 200
    k1_default = get_param(lis, "controller_node", "k1")
    assert k1_default != 4.0  # else the accepted change below would prove nothing
    refused = {"k1": [math.nan, math.inf, -1.0], "k2": [-math.inf],
               "kp": [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [1.0, math.nan, 1.0]],
               "robot.wheel_radius_r": [0.06], "rate_hz": [200.0]}
    for name, values in refused.items():
        for value in values:
            (res,) = set_params(lis, "controller_node", **{name: value})
            assert not res.successful, (name, value)
            assert name in res.reason, (name, value, res.reason)
    # Nothing refused was applied.
    assert get_param(lis, "controller_node", "k1") == k1_default
    assert get_param(lis, "controller_node", "robot.wheel_radius_r") == 0.0508
    assert list(get_param(lis, "controller_node", "kp")) != [1.0, 2.0]
    (res,) = set_params(lis, "controller_node", k1=4.0)
    assert res.successful, res.reason
    assert get_param(lis, "controller_node", "k1") == 4.0
    # An integer is a number too (ros2 param set k1 5).
    (res,) = set_params(lis, "controller_node", k1=5)
    assert res.successful, res.reason
    assert get_param(lis, "controller_node", "k1") == 5
    (res,) = set_params(lis, "controller_node", k1="five")
    assert not res.successful and "k1" in res.reason


# ----------------------------------------------------------------- trajectory
def refs_after(lis, t_from):
    return [m for t, m in lis.get("reference") if t > t_from]


def trigger(lis, name):
    res = call(lis, Trigger, f"/trajectory_node/{name}", Trigger.Request())
    return res, time.monotonic()


@pytest.mark.parametrize("node_proc", [("trajectory_node", 82, ["-p", "autostart:=false"],
                                        {"reference": PolarReference})], indirect=True)
def test_trajectory_start_pause_restart_and_switch(node_proc):
    _proc, lis, tmp = node_proc
    # Before ~/start nothing is published (the node is up: its service answers).
    res, t_start = trigger(lis, "start")
    assert res.success
    assert not [t for t, _ in lis.get("reference") if t < t_start - 0.05]
    time.sleep(0.8)
    running = refs_after(lis, t_start + 0.05)
    assert len(running) > 20 and running[0].name == "ellipse-robot"
    # Running: the time base advances exactly as the stamps do (the node adds
    # now - last tick; only stalls > 5 periods are clamped, skipped here).
    pairs = [(a, b) for a, b in zip(running, running[1:]) if stamp(b) - stamp(a) < 0.045]
    assert len(pairs) > 10
    for a, b in pairs:
        assert b.reference_time - a.reference_time == pytest.approx(stamp(b) - stamp(a),
                                                                    abs=1e-6)
    assert running[-1].reference_time > running[0].reference_time + 0.3

    res, t_pause = trigger(lis, "pause")
    assert res.success
    time.sleep(0.5)
    paused = refs_after(lis, t_pause + 0.05)
    assert len(paused) > 10
    t_held = paused[0].reference_time
    assert t_held > running[-1].reference_time - 1e-9
    for m in paused:
        assert m.reference_time == t_held
        assert m.kind == PolarReference.KIND_REGULATION
        assert list(m.z_d_dot) == [0.0, 0.0, 0.0] and list(m.z_d_ddot) == [0.0, 0.0, 0.0]
        assert list(m.z_d) == list(paused[0].z_d)
    res, _ = trigger(lis, "pause")
    assert not res.success  # pausing twice is refused, with the state named
    assert "paused" in res.message

    # Resume continues the time base; restart takes it back to ~0.
    res, t_resume = trigger(lis, "start")
    assert res.success
    time.sleep(0.3)
    resumed = refs_after(lis, t_resume + 0.05)
    assert resumed and resumed[0].kind == PolarReference.KIND_TRACKING
    assert t_held < resumed[0].reference_time < t_held + 0.1
    res, t_restart = trigger(lis, "restart")
    assert res.success
    time.sleep(0.3)
    after = refs_after(lis, t_restart + 0.02)
    assert after[0].reference_time < resumed[-1].reference_time
    # The first tick after the restart adds one dt to 0: about a period, at most the
    # node's cap of 5 periods (50 ms) after a stall of this machine.
    assert min(m.reference_time for m in after) <= 0.05 + 1e-9

    # Switch to a user curve (one atomic change): new name, time from ~0, and
    # the published r_d really is the curve at phi_d.
    t_switch = time.monotonic()
    (res,) = set_params(lis, "trajectory_node", atomically=True, scenario="",
                        curve="0.25+0.05*cos(phi)")
    assert res.successful, res.reason
    time.sleep(0.4)
    curve = [m for m in refs_after(lis, t_switch) if m.name != "ellipse-robot"]
    assert curve and curve[0].name == "r = 0.25+0.05*cos(phi)"
    assert curve[0].reference_time <= 0.05 + 1e-9  # one dt, as after the restart
    for m in curve:
        assert m.z_d[0] == pytest.approx(0.25 + 0.05 * math.cos(m.z_d[1]), abs=1e-9)
    assert not [m for m in refs_after(lis, time.monotonic() - 0.2) if m.name == "ellipse-robot"]

    # A curve that tries to run code is refused, and nothing ran.
    marker = tmp / "pwned"
    (res,) = set_params(lis, "trajectory_node",
                        curve=f"__import__('os').system('touch {marker}')")
    assert not res.successful and "curve" in res.reason and "__import__" in res.reason
    t_bad = time.monotonic()
    time.sleep(0.2)
    assert not marker.exists()
    later = refs_after(lis, t_bad + 0.05)
    assert later and all(m.name == "r = 0.25+0.05*cos(phi)" for m in later)
    # The time base was not restarted by the refused change.
    assert later[0].reference_time > curve[-1].reference_time - 1e-9


# ------------------------------------------------------------------- odometry
class WheelFeeder:
    """Publishes wheel_states with fixed angles at 50 Hz while ``on`` is set."""

    def __init__(self, lis):
        self.pub = lis.node.create_publisher(WheelState, "wheel_states",
                                             qos_profile_sensor_data)
        self.on = threading.Event()
        self.on.set()
        self.run = True
        self.sent = 0
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        while self.run:
            if self.on.is_set():
                m = WheelState(angle=[0.1, -0.2, 0.3], velocity=[0.0, 0.0, 0.0])
                m.header.stamp = now_stamp()
                m.header.frame_id = "base_link"
                self.pub.publish(m)
                self.sent += 1
            time.sleep(0.02)

    def close(self):
        self.run = False
        self.thread.join(1.0)


def latest(lis, topic, after):
    recs = [m for t, m in lis.get(topic) if t > after]
    return recs[-1] if recs else None


def correction(x, y, yaw, cov3, frame="odom", age=0.0):
    m = PoseWithCovarianceStamped()
    m.header.stamp = now_stamp(-age)
    m.header.frame_id = frame
    m.pose.pose.position.x, m.pose.pose.position.y = x, y
    m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
    full = np.zeros((6, 6))
    full[np.ix_([0, 1, 5], [0, 1, 5])] = cov3
    full[2, 2] = full[3, 3] = full[4, 4] = 1.0
    m.pose.covariance = full.ravel().tolist()
    return m


def settle(lis, feeder, n=5):
    """Let ``n`` more wheel states through; return the time after they were handled."""
    feeder.on.set()
    sent = feeder.sent
    assert wait_for(lambda: feeder.sent >= sent + n, 5.0)
    time.sleep(0.1)
    return time.monotonic()


def pose_now(lis, after):
    assert wait_for(lambda: latest(lis, "polar_pose", after) is not None, 5.0)
    return latest(lis, "polar_pose", after)


@pytest.mark.parametrize("node_proc", [("odometry_node", 83, [],
                                        {"polar_pose": PolarPose, "odom": Odometry})],
                         indirect=True)
def test_odometry_set_pose_and_correction(node_proc):
    _proc, lis, _tmp = node_proc
    feeder = WheelFeeder(lis)
    try:
        assert wait_for(lambda: lis.get("polar_pose"), 15.0), "no polar_pose"
        # The wheels stand still (same angles every time): the pose stays where set.
        x0, y0, th0 = 0.3, 0.4, 0.5 + 2.0 * math.pi
        res = call(lis, SetPose, "/odometry_node/set_pose", SetPose.Request(x=x0, y=y0,
                                                                           theta=th0))
        assert res.success, res.message
        p = pose_now(lis, settle(lis, feeder) - 0.05)
        # r = hypot(0.3, 0.4) = 0.5; phi = atan2(0.4, 0.3) about the origin (0, 0).
        assert (p.x, p.y, p.theta) == pytest.approx((x0, y0, th0), abs=1e-12)
        assert p.r == pytest.approx(0.5, abs=1e-12)
        assert p.phi == pytest.approx(math.atan2(0.4, 0.3), abs=1e-12)
        assert p.header.frame_id == "odom"

        for bad in (dict(x=math.nan, y=0.0, theta=0.0), dict(x=0.0, y=math.inf, theta=0.0),
                    dict(x=0.0, y=0.0, theta=-math.inf)):
            res = call(lis, SetPose, "/odometry_node/set_pose", SetPose.Request(**bad))
            assert not res.success
            bad_name = next(k for k, v in bad.items() if not math.isfinite(v))
            assert res.message.startswith(f"{bad_name} must be finite"), res.message
        p = pose_now(lis, settle(lis, feeder) - 0.05)
        assert (p.x, p.y) == pytest.approx((x0, y0), abs=1e-12)

        # Fusion (odometry.py): Kalman update of [x, y, theta] with gain
        # K = P (P + R)^-1, heading innovation wrapped to (-pi, pi]. Freeze the
        # wheels so P is the one in the last odom message, send R = P: then
        # K = I/2 and the pose moves exactly half way to the measurement.
        feeder.on.clear()
        time.sleep(0.15)
        odom = latest(lis, "odom", 0.0)
        cov = np.array(odom.pose.covariance).reshape(6, 6)[np.ix_([0, 1, 5], [0, 1, 5])]
        assert np.all(np.linalg.eigvalsh(cov) > 0)  # P grew from 0 since set_pose
        pose = latest(lis, "polar_pose", 0.0)
        assert (pose.x, pose.y, pose.theta) == pytest.approx((x0, y0, th0), abs=1e-12)
        # Ignored: another frame, and a stale stamp (correction_timeout_s 0.5 s).
        pub = lis.node.create_publisher(PoseWithCovarianceStamped, "pose_correction", 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 15.0)
        pub.publish(correction(1.0, 1.0, 0.0, cov, frame="map"))
        pub.publish(correction(1.0, 1.0, 0.0, cov, age=2.0))
        p = pose_now(lis, settle(lis, feeder, 2) - 0.05)
        assert (p.x, p.y, p.theta) == pytest.approx((x0, y0, th0), abs=1e-12)

        feeder.on.clear()
        time.sleep(0.15)
        odom = latest(lis, "odom", 0.0)
        cov = np.array(odom.pose.covariance).reshape(6, 6)[np.ix_([0, 1, 5], [0, 1, 5])]
        # Measured heading 0.7 on the (-pi, pi] branch; the node's theta is
        # 0.5 + 2 pi: the wrapped innovation is +0.2, so theta → 0.6 + 2 pi
        # (a naive difference would give about -2.64 rad instead).
        pub.publish(correction(0.5, 0.2, 0.7, cov))
        time.sleep(0.2)
        p = pose_now(lis, settle(lis, feeder, 1) - 0.05)
        exp_x, exp_y, exp_th = (x0 + 0.5) / 2, (y0 + 0.2) / 2, th0 + 0.1
        assert (p.x, p.y, p.theta) == pytest.approx((exp_x, exp_y, exp_th), abs=1e-7)
        assert p.r == pytest.approx(math.hypot(exp_x, exp_y), abs=1e-7)
        assert p.phi == pytest.approx(math.atan2(exp_y, exp_x), abs=1e-7)
        # And the covariance shrank (P - K P = P / 2, plus one standstill step).
        odom = latest(lis, "odom", 0.0)
        cov_after = np.array(odom.pose.covariance).reshape(6, 6)[0, 0]
        assert cov_after < 0.75 * cov[0, 0]
    finally:
        feeder.close()
