"""The fused pose in a driving graph: continuity, a dropout, and bag_report's mocap truth.

One recorded run (a module fixture, ``bringup --sim --record``, 20 s after
``running``): the mujoco plant with wheels 4 % larger than the description's
(so the odometry alone drifts by centimetres), the robot ellipse, the law on
the fused pose (``pose_source: fused``), the sim's motion capture at 120 Hz,
20 ms late, 0.5 mm noise, with a marker offset, in a world where ``odom``
sits at (0.5 m, -0.3 m, 0.3 rad), and one 2 s dropout 9 s after its first
capture. Everything is judged from the bag, on the product's stamps:

- ``odom`` is the wheel odometry, whatever the corrections do: each step
  within 1 mm of the increment the wheel angles of that sample give
  (`DeadReckoning` over the recorded ``wheel_states``);
- the fused pose never steps more than 1 mm beyond the odometry's
  increment, in the dropout and when the feed returns included;
- within 1 s of the feed's return, the fused pose's error against the truth
  is back within 1 mm of its level in the 2 s before the dropout (after
  having grown beyond it meanwhile: the dropout did something);
- bag_report with ``--truth mocap`` (sim/true_pose ignored: the capture,
  aligned and moved by the marker offset, is the true path) gives the true
  RMS of ``--truth sim`` within 0.3 mm.

A host so loaded that the hardware sampled at under 40 Hz (100 Hz set; the
wheel states' stamps say) skips the module: the drives hold and the captures
stall, and nothing of the fusion can be judged.
"""

import json
import math
import subprocess

import pytest

from omni_polar_control.core.fusion import se2
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.odometry import DeadReckoning
from omni_polar_control.nodes.conversions_fields import quaternion_to_yaw
from rosproc import executable, ros_env

pytestmark = pytest.mark.graph
DOMAIN = 143
OFFSET = (0.5, -0.3, 0.3)
MARKER = (0.05, 0.02, 0.1)
DROPOUT = (9.0, 2.0)  # [s] after the first capture, [s] long
RADIUS = Geometry().R


def planar(pose):
    return (pose.position.x, pose.position.y, quaternion_to_yaw(pose.orientation))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """Record the run; return ``(bag path, read_bag's data)``."""
    from omni_polar_control.cli.report import read_bag

    tmp = tmp_path_factory.mktemp("mocap_run")
    bag = tmp / "bag"
    params = ["hardware_node:sim.plant:=mujoco",
              f"hardware_node:sim.wheel_radius:={RADIUS * 1.04}",
              "hardware_node:sim.mocap.enabled:=true", "hardware_node:sim.mocap.rate_hz:=120.0",
              "hardware_node:sim.mocap.latency_s:=0.02", "hardware_node:sim.mocap.noise_m:=0.0005",
              f"hardware_node:sim.mocap.world_offset:={list(OFFSET)}",
              f"hardware_node:sim.mocap.marker_offset:={list(MARKER)}",
              f"hardware_node:sim.mocap.dropout_s:={list(DROPOUT)}",
              "odometry_node:fusion.enabled:=true",
              f"odometry_node:fusion.marker_offset:={list(MARKER)}",
              "controller_node:pose_source:=fused",
              # A loaded host (other graphs on the 2 cores) delivers commands 0.2 s late
              # and skips samples: at the defaults (0.2 s, 0.1 s) the drives then hold 0 V
              # and the robot stands, which this test is not about.
              "hardware_node:command_timeout_s:=1.0", "controller_node:input_timeout_s:=0.5"]
    cmd = [str(executable("bringup")), "--sim", "--record", str(bag), "--duration", "20",
           "--status-period", "0"]
    for p in params:
        cmd += ["-p", p]
    out = subprocess.run(cmd, env=ros_env(DOMAIN), capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, (out.stdout + out.stderr)[-4000:]
    data = read_bag(bag)
    stamps = [t for t, _ in data["wheel_states"]]
    rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    if rate < 40.0:  # the product's own record of the host: nothing here can be judged
        pytest.skip(f"host overloaded: the hardware sampled at {rate:.0f} Hz (100 Hz set)")
    first, last = (data["sim/true_pose"][i][1].pose.pose.position for i in (0, -1))
    path = max(math.hypot(m.pose.pose.position.x - first.x, m.pose.pose.position.y - first.y)
               for _, m in data["sim/true_pose"])
    assert path > 0.2, (path, last, (out.stdout + out.stderr)[-3000:])  # it drove
    return bag, data


def series(data, topic):
    return [(t, planar(m.pose.pose)) for t, m in data[topic]]


def test_odom_is_the_wheel_odometry_and_the_fused_pose_never_jumps(run):
    _, data = run
    odom = {round(t, 6): p for t, p in series(data, "odom")}
    dr, steps = DeadReckoning(), []
    prev = None
    for t, m in data["wheel_states"]:
        dr.update(list(m.angle), t)
        o = odom.get(round(t, 6))
        pose = tuple(dr.pose)
        if prev is not None and o is not None and prev[1] is not None:
            wheel_inc = se2.between(prev[0], pose)
            step = se2.between(prev[1], o)
            steps.append(math.hypot(step[0] - wheel_inc[0], step[1] - wheel_inc[1]))
        prev = (pose, o)
    assert len(steps) > 400, len(steps)
    assert max(steps) < 0.001, max(steps)
    beyond = fused_steps(data)
    assert len(beyond) > 400, len(beyond)
    assert max(b for _, b in beyond) < 0.001, max(b for _, b in beyond)


def fused_steps(data):
    """Return ``[(stamp, metres the fused pose moved beyond the odometry's increment)]``."""
    odom = {round(t, 6): p for t, p in series(data, "odom")}
    out, prev = [], None
    for t, f in series(data, "odometry/fused"):
        o = odom.get(round(t, 6))
        if o is None:
            prev = None
            continue
        if prev is not None:
            expect = se2.compose(prev[0], se2.between(prev[1], o))
            out.append((t, math.hypot(f[0] - expect[0], f[1] - expect[1])))
        prev = (f, o)
    return out


def test_a_dropout_is_bridged_smoothly_and_recovered_within_a_second(run):
    _, data = run
    stamps = [t for t, _ in data["mocap/pose"]]
    gaps = [(a, b) for a, b in zip(stamps, stamps[1:]) if b - a > 1.0]
    # 2 s, and a stalled loop's capture grid restarts up to 0.25 s late (MocapFeed.MAX_GAP_S)
    assert len(gaps) == 1 and 1.99 < gaps[0][1] - gaps[0][0] < 2.3, gaps
    lost, back = gaps[0]
    truth = {round(t, 6): se2.compose(OFFSET, p) for t, p in series(data, "sim/true_pose")}
    err = [(t, math.hypot(f[0] - truth[round(t, 6)][0], f[1] - truth[round(t, 6)][1]))
           for t, f in series(data, "odometry/fused") if round(t, 6) in truth]
    before = [e for t, e in err if lost - 2.0 <= t < lost]
    during = [e for t, e in err if lost <= t < back]
    after = [e for t, e in err if back + 1.0 <= t < back + 2.0]
    assert len(before) > 10 and len(during) > 20 and len(after) > 10, \
        (len(before), len(during), len(after))
    level = sum(before) / len(before)
    assert max(during) > level + 0.002, (level, max(during))  # the odometry alone drifted
    assert max(after) < level + 0.001, (level, max(after))
    near = [b for t, b in fused_steps(data) if lost <= t < back + 1.0]
    assert len(near) > 20 and max(near) < 0.001, max(near, default=None)


def test_bag_report_takes_the_capture_as_truth_without_sim_true_pose(run, tmp_path):
    from omni_polar_control.cli.report import main as bag_report

    bag, data = run
    stamps = [t for t, _ in data["mocap/pose"]]
    back = next(b for a, b in zip(stamps, stamps[1:]) if b - a > 1.0)
    rows_t0 = next(t for t, m in data["controller_state"] if m.status == 1)
    settle = back + 1.0 - rows_t0  # judged after the dropout (no capture: no truth in it)
    out = {}
    for truth in ("sim", "mocap"):
        assert bag_report([str(bag), "--out", str(tmp_path / truth), "--truth", truth,
                           "--settle-time", f"{settle:.3f}",
                           "--marker-offset", *(str(v) for v in MARKER)]) == 0
        out[truth] = json.loads((tmp_path / truth / "metrics.json").read_text())
    assert out["sim"]["truth_source"] == "sim/true_pose"
    assert out["mocap"]["truth_source"] == "mocap/pose"
    a, b = out["sim"]["rms_position_error_m"], out["mocap"]["rms_position_error_m"]
    assert abs(a - b) < 0.0003, (a, b)
    # The measured pose is the same either way (the odometry's, here 4 % off): the rows differ
    # only where a capture is missing at the ends.
    assert out["mocap"]["rms_position_error_measured_m"] == \
        pytest.approx(out["sim"]["rms_position_error_measured_m"], rel=0.02)
    assert out["mocap"]["rms_position_error_measured_m"] > 0.005
    assert (tmp_path / "mocap" / "mocap.png").stat().st_size > 10_000
