"""bag_report's true path from motion capture: alignment, marker offset, smoothing, dropouts."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from omni_polar_control.cli.report_truth import MOCAP, ODOMETRY, SIM, truth_lookup
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.fusion import se2

OFFSET = (0.5, -0.3, 0.3)  # odom in the capture's world
MARKER = (0.05, 0.02, 0.1)  # the marker set in base_link


def pose_msg(x, y, yaw):
    return SimpleNamespace(position=SimpleNamespace(x=x, y=y, z=0.3),
              orientation=SimpleNamespace(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def truth_at(t):
    """Return the robot at t: at rest for 1 s, then on a 0.2 m circle at 0.5 rad/s."""
    a = 0.5 * max(0.0, t - 1.0)
    return (0.2 * math.sin(a), 0.2 * (1.0 - math.cos(a)), a)


def bag(noise_m=0.0005, dropout=(), odom_bias=(0.0, 0.0, 0.0), odom_scale=1.0):
    """Return a bag's data: mocap at 120 Hz (noisy, the marker's), odom 100 Hz, sim truth."""
    rng = np.random.default_rng(1)
    mocap = []
    for k in range(int(6.0 * 120)):
        t = k / 120.0
        if any(a <= t < b for a, b in dropout):
            continue
        m = se2.compose(se2.compose(OFFSET, truth_at(t)), MARKER)
        nx, ny = rng.normal(0.0, noise_m, 2)
        mocap.append((t, SimpleNamespace(pose=pose_msg(m[0] + nx, m[1] + ny, m[2]))))
    odom, sim = [], []
    for k in range(600):
        t = k / 100.0
        p = truth_at(t)
        o = se2.compose(odom_bias, p) if t > 1.0 else p
        o = (odom_scale * o[0], odom_scale * o[1], o[2])
        odom.append((t, SimpleNamespace(pose=SimpleNamespace(pose=pose_msg(*o)))))
        sim.append((t, SimpleNamespace(pose=SimpleNamespace(pose=pose_msg(*p)))))
    return {"mocap/pose": mocap, "odom": odom, "sim/true_pose": sim}


def error(lookup, times):
    return [math.hypot(p[0] - q[0], p[1] - q[1])
            for p, q in ((lookup(t), truth_at(t)) for t in times) if p is not None]


def test_the_capture_moved_into_odom_is_the_truth_within_its_smoothed_noise():
    data = bag(odom_bias=(0.01, 0.0, 0.0))  # the odometry drifts after the start: no matter
    name, lookup, align = truth_lookup(data, "mocap", marker_offset=MARKER)
    assert name == MOCAP
    assert math.hypot(align[0] - OFFSET[0], align[1] - OFFSET[1]) < 0.0003
    assert abs(align[2] - OFFSET[2]) < 0.001
    times = np.arange(1.5, 5.5, 0.01)
    e = error(lookup, times)
    assert len(e) == len(times)
    rms = math.sqrt(sum(x * x for x in e) / len(e))
    # 0.5 mm per axis is 0.71 mm of distance per capture; the centred fit over about 10
    # captures takes it to about a third, the alignment adds a little.
    assert rms < 0.0004, rms
    # Without the marker offset: the alignment at rest takes it in, and it shows as the
    # robot turns (2.25 rad here: up to 2 sin(1.1) x 54 mm).
    _, lookup_raw, _ = truth_lookup(data, "mocap")
    assert max(error(lookup_raw, times)) > 0.05


def test_a_dropout_leaves_no_truth_and_auto_prefers_the_sim():
    data = bag(dropout=((3.0, 3.5),))
    _, lookup, _ = truth_lookup(data, "mocap", marker_offset=MARKER)
    assert lookup(3.2) is None and lookup(2.9) is not None and lookup(3.6) is not None
    assert lookup(10.0) is None  # past the last capture
    name, lookup, align = truth_lookup(data, "auto")
    assert name == SIM and align is None and lookup(2.0) == pytest.approx(truth_at(2.0))
    del data["sim/true_pose"]
    assert truth_lookup(data, "auto", marker_offset=MARKER)[0] == MOCAP
    with pytest.raises(ParameterError, match="sim/true_pose"):
        truth_lookup(data, "sim")
    data["mocap/pose"] = []
    assert truth_lookup(data, "auto")[0] == ODOMETRY
    with pytest.raises(ParameterError, match="mocap"):
        truth_lookup(data, "mocap")


def test_no_rest_at_the_start_means_no_alignment_unless_given():
    data = bag(odom_scale=1.5)  # moving, with an odometry far off: no readings agree
    data["mocap/pose"] = [(t, m) for t, m in data["mocap/pose"] if t > 1.2]
    with pytest.raises(ParameterError, match="alignment"):
        truth_lookup(data, "mocap", marker_offset=MARKER)
    _, lookup, align = truth_lookup(data, "mocap", marker_offset=MARKER, world_from_odom=OFFSET)
    assert align == OFFSET and max(error(lookup, np.arange(2.0, 5.0, 0.05))) < 0.001
    data = bag()
    data["mocap/pose"] = [(t, m) for t, m in data["mocap/pose"] if t > 1.2]
    # Moving but with an odometry that agrees, the readings agree too: aligned anyway.
    assert truth_lookup(data, "mocap", marker_offset=MARKER)[2] == pytest.approx(OFFSET, abs=1e-3)
