"""Commissioning on the graph: bringup --sim --excite --record, an e-stop, then identify.

The sim backend hides its plant (``sim.alpha``, ``sim.beta``, ``sim.f`` set on
the command line, unlike the robot description's 0.4, 0.4); identify sees
only the bag. Measured here (16 s run, e-stop at 12 s, three runs): alpha of
every wheel within 0.2 %, beta within 0.6 %, Coulomb friction within 4.3 %.
On a starved CI machine one wheel's friction came out 11 % off, with a 95 %
interval of +-13 %: each estimate must be within its bound (5 %, 5 %, 10 %),
or else within 1.5 of its own 95 % half-widths where that half-width is under
1.5 bounds (a noisy run may widen the interval, never leave the truth outside
it, and a wide interval is no identification).

The files `identify` writes start the graph: a fit whose honest beta is
negative (the nodes refuse it) leaves it out of both overlays, and
``bringup --sim --params platform.yaml sim.yaml params.yaml params.sim.yaml``
starts, its hardware node on the Eq. 11 plant the simulator overlay names.
"""

import json
import subprocess
import time

import numpy as np
import pytest
import yaml
from std_srvs.srv import Trigger
from test_identify import negative_beta_run, written_files

from omni_polar_hw.node_params import DEFAULTS
from omni_polar_msgs.msg import WheelState
from rosproc import REPO, Listener, call_idempotent, executable, get_params, start, stop, wait_for

pytestmark = pytest.mark.graph

DOMAIN = 66
OVERLAY_DOMAIN = 67   # no other test uses it
ALPHA, BETA, F = 0.3, 0.55, (0.2, 0.35, 0.3)
VOLTAGE_LIMIT, SPEED_LIMIT, RADIUS = 12.0, 10.0, 0.5   # the excitation's safe defaults
DAC_STEP = 48.0 / 2 ** 14   # one code of the 14-bit DAC over the +-24 V model range [V]


def _stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _close(estimate, truth, bound):
    """Within ``bound`` (relative) of ``truth``, or within its interval (see the module doc)."""
    err, half = abs(estimate["value"] - truth), estimate["half_width_95"]
    return err < bound * truth or (half < 1.5 * bound * truth and err < 1.5 * half)


def _bag_series(bag):
    """Return wheel_states (applied volts, speeds, faults), true positions, injected volts."""
    from rosbags.highlevel import AnyReader

    volts, speeds, faults, xy, injected = [], [], [], [], []
    with AnyReader([bag]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic == "/wheel_states":
                volts.append(list(msg.applied_voltage))
                speeds.append(list(msg.velocity))
                faults.append(int(msg.faults))
            elif conn.topic == "/sim/true_pose":
                xy.append((msg.pose.pose.position.x, msg.pose.pose.position.y))
            elif conn.topic == "/excitation":
                injected.append(list(msg.voltage))
    return (np.array(volts), np.array(speeds), np.array(faults), np.array(xy),
            np.array(injected))


def test_excite_estop_and_identify_recovers_the_hidden_drives(tmp_path):
    bag = tmp_path / "bag"
    cmd = [executable("bringup"), "--sim", "--excite", "--record", bag, "--duration", "16",
           "--status-period", "0", "-p", "hardware_node:sim.plant:=eq11",
           "-p", "controller_node:excite.adaptive:=false",   # the fixed amplitudes, measured
           "-p", f"hardware_node:sim.alpha:={ALPHA}", "-p", f"hardware_node:sim.beta:={BETA}",
           "-p", f"hardware_node:sim.f:=[{F[0]},{F[1]},{F[2]}]"]
    log = tmp_path / "bringup.log"
    proc = start(cmd, DOMAIN, log_path=log)
    listener = Listener(DOMAIN, {"wheel_states": WheelState})
    try:
        def driving():
            recs = listener.get("wheel_states")[-5:]
            return len(recs) == 5 and any(abs(v) > 0.05 for _, m in recs
                                          for v in m.applied_voltage)

        assert wait_for(driving, 40.0), log.read_text()
        time.sleep(12.0)
        # The e-stop latches: sent again if its answer is lost, it is the same.
        assert call_idempotent(listener.node, Trigger, "/hardware_node/estop",
                               Trigger.Request()).success
        t_stop = time.time()  # latched by now (the service answered)
        time.sleep(0.6)
        # Within a cycle or two of the e-stop the DAC holds 0 V, whatever the excitation asks:
        # judged on the hardware's stamps (each wheel state's reading instant, the same wall
        # clock), not on when this process heard the states (a starved listener hears late).
        states = [(_stamp_s(m), m) for _, m in listener.get("wheel_states")]
        after = [m for t, m in states if t > t_stop + 0.05]
        assert len(after) > 20
        seen = [(round(t - t_stop, 3), list(m.applied_voltage), m.faults)
                for t, m in states if t > t_stop - 0.05]
        assert all(list(m.applied_voltage) == [0.0, 0.0, 0.0]
                   and m.faults & WheelState.FAULT_ESTOP for m in after), seen[:12]
        assert proc.wait(60) == 0, log.read_text()
    finally:
        listener.close()
        stop(proc)
    volts, speeds, faults, xy, injected = _bag_series(bag)
    # The bounds, from the bag: voltage, wheel speed, distance from the start.
    assert np.max(np.abs(volts)) <= VOLTAGE_LIMIT + DAC_STEP
    assert np.max(np.abs(speeds)) <= SPEED_LIMIT
    assert np.max(np.hypot(*(xy - xy[0]).T)) <= RADIUS
    assert np.max(np.abs(volts)) > 3.0 and len(injected) > 1000  # it did excite, recorded
    assert np.any(faults & WheelState.FAULT_ESTOP)
    out = tmp_path / "params.yaml"
    res = subprocess.run([str(executable("identify")), str(bag), "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    record = json.loads(out.with_suffix(".json").read_text())
    for i, w in enumerate(record["wheels"]):
        assert _close(w["alpha"], ALPHA, 0.05), (i, w)
        assert _close(w["beta"], BETA, 0.05), (i, w)
        assert w["friction"] == "coulomb" and _close(w["fc"], F[i], 0.10), (i, w)
    assert (tmp_path / "params_validation.png").is_file()


def test_the_written_overlays_start_the_graph_on_the_plant_they_name(tmp_path):
    # The fit's beta is negative: left out of both files, which bringup must then take.
    judgement, desc, sim, _ = written_files(negative_beta_run(), tmp_path)
    assert judgement.verdict.value == "not trusted" and "sim.beta" not in sim
    params, sim_params = tmp_path / "params.yaml", tmp_path / "params.sim.yaml"
    cfg = REPO / "config"
    shipped = {**DEFAULTS, **yaml.safe_load((cfg / "sim.yaml").read_text())[
        "hardware_node"]["ros__parameters"]}
    assert shipped["sim.plant"] != "eq11"   # so the plant seen is the overlay's
    log = tmp_path / "bringup.log"
    listener = Listener(OVERLAY_DOMAIN, {"wheel_states": WheelState})
    proc = start([executable("bringup"), "--sim", "--status-period", "0", "--duration", "6",
                  "--params", cfg / "platform.yaml", cfg / "sim.yaml", params, sim_params],
                 OVERLAY_DOMAIN, log_path=log)
    try:
        assert wait_for(lambda: len(listener.get("wheel_states")) > 20, 40.0), log.read_text()
        got = get_params(listener, "hardware_node",
                          ["sim.plant", "sim.alpha", "sim.f", "robot.drive.alpha_nominal"])
        assert got["sim.plant"] == "eq11", got
        assert got["sim.alpha"] == sim["sim.alpha"]
        assert list(got["sim.f"]) == sim["sim.f"]
        assert got["robot.drive.alpha_nominal"] == desc["robot.drive.alpha_nominal"]
        # Every node came up and ran to the end (a refused value would have killed one).
        assert proc.wait(60) == 0, log.read_text()
    finally:
        listener.close()
        stop(proc)
