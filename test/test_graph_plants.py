"""hardware_node's sim backend runs the plant ``sim.plant`` names (rigid_body, mujoco).

The node (config/platform.yaml + config/sim.yaml, ``-p hardware_node:sim.plant:=...``)
gets 6 V on every wheel from this process: the robot spins on the spot. Its
``wheel_states`` say which voltage it applied over which cycle; the same
voltages replayed over the same intervals on an offline plant of that kind
must turn the wheels and the body as far. The paper's Eq. 11 plant, replayed
alike, is more than 10 % away (it has no body to drag along), so the test
tells the plants apart.
"""

import math
import os
import sys
import threading
import time

import pytest

from rosproc import REPO, Listener, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAIN = 77
VOLTS = 6.0
SPIN_S = 1.0  # judged over this long after the first cycle with the voltage on


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


@pytest.fixture(scope="module")
def listener():
    from nav_msgs.msg import Odometry

    from omni_polar_msgs.msg import WheelState

    lis = Listener(DOMAIN, {"wheel_states": WheelState, "sim/true_pose": Odometry})
    yield lis
    lis.close()


def _command(node, stop_event):
    from omni_polar_msgs.msg import WheelVoltages

    pub = node.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
    while not stop_event.is_set():
        msg = WheelVoltages(voltage=[VOLTS] * 3)
        msg.header.stamp = node.get_clock().now().to_msg()
        pub.publish(msg)
        time.sleep(0.02)


def _spin_run(listener, tmp_path, plant):
    """Run the node on ``plant`` under 6 V; return its wheel states and true poses."""
    cmd = [sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
           "--params-file", str(REPO / "config" / "platform.yaml"),
           "--params-file", str(REPO / "config" / "sim.yaml"),
           "-p", f"hardware_node:sim.plant:={plant}"]
    proc = start(cmd, DOMAIN, log_path=tmp_path / f"{plant}.log",
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    done = threading.Event()
    cmdr = threading.Thread(target=_command, args=(listener.node, done), daemon=True)
    try:
        t0 = time.time()

        def states():
            return [m for _, m in listener.get("wheel_states") if _stamp(m) > t0]

        assert wait_for(lambda: states(), 30.0), (tmp_path / f"{plant}.log").read_text()
        cmdr.start()

        def spun():
            on = [_stamp(m) for m in states() if any(m.applied_voltage)]
            return on and on[-1] - on[0] > SPIN_S + 0.1

        assert wait_for(spun, 15.0), (tmp_path / f"{plant}.log").read_text()
    finally:
        done.set()
        stop(proc)
    rows = sorted(states(), key=lambda m: m.cycle)
    poses = [m for _, m in listener.get("sim/true_pose") if _stamp(m) > t0]
    return rows, poses


def _replay(plant, rows, i0, i1):
    """Step an offline plant with the node's applied voltages; return (wheel angles, yaw)."""
    from omni_polar_control.plants.eq11 import Eq11Config, Friction
    from omni_polar_control.plants.factory import make_plant

    # sim.yaml's Eq. 11 truth: alpha = beta = 0.4, Coulomb f = 0.3 (used for the eq11 plant).
    sim = make_plant(plant, (0.01, 0.0, 0.0),
                     eq11=Eq11Config(f=(0.3,) * 3, friction=Friction.COULOMB))
    for k in range(i0, i1):
        sim.step(list(rows[k].applied_voltage), _stamp(rows[k + 1]) - _stamp(rows[k]))
    return list(sim.wheel_angles()), float(sim.pose()[2])


@pytest.mark.parametrize("plant", ["rigid_body", "mujoco"])
def test_sim_backend_runs_the_plant_it_is_given(listener, tmp_path, plant):
    rows, poses = _spin_run(listener, tmp_path, plant)
    i0 = next(i for i, m in enumerate(rows) if any(m.applied_voltage))
    t_end = _stamp(rows[i0]) + SPIN_S
    i1 = next(i for i, m in enumerate(rows) if _stamp(m) >= t_end)
    assert rows[i1].cycle - rows[i0].cycle == i1 - i0, "cycles missing from the record"
    # The spin is the wheels' common mode: their mean angle. (One by one the multibody
    # wheels differ by a few % with where each roller meets the floor.)
    turned = sum(rows[i1].angle[j] - rows[i0].angle[j] for j in range(3)) / 3.0
    angles, yaw = _replay(plant, rows, i0, i1)
    want = sum(angles) / 3.0
    # 1 s from rest at 6 V: 0.71 rad of wheel on rigid_body, 0.66 on mujoco (the rim drags
    # the 0.47 kg m^2 body round), where Eq. 11 gives 0.91. Measured, graph vs replay: 0.9 %
    # off on rigid_body, 0.2-2.4 % on mujoco (3 runs each; its contacts amplify timing).
    assert turned == pytest.approx(want, rel=0.05), (turned, angles)
    eq11 = sum(_replay("eq11", rows, i0, i1)[0]) / 3.0
    assert abs(eq11 - want) > 0.1 * want, (eq11, want)
    # The body turned with the wheels: sim/true_pose of that cycle against the replay.
    truth = min(poses, key=lambda m: abs(_stamp(m) - _stamp(rows[i1])))
    assert abs(_stamp(truth) - _stamp(rows[i1])) < 1e-6
    q = truth.pose.pose.orientation
    got_yaw = math.atan2(2.0 * q.w * q.z, 1.0 - 2.0 * q.z * q.z)
    assert got_yaw == pytest.approx(yaw, rel=0.05), (got_yaw, yaw)
