"""The physical plants in the offline simulator: the sim CLI, true vs measured error, drift.

Where a true pose exists (simulator, ``sim/true_pose`` in a bag) the metrics
give the error of the true pose, of the measured (dead-reckoned) one, and the
odometry's drift between the two.
"""

import json
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from omni_polar_control.cli.report import run_from_bag
from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.sim.analysis import SimResult
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.sim_cli import main
from omni_polar_control.sim.simulate import SimOptions, simulate

# The core check on another Python has no MuJoCo (requirements/core.txt); make test runs it.
CORE_ONLY = os.environ.get("OMNI_POLAR_CORE_ONLY") == "1"


@pytest.mark.parametrize("plant", ["rigid_body", pytest.param("mujoco", marks=pytest.mark.skipif(
    CORE_ONLY, reason="no MuJoCo in the core check; run by make test"))])
def test_sim_cli_runs_the_physical_plants_and_reports_drift(tmp_path, capsys, plant):
    out = tmp_path / plant
    # Exact wheel angles (no --real-encoders): the odometry's gap to the truth is slip only.
    assert main(["--scenario", "ellipse-robot", "--plant", plant, "--duration", "2", "--delay",
                 "--out", str(out), "--no-figures"]) == 0
    printed = capsys.readouterr().out
    assert f"{plant} plant" in printed and "odometry_drift_final_m" in printed
    m = json.loads((out / "metrics.json").read_text())
    assert m["diverged"] is False and m["n_steps"] == 200
    drift = m["odometry_drift_final_m"]
    if plant == "rigid_body":
        # mu = 0.6 holds 0.6 x 39 N per wheel; the drives push 7.6 N at stall: no slip. What
        # is left is dead reckoning's constant twist per period vs the plant's integration
        # (measured 1.5e-8 m).
        assert drift < 1e-6
    else:
        # The rollers' contacts walk and creep: measured 0.54 mm after 2 s.
        assert drift > 1e-4


def _rigid_body_run(mu):
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=20.0, settle_time_s=5.0,
                                                 plant_kind=PlantKind.RIGID_BODY)
    opts = SimOptions(real_encoders=True, delay_steps=1,
                      platform=PlatformParams(friction_coefficient=mu))
    return simulate(sc, ControllerKind.ADAPTIVE, ControllerConfig.preset(Preset.PRACTICAL),
                    opts).metrics


def test_rigid_body_without_slip_true_and_measured_error_agree():
    m = _rigid_body_run(math.inf)
    # Only the encoders' quantization (0.26 mrad a count, 13 um of rim) separates the two
    # poses: measured 0.21174 vs 0.21157 mm, drift 4.4 um at the end.
    gap = abs(m["rms_position_error_m"] - m["rms_position_error_measured_m"])
    assert gap < 1e-4 and m["odometry_drift_final_m"] < 1e-4
    # On ice (mu = 0.02: 0.8 N of traction per wheel) the wheels spin: the controller still
    # sees 0.16 mm, the true pose is 32 mm off (measured), the odometry 31 mm adrift.
    slip = _rigid_body_run(0.02)
    assert slip["rms_position_error_m"] - slip["rms_position_error_measured_m"] > 1e-3
    assert slip["odometry_drift_final_m"] > 1e-3


def test_metrics_give_the_drift_between_measured_and_true_pose():
    # True pose parked at r = 1 m, phi = 0 (the reference); the measured one turns away
    # to phi_k = 0.002 k / (n - 1) on the same circle: the gap is the chord 2 sin(phi_k / 2).
    n = 101
    t = np.arange(n) * 0.01
    z = np.tile([1.0, 0.0, 0.0], (n, 1))
    z_meas = z.copy()
    z_meas[:, 1] = 0.002 * np.arange(n) / (n - 1)
    z_meas[:, 2] = 0.01 * np.arange(n) / (n - 1)
    run = SimResult.from_arrays(t, z, z.copy(), np.zeros((n, 3)), z_meas=z_meas,
                                rate_hz=100.0, settle_time_s=0.0)
    chord = 2.0 * np.sin(z_meas[:, 1] / 2.0)
    m = run.metrics
    assert m["rms_position_error_m"] == pytest.approx(0.0, abs=1e-15)
    assert m["rms_position_error_measured_m"] == pytest.approx(np.sqrt(np.mean(chord ** 2)))
    assert m["odometry_drift_final_m"] == pytest.approx(2.0 * math.sin(0.001), rel=1e-9)
    assert m["odometry_drift_rms_m"] == pytest.approx(np.sqrt(np.mean(chord ** 2)), rel=1e-9)
    assert m["odometry_heading_drift_final_rad"] == pytest.approx(0.01, rel=1e-12)


def _bag_data(n=100, true_y=0.003):
    """Fake `read_bag` output: the odometry on the reference, sim/true_pose ``true_y`` aside."""
    def vec():
        return [0.0, 0.0, 0.0]

    data = {k: [] for k in ("controller_state", "polar_pose", "reference", "wheel_states",
                            "sim/true_pose")}
    for k in range(n):
        t = 100.0 + 0.01 * k
        data["reference"].append((t, SimpleNamespace(
            z_d=[1.0, 0.0, 0.0], z_d_dot=vec(), z_d_ddot=vec(), path_parameter=math.nan,
            name="fake", kind=0)))
        data["polar_pose"].append((t, SimpleNamespace(r=1.0, phi=0.0, theta=0.0)))
        data["wheel_states"].append((t, SimpleNamespace(applied_voltage=vec(), velocity=vec())))
        pose = SimpleNamespace(position=SimpleNamespace(x=1.0, y=true_y),
                               orientation=SimpleNamespace(x=0.0, y=0.0, z=0.0, w=1.0))
        data["sim/true_pose"].append((t, SimpleNamespace(pose=SimpleNamespace(pose=pose))))
        data["controller_state"].append((t, SimpleNamespace(
            status=1, voltage=vec(), omega_star=vec(), eta=vec(), pose_error=vec(), flags=0,
            speed_scale=1.0, estimate_names=[], estimate_values=[], controller="adaptive",
            preset="practical")))
    return data


def test_bag_report_scores_the_true_pose_and_the_odometry_apart():
    # The odometry sits on the reference, the sim's truth 3 mm to the side: the true error
    # and the drift are 3 mm, the measured error 0.
    run = run_from_bag("fake", settle_time_s=0.0, data=_bag_data())
    m = run.metrics
    assert m["rms_position_error_m"] == pytest.approx(0.003, rel=1e-9)
    assert m["rms_position_error_measured_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["odometry_drift_final_m"] == pytest.approx(0.003, rel=1e-9)
    # Without sim/true_pose the odometry is the only pose: no drift to see.
    data = _bag_data()
    data["sim/true_pose"] = []
    m = run_from_bag("fake", settle_time_s=0.0, data=data).metrics
    assert m["rms_position_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert m["odometry_drift_final_m"] == 0.0
