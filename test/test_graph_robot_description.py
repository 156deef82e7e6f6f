"""One change to the robot description reaches the controller, the odometry and the sim plant.

bringup --sim runs with ``--params platform.yaml sim.yaml override.yaml``,
the override changing only ``robot.wheel_distance_l`` (0.23 -> 0.25 m) in
its own ``/**:`` section. Each node is asked for its parameters over its
parameter service, and the plant and the odometry are judged by what they
publish while the robot turns from theta = 0 to the reference's pi/2:

- plant: the three rim speeds sum to ``3 L theta'`` (translation adds
  nothing to the sum of three wheels 120 deg apart), so the plant's L is
  ``R sum(dphi_i) / (3 dtheta)`` from the wheel angles and the sim's true
  heading. With L = 0.23 this would read 0.23.
- odometry: it integrates theta with its own L, so its heading matches the
  true one only if both use 0.25; an L of 0.23 would be off by
  ``dtheta (0.25/0.23 - 1)``, 0.12 rad at dtheta = 1.4 rad.
"""

import math
import os
import signal

import numpy as np
import pytest
from nav_msgs.msg import Odometry

from omni_polar_msgs.msg import PolarPose, WheelState
from rosproc import (
    REPO,
    Listener,
    alive,
    children_of,
    executable,
    get_params,
    start,
    stop,
    wait_for,
)

pytestmark = pytest.mark.graph

DOMAIN = 71
L_OVERRIDE = 0.25
R = 0.0508  # config/platform.yaml, unchanged by the override


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def yaw(msg):
    q = msg.pose.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)  # a rotation about z only (planar sim)


def test_override_of_l_reaches_controller_odometry_and_plant(tmp_path):
    override = tmp_path / "override.yaml"
    override.write_text(f"/**:\n  ros__parameters:\n    robot.wheel_distance_l: {L_OVERRIDE}\n")
    cfg = REPO / "config"
    log = tmp_path / "bringup.log"
    listener = Listener(DOMAIN, {"wheel_states": WheelState, "sim/true_pose": Odometry,
                                 "polar_pose": PolarPose})
    proc = start([executable("bringup"), "--sim", "--status-period", "0", "--params",
                  cfg / "platform.yaml", cfg / "sim.yaml", override], DOMAIN, log_path=log)
    kids = {}
    try:
        def turned():
            kids.update(children_of(proc.pid))
            poses = listener.get("sim/true_pose")
            # Turned to the reference's pi/2, and 1.5 s of the best-effort topics heard
            # (their match can wait for the next discovery announcement, ~3 s).
            return poses and yaw(poses[-1][1]) > 1.4 and len(poses) > 150 \
                and len(listener.get("wheel_states")) > 150

        assert wait_for(turned, 30.0, interval=0.1), log.read_text()
        # Every node took the override; nothing else of the description moved.
        for node in ("controller_node", "odometry_node", "trajectory_node", "hardware_node"):
            got = get_params(listener, node, ["robot.wheel_distance_l", "robot.wheel_radius_r"])
            assert got == {"robot.wheel_distance_l": L_OVERRIDE, "robot.wheel_radius_r": R}, \
                (node, got)
        # The plant's own L follows the description (-1: not set apart from it).
        assert get_params(listener, "hardware_node", ["sim.wheel_base"]) == {
            "sim.wheel_base": -1.0}
        records = listener.get_all()
    finally:
        listener.close()
        code = stop(proc)
        left = [pid for pid in kids if alive(pid)]
        for pid in left:  # a failed bringup must not leave its nodes on this domain
            os.kill(pid, signal.SIGKILL)
        assert code == 0 and not left, (code, left, log.read_text())

    wheels = {stamp(m): m for _, m in records["wheel_states"]}
    truth = {stamp(m): m for _, m in records["sim/true_pose"]}
    odom = {stamp(m): m for _, m in records["polar_pose"]}
    both = sorted(set(wheels) & set(truth) & set(odom))
    assert len(both) > 100, (len(wheels), len(truth), len(odom))
    first, last = both[0], both[-1]
    true_theta = np.unwrap([yaw(truth[t]) for t in both])
    d_theta = true_theta[-1] - true_theta[0]
    # The window heard on all three topics: a listener whose polar_pose match came late
    # had 0.66 rad of the turn in one CI run, 0.46 rad in another. From 0.3 rad an L of
    # 0.23 still shows 0.3 x 0.08 = 0.024 rad in the odometry's heading, over twice the
    # bound below, and 3 counts in the 3 L 0.3 / R ~ 4.5 rad of wheel angle are 2e-4
    # relative, a tenth of the plant_l tolerance.
    assert d_theta > 0.3, d_theta
    d_phi = np.subtract(wheels[last].angle, wheels[first].angle).sum()
    plant_l = R * d_phi / (3.0 * d_theta)
    # Quantization: 3 counts of 2 pi / 24000 in 20+ rad of wheel angle: < 1e-4 relative;
    # the last sample is after the turn (at rest). Measured 0.24999 (0.22995 with a plant
    # L of 0.23 set apart by sim.wheel_base).
    assert plant_l == pytest.approx(L_OVERRIDE, rel=2e-3), plant_l
    odom_theta = [odom[t].theta for t in both]
    err = np.max(np.abs(np.subtract(odom_theta, true_theta) - (odom_theta[0] - true_theta[0])))
    # 0.25 vs 0.23 would give > 0.08 rad here. Measured 2.4 mrad: mid-turn (1 rad/s) the
    # true pose and the counts of one cycle are not of the same instant.
    assert err < 0.01, err
