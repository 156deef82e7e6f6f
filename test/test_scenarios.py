"""The scenario table matches docs/theory.md, Scenarios."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ExpressionError, ParameterError
from omni_polar_control.core.reference.feasibility import peak_speed
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    ThetaMode,
    TrackingReference,
)
from omni_polar_control.core.types import ReferenceKind
from omni_polar_control.sim.scenarios import SCENARIOS, get_scenario, scenario_from_curve

NAMES = ["rose-1/3", "rose-4", "rose-1/3-jump", "limacon", "limacon-24v", "ellipse-robot",
         "limacon-robot", "payload", "limacon-x10", "limacon-x10-payload"]


def test_names():
    assert sorted(SCENARIOS) == sorted(NAMES)
    with pytest.raises(ParameterError, match="rose-4"):
        get_scenario("rose-5")


@pytest.mark.parametrize(
    ("name", "kind", "r_at", "rate", "start"),
    [
        # (phi, r_d(phi)) pairs from the formulas of docs/theory.md.
        ("rose-1/3", "T", (3 * math.pi / 2, 5 * math.cos(math.pi / 2) + 6), 0.05, [1, 0, 0]),
        ("rose-4", "T", (math.pi / 8, 5 * math.cos(math.pi / 2) + 8), 0.02, [1, 0, 0]),
        ("rose-1/3-jump", "T", (0.0, 11.0), 0.05, [1, 0, 0]),
        ("limacon", "P", (math.pi, 15 - 10), 0.3, [1, 0, 0]),
        ("ellipse-robot", "T", (math.pi / 2, 0.30), 0.2, [0.01, 0, 0]),
        ("limacon-robot", "P", (math.pi / 2, 0.20), 0.1, [0.01, 0, 0]),
        ("payload", "T", (0.0, 11.0), 0.05, [11, 0, math.pi / 2]),
        ("limacon-x10", "P", (0.0, 0.35), 1.0, [0.35, 0, math.pi / 2]),
        ("limacon-x10-payload", "P", (math.pi, 0.05), 1.0, [0.35, 0, math.pi / 2]),
    ],
)
def test_table(name, kind, r_at, rate, start):
    s = SCENARIOS[name]
    assert s.kind is (ReferenceKind.TRACKING if kind == "T" else ReferenceKind.PATH_FOLLOWING)
    phi, r = r_at
    assert s.curve.f(phi) == pytest.approx(r)
    ref = s.make_reference()
    assert isinstance(ref, TrackingReference if kind == "T" else PathFollowingReference)
    assert ref.sample(0.0).z_d_dot[1] == pytest.approx(rate)
    assert ref.sample(0.0).z_d[2] == pytest.approx(math.pi / 2)  # theta_d = pi/2 everywhere
    np.testing.assert_allclose(s.initial_pose, start)
    assert s.disturbance == 0.3
    assert s.make_reference() is not ref  # fresh (stateful) reference per run


def test_plant_rates_limits_windows():
    for name in ("rose-1/3", "rose-4", "rose-1/3-jump", "limacon"):
        s = SCENARIOS[name]
        assert (s.rate_hz, s.voltage_limit) == (1000.0, None)  # paper sims: 1 kHz, unlimited
        assert s.params_at(0.0) == (0.4, 0.4)
    for name in ("ellipse-robot", "limacon-robot", "payload", "limacon-x10",
                 "limacon-x10-payload"):
        assert SCENARIOS[name].voltage_limit == 24.0
        assert SCENARIOS[name].rate_hz == 100.0
    jump = SCENARIOS["rose-1/3-jump"]
    assert jump.duration_s == 80.0
    assert jump.params_at(29.999) == (0.4, 0.4)
    assert jump.params_at(30.0) == (0.41, 0.41)
    assert jump.params_at(34.999) == (0.41, 0.41)
    assert jump.params_at(35.0) == (0.4, 0.4)
    pay = SCENARIOS["payload"]
    assert pay.params_at(50.0) == (0.25, 0.3)
    assert (pay.duration_s, pay.settle_time_s) == (100.0, 20.0)
    assert SCENARIOS["limacon-x10-payload"].params_at(1.0) == (0.25, 0.3)
    assert SCENARIOS["limacon-x10"].params_at(1.0) == (0.4, 0.4)
    for name in ("limacon-x10", "limacon-x10-payload"):
        assert (SCENARIOS[name].duration_s, SCENARIOS[name].settle_time_s) == (30.0, 10.0)


def test_speeds_quoted_in_equations():
    # limacon x10: up to 0.35 m/s (phi_dot * sqrt(f^2 + f'^2) at phi = 0).
    assert peak_speed(SCENARIOS["limacon-x10"].make_reference(), 7.0) == pytest.approx(0.35)
    # Paper limacon: 1.5 - 7.5 m/s.
    assert peak_speed(SCENARIOS["limacon"].make_reference(), 21.0) == pytest.approx(7.5)
    # rose-4 at 0.02 rad/s: <= 0.44 m/s.
    assert peak_speed(SCENARIOS["rose-4"].make_reference(), 80.0) <= 0.44


def test_scenario_from_curve():
    s = scenario_from_curve("r = 0.2 + 0.1*cos(phi)", kind=ReferenceKind.PATH_FOLLOWING,
                            v_d=0.05, theta_mode=ThetaMode.TANGENT)
    assert s.kind is ReferenceKind.PATH_FOLLOWING
    smp = s.make_reference().sample(0.0)
    assert math.hypot(smp.z_d_dot[0], smp.z_d[0] * smp.z_d_dot[1]) == pytest.approx(0.05)
    np.testing.assert_allclose(s.initial_pose, smp.z_d)  # starts on the curve
    t = scenario_from_curve("0.3", omega=0.5)
    assert t.duration_s == pytest.approx(2 * math.pi / 0.5)
    assert t.settle_time_s == pytest.approx(t.duration_s / 4)
    with pytest.raises(ExpressionError):
        scenario_from_curve("0.3 + os")
    with pytest.raises(ParameterError, match="f\\(0\\) > 0"):
        scenario_from_curve("-1 + 0*phi")
    with pytest.raises(ParameterError, match="v_d"):
        scenario_from_curve("0.3", v_d=0.1)
    with pytest.raises(ParameterError, match="omega"):
        scenario_from_curve("0.3", omega=-1.0)
