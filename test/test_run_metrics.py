"""One experiment run's goal and metrics (RunTrajectory's), without ROS.

The errors are bag_report's measured-pose ones: on the same messages
`omni_polar_control.cli.report.run_from_bag` gives the same RMS and maximum.
"""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from omni_polar_control.cli import report
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.run_metrics import (
    REFERENCES_KEPT,
    RunGoal,
    RunMetrics,
    position_error,
)

SCENARIOS = ("ellipse-robot", "limacon-robot")


def test_position_error_is_the_distance_between_the_two_points():
    # Same radius, a quarter turn apart: sqrt(2) r.
    assert position_error((1.0, 0.0, 0.0), (1.0, math.pi / 2, 0.0)) == pytest.approx(
        math.sqrt(2.0))
    # Radial only: the radius gap; heading does not count.
    assert position_error((0.31, 1.0, 0.2), (0.3, 1.0, 0.7)) == pytest.approx(0.01)
    assert position_error((0.3, 1.0, 0.2), (0.3, 1.0, 3.0)) == 0.0


def _still(r, phi=0.0):
    """Return a reference sample standing at (r, phi): no rates."""
    return (r, phi, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)


def test_the_reference_is_the_latest_published_carried_to_the_pose():
    m = RunMetrics(0.0)
    assert m.reference_at(5.0, 5.0) is None
    m.add_reference(1.0, (0.2, 0.0, 0.0), (0.01, 0.1, 0.0), (0.0, 0.0, 1.0))
    m.add_reference(1.01, (0.3, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    assert m.reference_at(0.999, 0.999) is None  # nothing published that early
    # A state stamped between the two takes the first, carried to its pose's stamp.
    assert m.reference_at(1.005, 0.998) == pytest.approx(
        (0.2 - 0.002 * 0.01, -0.002 * 0.1, 0.5 * 0.002**2))
    assert m.reference_at(1.01, 1.01) == (0.3, 0.0, 0.0)  # at its stamp: that one
    m.add_state(1.0, True, (0.999, (0.25, 0.0, 0.0)))
    assert m.last_error == pytest.approx(0.05 + 0.001 * 0.01)
    # Only the newest samples are kept; a state older than all of them counts none.
    for k in range(2 * REFERENCES_KEPT):
        m.add_reference(2.0 + k, *_still(0.3))
    assert m.reference_at(1.5, 1.5) is None and m.reference_at(1e9, 1e9) == (0.3, 0.0, 0.0)


def test_the_window_starts_settle_time_after_the_first_running_state():
    m = RunMetrics(1.0)
    m.add_reference(0.0, *_still(0.2))
    # Held and idle states, and a running one without a pose, start nothing.
    m.add_state(0.0, False, (0.0, (0.7, 0.0, 0.0)), (0.0, 0.0, 0.0))
    m.add_state(0.5, True, None, (1.0, -2.0, 0.5))
    m.add_state(1.0, True, (1.0, (0.25, 0.0, 0.0)), (0.0, 0.0, 0.0))  # t0
    m.add_state(1.5, True, (1.5, (0.24, 0.0, 0.0)), (0.0, 0.0, 0.0))
    s = m.summary()
    assert s.samples == 0 and math.isnan(s.rms_position_error)
    assert math.isnan(s.window_start) and s.peak_voltage == 2.0
    assert m.last_error == pytest.approx(0.04)
    m.add_state(2.0, True, (2.0, (0.23, 0.0, 0.0)), (4.0, 0.0, 0.0))
    m.add_state(2.5, False, (2.5, (0.9, 0.0, 0.0)), (0.0, -7.5, 0.0))  # held
    m.add_state(3.0, True, (3.0, (0.16, 0.0, 0.0)), (0.0, 0.0, 0.0))
    s = m.summary()
    assert s.samples == 2
    assert s.rms_position_error == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 2))
    assert s.max_position_error == pytest.approx(0.04)
    assert (s.window_start, s.window_end) == (2.0, 3.0)
    assert s.peak_voltage == 7.5  # over every state, held ones too
    assert m.last_error == pytest.approx(0.04)


def test_non_finite_values_are_left_out():
    m = RunMetrics(0.0)
    m.add_reference(0.0, *_still(0.2))
    m.add_state(0.0, True, (0.0, (0.2, math.nan, 0.0)), (math.nan, math.inf, 1.0))
    m.add_state(0.1, True, (0.1, (0.21, 0.0, 0.0)), ())
    s = m.summary()
    assert s.samples == 1 and s.peak_voltage == 1.0 and s.window_start == 0.1
    assert math.isnan(RunMetrics(0.0).summary().peak_voltage)


def _bag_of_a_run(rng, n):
    """Return bag_report's input of a synthetic run: references out of phase with states."""
    ns = SimpleNamespace
    data = {"controller_state": [], "polar_pose": [], "reference": [], "wheel_states": [],
            "sim/true_pose": []}
    for k in range(n):
        t_ref = 50.0 + 0.01 * k + 0.004  # the reference ticks between two states
        phi = 0.2 * (t_ref - 50.0)
        z_d = [0.25 + 0.05 * math.cos(phi), phi, 1.0]
        z_d_dot = [-0.01 * math.sin(phi), 0.2, 0.0]
        z_d_ddot = [-0.002 * math.cos(phi), 0.0, 0.0]
        data["reference"].append((t_ref, ns(z_d=z_d, z_d_dot=z_d_dot, z_d_ddot=z_d_ddot,
                                            path_parameter=math.nan, name="r = 0.25", kind=0)))
        t = 50.01 + 0.01 * k
        t_pose = t - 0.002
        z = [z_d[0] + rng.normal(0, 0.004), phi + 0.002 + rng.normal(0, 0.02), 1.0]
        volts = list(rng.normal(0.0, 3.0, 3))
        data["polar_pose"].append((t_pose, ns(r=z[0], phi=z[1], theta=z[2])))
        data["wheel_states"].append((t_pose, ns(applied_voltage=volts, velocity=[0.0] * 3)))
        data["controller_state"].append((t, ns(
            status=1 if k % 50 else 2, voltage=volts, omega_star=[0.0] * 3, eta=[0.0] * 3,
            pose_error=[0.0] * 3, flags=0, speed_scale=1.0, estimate_names=[],
            estimate_values=[], controller="kinematic", preset="paper", pose=z,
            pose_stamp=t_pose)))
    return data


def test_the_errors_are_bag_reports_measured_pose_ones():
    rng = np.random.default_rng(3)
    data = _bag_of_a_run(rng, 600)
    settle = 1.5
    m = RunMetrics(settle)
    refs = iter(data["reference"])
    t_ref, ref = next(refs)
    for t, st in data["controller_state"]:
        while t_ref <= t:  # what the node published before this state
            m.add_reference(t_ref, ref.z_d, ref.z_d_dot, ref.z_d_ddot)
            t_ref, ref = next(refs, (math.inf, None))
        m.add_state(t, st.status == 1, (st.pose_stamp, st.pose), st.voltage)
    run = report.run_from_bag("synthetic", settle, data=data)
    s = m.summary()
    assert s.samples == int(np.sum(run.t >= settle)) > 400
    assert s.rms_position_error == pytest.approx(
        run.metrics["rms_position_error_measured_m"], rel=1e-9)
    assert s.max_position_error == pytest.approx(run.metrics["max_position_error_m"], rel=1e-9)
    assert s.peak_voltage == pytest.approx(run.metrics["max_abs_voltage_v"], rel=1e-12)


def test_a_goal_names_the_parameters_it_sets():
    g = RunGoal.from_fields("ellipse-robot", "", "", 8.0, 2.0, SCENARIOS)
    assert g.parameters() == {"scenario": "ellipse-robot"} and g.mode == "tracking"
    g = RunGoal.from_fields("", " 0.2 + 0.05*cos(phi) ", "path_following", 5.0, 0.0, SCENARIOS)
    assert g.parameters() == {"scenario": "", "curve": "0.2 + 0.05*cos(phi)",
                              "mode": "path_following"}
    assert RunGoal.from_fields("", "", "", 1.0, 0.0, SCENARIOS).parameters() == {}
    assert (g.progress(-1.0), g.progress(2.5), g.progress(9.0)) == (0.0, 0.5, 1.0)


@pytest.mark.parametrize("fields,name", [
    (("nowhere", "", "", 5.0, 0.0), "scenario"),
    (("ellipse-robot", "0.2", "", 5.0, 0.0), "curve"),
    (("", "0.2", "spiral", 5.0, 0.0), "mode"),
    (("", "", "", 0.0, 0.0), "duration"),
    (("", "", "", math.nan, 0.0), "duration"),
    (("", "", "", 5.0, -0.1), "settle_time"),
    (("", "", "", 5.0, 5.0), "settle_time"),
])
def test_a_bad_goal_is_refused_naming_its_field(fields, name):
    with pytest.raises(ParameterError) as exc:
        RunGoal.from_fields(*fields, SCENARIOS)
    assert exc.value.name == name and str(exc.value).startswith(name)
