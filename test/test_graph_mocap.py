"""Motion capture in the graph: the sim's emulated capture, the odometry node's fusion.

The hardware node (sim backend) publishes ``mocap/pose`` at 120 Hz, 20 ms
late, with 0.5 mm noise, in a ``world`` where ``odom`` sits at (0.5 m, -0.3 m,
0.3 rad), and one capture displaced by 0.5 m; the plant's wheels are 4 % larger
than the description's, so the odometry alone drifts by a centimetre. The odometry node aligns from
the first samples at rest, then the robot drives (free-running commands from
the test) and stops. Judged on the stamps: the fused pose of each wheel state
against the plant's truth of the same cycle (``sim/true_pose``, in ``odom``,
moved into ``world``), the TF ``map -> odom`` (through the test double of
tf2_ros of test_graph_tf.py) against the offset, and the outlier refused and
counted on /diagnostics.
"""

import math
import os
import sys
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import TransformStamped
from nav_msgs.msg import Odometry
from test_graph_tf import FAKE_TF2
from test_hw_node import Commander

from omni_polar_control.core.fusion import se2
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.nodes.conversions_fields import quaternion_to_yaw
from omni_polar_msgs.msg import PolarPose
from rosproc import REPO, Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAIN = 61
OFFSET = (0.5, -0.3, 0.3)
RADIUS = Geometry().R  # the robot description's; the plant's wheels are 4 % larger


def stamp(m):
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def planar(pose):
    return (pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation))


def diagnostics(lis):
    """Return the odometry node's newest /diagnostics values, ``{key: text}``."""
    for _, arr in reversed(lis.get("/diagnostics")):
        for st in arr.status:
            if st.name.endswith("odometry"):
                return {kv.key: kv.value for kv in st.values}
    return {}


def moved_m(lis):
    """Return how far the plant's truth has gone from its first pose [m]."""
    poses = lis.get("sim/true_pose")
    if not poses:
        return 0.0
    a, b = poses[0][1].pose.pose.position, poses[-1][1].pose.pose.position
    return math.hypot(b.x - a.x, b.y - a.y)


def test_fused_pose_follows_the_truth_and_the_outlier_is_refused(tmp_path):
    fake = tmp_path / "fake" / "tf2_ros"
    fake.mkdir(parents=True)
    (fake / "__init__.py").write_text(FAKE_TF2)
    path = f"{fake.parent}:{REPO}:{os.environ.get('PYTHONPATH', '')}"
    lis = Listener(DOMAIN, {"odometry/fused": Odometry, "sim/true_pose": Odometry,
                            "odom": Odometry, "tf_test": TransformStamped,
                            "polar_pose": PolarPose, "fused/polar_pose": PolarPose,
                            "/diagnostics": DiagnosticArray})
    odo = start([executable("odometry_node"), "--ros-args", "-p", "fusion.enabled:=true",
                 "-p", "fusion.alignment_samples:=40"],
                DOMAIN, log_path=tmp_path / "odometry.log", PYTHONPATH=path)
    hw = start([sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
                "-p", "auto_activate:=true", "-p", "sync:=free_running",
                "-p", "sim.mocap.enabled:=true", "-p", "sim.mocap.latency_s:=0.02",
                "-p", "sim.mocap.noise_m:=0.0005", "-p", "sim.mocap.world_offset:=[0.5,-0.3,0.3]",
                "-p", "sim.mocap.outlier_at_s:=5.0", "-p", "sim.mocap.outlier_m:=0.5",
                "-p", f"sim.wheel_radius:={RADIUS * 1.04}"],
               DOMAIN, log_path=tmp_path / "hardware.log", PYTHONPATH=path)
    logs = lambda: "\n".join((tmp_path / f).read_text()[-2000:]  # noqa: E731
                             for f in ("odometry.log", "hardware.log"))
    try:
        assert wait_for(lambda: len(lis.get("odometry/fused")) > 20, 20.0), logs()
        cmd = Commander(lis.node, volts=(5.0, -5.0, 0.0))  # a straight run, then a stop
        moved = wait_for(lambda: moved_m(lis) > 0.2, 10.0)
        cmd.stop()
        assert moved, (moved_m(lis), logs())
        assert wait_for(lambda: diagnostics(lis).get("mocap_outliers") == "1", 12.0), \
            (diagnostics(lis), logs())
        time.sleep(0.5)
    finally:
        for p in (hw, odo):
            stop(p)
        lis.close()
    truth = {round(stamp(m), 6): planar(m.pose.pose) for _, m in lis.get("sim/true_pose")}
    odom = {round(stamp(m), 6): planar(m.pose.pose) for _, m in lis.get("odom")}
    fused = [(round(stamp(m), 6), planar(m.pose.pose)) for _, m in lis.get("odometry/fused")]
    assert all(m.header.frame_id == "map" for _, m in lis.get("odometry/fused"))
    pairs = [(truth[t], f, odom.get(t)) for t, f in fused if t in truth]
    assert len(pairs) > 200, len(pairs)
    worst = max(math.hypot(*(a - b for a, b in zip(f[:2], se2.compose(OFFSET, tr)[:2])))
                for tr, f, _ in pairs)
    worst_yaw = max(abs(se2.wrap(f[2] - se2.compose(OFFSET, tr)[2])) for tr, f, _ in pairs)
    travelled = max(math.hypot(tr[0] - pairs[0][0][0], tr[1] - pairs[0][0][1])
                    for tr, _, _ in pairs)
    assert travelled > 0.1, travelled  # it drove: the fusion followed a moving robot
    drift = max(math.hypot(o[0] - tr[0], o[1] - tr[1]) for tr, _, o in pairs if o)
    assert drift > 0.005, drift  # the odometry alone is off by more than the bound below
    assert worst < 0.003 and worst_yaw < 0.005, (worst, worst_yaw)
    # map -> odom on /tf: first the offset the capture was given, found by the alignment,
    # then the corrections, in steps of at most fusion.max_step_m (0.5 mm) per sample.
    tfs = [m for _, m in lis.get("tf_test") if m.child_frame_id == "odom"]
    assert tfs and all(m.header.frame_id == "map" for m in tfs)
    path = [(m.transform.translation.x, m.transform.translation.y,
             quaternion_to_yaw(m.transform.rotation)) for m in tfs]
    assert math.hypot(path[0][0] - OFFSET[0], path[0][1] - OFFSET[1]) < 0.003, path[0]
    assert abs(se2.wrap(path[0][2] - OFFSET[2])) < 0.005, path[0]
    assert math.hypot(path[-1][0] - OFFSET[0], path[-1][1] - OFFSET[1]) > 0.004  # corrected
    steps = [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(path, path[1:])]
    assert max(steps) < 0.0005 * 1.5 + 0.0005, max(steps)  # the slew, plus the odometry's turn
    # odom -> base_link is the odometry's own, continuous: the fusion never moves it.
    assert all(m.header.frame_id == "odom" for m in (m for _, m in lis.get("tf_test"))
               if m.child_frame_id == "base_link")
    # fused/polar_pose (the controller's with pose_source fused): each raw pose's stamp,
    # cycle and wheel state, with the fused pose in odom's coordinates, near the truth.
    raw = {m.cycle: m for _, m in lis.get("polar_pose")}
    fused_polar = [m for _, m in lis.get("fused/polar_pose") if m.cycle in raw]
    assert len(fused_polar) > 200, len(fused_polar)
    off = []
    for m in fused_polar:
        r = raw[m.cycle]
        assert m.header.stamp == r.header.stamp and m.has_wheel_state
        assert list(m.wheel_velocity) == list(r.wheel_velocity) and m.r_dot == r.r_dot
        tr = truth.get(round(stamp(m), 6))
        if tr is not None:  # the pole is odom's origin (polar_origin's default)
            x, y = m.r * math.cos(m.phi), m.r * math.sin(m.phi)
            off.append((math.hypot(x - tr[0], y - tr[1]), abs(se2.wrap(m.theta - tr[2]))))
    assert len(off) > 200 and max(e for e, _ in off) < 0.003 and max(h for _, h in off) < 0.005
    d = diagnostics(lis)
    assert d["mocap_aligned"] == "True" and int(d["mocap_accepted"]) > 500, d


def test_the_fusion_rows_build_the_source_and_a_given_alignment_needs_no_samples():
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_control.core.fusion.mocap import SampleVerdict
    from omni_polar_control.nodes.fusion import FUSION, make_fusion

    values = {p.name: p.default for p in FUSION}
    assert all(p.name.startswith("fusion.") and p.unit for p in FUSION)
    source = make_fusion({**values, "fusion.alignment_given": True,
                          "fusion.world_from_odom": list(OFFSET),
                          "fusion.marker_offset": [0.1, 0.0, 0.0]})
    source.fusion.add_odometry(1.0, (0.2, 0.0, 0.0))
    assert source.fusion.aligned
    source.fusion.add_odometry(1.01, (0.2, 0.0, 0.0))
    marker = se2.compose(se2.compose(OFFSET, (0.2, 0.0, 0.0)), (0.1, 0.0, 0.0))
    q = (0.0, 0.0, math.sin(marker[2] / 2), math.cos(marker[2] / 2))
    assert source.add(1.005, "world", (marker[0], marker[1], 0.3), q) is SampleVerdict.ACCEPTED
    assert source.add(1.006, "map", (marker[0], marker[1], 0.3), q) is \
        SampleVerdict.WRONG_FRAME
    with pytest.raises(ParameterError, match="alignment_samples"):
        make_fusion({**values, "fusion.alignment_samples": 0})
    # fusion.latency_compensation reaches the filter (test_fusion: what it is worth).
    assert source.fusion.config.compensate_latency is True
    off = make_fusion({**values, "fusion.latency_compensation": False})
    assert off.fusion.config.compensate_latency is False
