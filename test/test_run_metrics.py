"""One experiment run's goal and metrics (RunTrajectory's), without ROS.

The errors are bag_report's measured-pose ones: on the same rows
`omni_polar_control.sim.analysis.metrics` gives the same RMS and maximum.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.run_metrics import (
    RunGoal,
    RunMetrics,
    position_error,
)
from omni_polar_control.sim.analysis import SimResult

SCENARIOS = ("ellipse-robot", "limacon-robot")


def test_position_error_is_the_distance_between_the_two_points():
    # Same radius, a quarter turn apart: sqrt(2) r.
    assert position_error((1.0, 0.0, 0.0), (0.0, -math.pi / 2, 0.0)) == pytest.approx(
        math.sqrt(2.0))
    # Radial only: the radius gap; heading does not count.
    assert position_error((0.3, 1.0, 0.2), (0.01, 0.0, 0.7)) == pytest.approx(0.01)
    assert position_error((0.3, 1.0, 0.2), (0.0, 0.0, 3.0)) == 0.0


def test_the_window_starts_settle_time_after_the_first_running_state():
    m = RunMetrics(1.0)
    # Held and idle states, and a running one without a pose, start nothing.
    m.add_state(0.0, False, (0.2, 0.0, 0.0), (0.5, 0.0, 0.0), (0.0, 0.0, 0.0))
    m.add_state(0.5, True, None, None, (1.0, -2.0, 0.5))
    m.add_state(1.0, True, (0.2, 0.0, 0.0), (0.05, 0.0, 0.0), (0.0, 0.0, 0.0))  # t0
    m.add_state(1.5, True, (0.2, 0.0, 0.0), (0.04, 0.0, 0.0), (0.0, 0.0, 0.0))
    s = m.summary()
    assert s.samples == 0 and math.isnan(s.rms_position_error)
    assert math.isnan(s.window_start) and s.peak_voltage == 2.0
    assert m.last_error == pytest.approx(0.04)
    m.add_state(2.0, True, (0.2, 0.0, 0.0), (0.03, 0.0, 0.0), (4.0, 0.0, 0.0))
    m.add_state(2.5, False, (0.2, 0.0, 0.0), (0.9, 0.0, 0.0), (0.0, -7.5, 0.0))  # held
    m.add_state(3.0, True, (0.2, 0.0, 0.0), (-0.04, 0.0, 0.0), (0.0, 0.0, 0.0))
    s = m.summary()
    assert s.samples == 2
    assert s.rms_position_error == pytest.approx(math.sqrt((0.03**2 + 0.04**2) / 2))
    assert s.max_position_error == pytest.approx(0.04)
    assert (s.window_start, s.window_end) == (2.0, 3.0)
    assert s.peak_voltage == 7.5  # over every state, held ones too
    assert m.last_error == pytest.approx(0.04)


def test_non_finite_values_are_left_out():
    m = RunMetrics(0.0)
    m.add_state(0.0, True, (0.2, math.nan, 0.0), (0.0, 0.0, 0.0), (math.nan, math.inf, 1.0))
    m.add_state(0.1, True, (0.2, 0.0, 0.0), (0.01, 0.0, 0.0), ())
    s = m.summary()
    assert s.samples == 1 and s.peak_voltage == 1.0 and s.window_start == 0.1
    assert math.isnan(RunMetrics(0.0).summary().peak_voltage)


def test_the_errors_are_bag_reports_measured_pose_ones():
    rng = np.random.default_rng(3)
    n, settle = 400, 1.5
    t = 0.01 * np.arange(n)
    phi_d = 0.2 * t
    z_d = np.column_stack((0.25 + 0.05 * np.cos(phi_d), phi_d, np.full(n, 1.0)))
    z_meas = z_d + rng.normal(0.0, [0.004, 0.02, 0.05], size=(n, 3))
    volts = rng.normal(0.0, 3.0, size=(n, 3))
    m = RunMetrics(settle)
    for k in range(n):
        m.add_state(100.0 + t[k], True, z_meas[k], z_meas[k] - z_d[k], volts[k])
    run = SimResult.from_arrays(t, z_meas, z_d, volts, z_meas=z_meas, settle_time_s=settle,
                                rate_hz=100.0)
    s = m.summary()
    assert s.rms_position_error == pytest.approx(
        run.metrics["rms_position_error_measured_m"], rel=1e-12)
    assert s.max_position_error == pytest.approx(run.metrics["max_position_error_m"], rel=1e-12)
    assert s.peak_voltage == pytest.approx(run.metrics["max_abs_voltage_v"], rel=1e-12)
    assert s.samples == int(np.sum(t >= settle))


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
