"""The adaptive excitation on the graph: bringup --sim --excite on a high-friction robot.

The sim backend's rigid-body plant is given Coulomb friction x4
(``hardware_node:robot.friction.coulomb_nm``: about 4.8 V of break-away per
wheel); the controller is not told. From the bag alone: the latched
``excitation/plan`` was recorded, its break-away voltages lie at or above the
true one within the staircase's resolution, every wheel reached the target
band both ways, and the bounds held (voltage, wheel speed, distance). Quick
settings (1 V steps, 1.5 s probes) keep the run under 30 s.
"""

import json

import numpy as np
import pytest

from omni_polar_control.plants.platform import PlatformParams
from rosproc import executable, start, stop

pytestmark = pytest.mark.graph

DOMAIN = 68   # no other test uses it
FACTOR, VOLTAGE_LIMIT, SPEED_LIMIT, RADIUS, STEP = 4.0, 24.0, 10.0, 0.5, 1.0
DAC_STEP = 48.0 / 2 ** 14   # one code of the 14-bit DAC over the +-24 V model range [V]


def _bag(bag):
    from rosbags.highlevel import AnyReader

    plans, volts, speeds, xy = [], [], [], []
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/excitation/plan":
                plans.append(json.loads(msg.data))
            elif conn.topic == "/wheel_states":
                volts.append(list(msg.applied_voltage))
                speeds.append(list(msg.velocity))
            elif conn.topic == "/sim/true_pose":
                xy.append((msg.pose.pose.position.x, msg.pose.pose.position.y))
    return plans, np.array(volts), np.array(speeds), np.array(xy)


def test_the_staircase_and_probes_run_on_the_graph_and_are_recorded(tmp_path):
    p = PlatformParams()
    coulomb = FACTOR * p.coulomb_friction
    truth = coulomb * p.armature_resistance / (p.gear_ratio * p.torque_constant)
    bag = tmp_path / "bag"
    excite = {"voltage_limit_v": VOLTAGE_LIMIT, "staircase_step_v": STEP,
              "probe_s": 1.5, "amplitude_probes": 3, "duration_s": 4.0, "ramp_s": 1.0}
    cmd = [executable("bringup"), "--sim", "--excite", "--record", bag, "--duration", "21",
           "--status-period", "0", "-p", f"hardware_node:robot.friction.coulomb_nm:={coulomb}"]
    for name, value in excite.items():
        cmd += ["-p", f"controller_node:excite.{name}:={value}"]
    log = tmp_path / "bringup.log"
    proc = start(cmd, DOMAIN, log_path=log)
    try:
        assert proc.wait(60) == 0, log.read_text()
    finally:
        stop(proc)
    plans, volts, speeds, xy = _bag(bag)
    assert plans, "no excitation/plan in the bag: " + log.read_text()[-2000:]
    plan = plans[-1]
    assert plan["phase"] == "done", plan
    got = np.array(plan["breakaway_v"], dtype=float)
    assert np.all(got >= truth) and np.all(got <= truth + 2 * STEP), (got, truth)
    assert all(o == "reached" for row in plan["outcome"] for o in row), plan
    # The bounds, from the bag.
    assert np.max(np.abs(volts)) <= VOLTAGE_LIMIT + DAC_STEP
    assert np.max(np.abs(volts)) > 7.0          # more than the fixed amplitude gives
    assert np.max(np.abs(speeds)) <= SPEED_LIMIT
    assert np.max(np.hypot(*(xy - xy[0]).T)) <= RADIUS
    # The end of the run is logged with what was found.
    assert "break-away forward/backward" in log.read_text()
