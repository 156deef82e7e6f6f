"""The excitation's break-away staircase and adaptive amplitude, offline (no ROS but the bag).

A rigid-body plant of the family with Coulomb friction x4 (break-away about
4.8 V, 3.6 V and 5.8 V on the three wheels) is driven by the excitation
controller as ``bringup --sim --excite`` would (`excite_run.run_excitation`:
24000-count encoders at 100 Hz, the pose dead-reckoned). The staircase must
find each wheel's break-away to within its resolution (above the Coulomb
friction the fit of the same run finds, by at most two steps), the probes
must bring every wheel into the target band in both directions without
crossing a bound, and a bound that stops a wheel short must be named. The graph is not
run here: test_graph_excite_amplitude is that run on the graph.
"""

import json

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.identification import plan_report
from omni_polar_control.core.identification.adaptive import AmplitudeConfig, Outcome, Phase
from omni_polar_control.core.identification.excitation import (
    ExcitationConfig,
    ExcitationController,
)
from omni_polar_control.core.identification.result import identify
from omni_polar_control.core.identification.verdict import Verdict, judge
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.plants.family import PlantFamily
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.sim.excite_run import run_excitation, stated_constants

GEOMETRY = Geometry()
COULOMB = (4.0, 3.0, 4.8)   # x the nominal Coulomb torque, per wheel


def _true_breakaway():
    """Return the voltage whose torque is each wheel's Coulomb torque [V] (the drive's g)."""
    p = PlatformParams()
    return np.array(COULOMB) * p.coulomb_friction * p.armature_resistance / (
        p.gear_ratio * p.torque_constant)


def _run(adaptive=True, voltage_limit_v=24.0, duration_s=6.0):
    plant = PlantFamily().member(coulomb=COULOMB).make_plant()
    cfg = ExcitationConfig(duration_s=duration_s, voltage_limit_v=voltage_limit_v,
                           amplitude=AmplitudeConfig(adaptive=adaptive))
    ctl = ExcitationController(cfg, GEOMETRY)
    trace = []
    rec = run_excitation(plant, cfg, GEOMETRY, trace=trace, controller=ctl)
    return cfg, ctl, rec, np.array(trace)


@pytest.fixture(scope="module")
def high_friction():
    return _run(duration_s=12.0)


def _assert_bounds(cfg, rec, trace):
    assert np.max(np.abs(rec.volts)) <= cfg.voltage_limit_v + 1e-12
    assert np.max(np.abs(trace[:, 3:])) <= cfg.wheel_speed_limit
    assert np.max(np.hypot(*(trace[:, :2] - trace[0, :2]).T)) <= cfg.radius_m


def test_the_staircase_finds_each_wheels_break_away(high_friction):
    cfg, ctl, _, _ = high_friction
    plan = ctl.plan()
    assert plan["phase"] == Phase.DONE.value
    got = np.array(plan["breakaway_v"], dtype=float)
    truth = _true_breakaway()
    assert np.all(truth > 3.0) and truth.max() > 5.0   # the high-friction robot of the brief
    step = cfg.amplitude.staircase_step_v
    for i in range(3):
        for col in range(2):
            # The first level that moved the wheel: never below the truth, and not much above
            # (one step, plus the time the wheel takes to reach breakaway_speed).
            assert truth[i] <= got[i, col] <= truth[i] + 2 * step, (i, col, got, truth)
    # The wheels that break away later get more (the order is seen).
    assert got[2, 0] > got[0, 0] > got[1, 0]


def test_the_probes_bring_every_wheel_into_the_band_in_each_direction(high_friction):
    cfg, ctl, rec, trace = high_friction
    plan = ctl.plan()
    low, high = cfg.amplitude.target_share_low, cfg.amplitude.target_share_high
    assert all(o == Outcome.REACHED.value for row in plan["outcome"] for o in row), plan
    share = np.array(plan["peak_share"])
    assert np.all(share >= low) and np.all(share <= high)
    amp = np.array(plan["amplitude_v"])
    assert np.all(amp > 7.0) and np.all(amp <= cfg.voltage_limit_v)  # raised, within the bound
    assert plan_report.shortfalls(plan) == []
    # The signal itself, after the probes: each wheel reaches the band's low end both ways.
    k0 = int(round(plan["finished_at_s"] * 100))
    speeds = trace[k0:, 3:]
    assert len(speeds) >= 500
    assert np.all(speeds.max(axis=0) >= low * cfg.wheel_speed_limit), speeds.max(axis=0)
    assert np.all(-speeds.min(axis=0) >= low * cfg.wheel_speed_limit), speeds.min(axis=0)
    _assert_bounds(cfg, rec, trace)


def test_the_run_identifies_and_the_break_away_bounds_the_fitted_coulomb_friction(
        high_friction):
    cfg, ctl, rec, _ = high_friction
    platform = PlantFamily().member(coulomb=COULOMB).platform
    res = identify(rec, GEOMETRY, stated_constants(platform))
    assert judge(res, []).verdict is Verdict.TRUSTED
    assert max(res.quality["lumped"]["free_run_pct"]) < 2.0
    nu = np.asarray(res.lumped.nu)   # the fit's Coulomb friction at each wheel's input [V]
    np.testing.assert_allclose(nu, _true_breakaway(), rtol=0.02)
    got = np.array(ctl.plan()["breakaway_v"], dtype=float)
    step = cfg.amplitude.staircase_step_v
    assert np.all(got >= nu[:, None]) and np.all(got <= nu[:, None] + 2 * step), (got, nu)


def test_the_fixed_amplitudes_hardly_move_that_robot():
    cfg, ctl, rec, trace = _run(adaptive=False, duration_s=12.0)
    assert ctl.plan() is None
    assert np.max(np.abs(trace[:, 3:])) < 0.3 * cfg.wheel_speed_limit  # why the search exists
    _assert_bounds(cfg, rec, trace)


def test_a_bound_that_stops_a_wheel_short_is_named():
    cfg, ctl, rec, trace = _run(voltage_limit_v=12.0, duration_s=5.0)
    plan = ctl.plan()
    short = [(i, col) for i in range(3) for col in range(2)
             if plan["outcome"][i][col] == Outcome.VOLTAGE_LIMIT.value]
    assert short, plan
    for i, col in short:
        assert plan["amplitude_v"][i][col] == 12.0
        assert plan["peak_share"][i][col] < cfg.amplitude.target_share_low
    lines = plan_report.shortfalls(plan)
    assert len(lines) == len(short)
    i, col = short[0]
    assert lines[0].startswith(f"wheel {i + 1} {('forward', 'backward')[col]}: stopped by "
                               "excite.voltage_limit_v at 12 V")
    _assert_bounds(cfg, rec, trace)


def test_no_break_away_within_the_voltage_limit_is_named():
    cfg, ctl, rec, trace = _run(voltage_limit_v=4.0, duration_s=5.0)
    plan = ctl.plan()
    assert plan["breakaway_v"][2] == [None, None]   # wheel 3 needs 5.8 V
    lines = plan_report.shortfalls(plan)
    assert any(s.startswith("wheel 3 forward: no break-away up to excite.voltage_limit_v "
                            "(4 V)") for s in lines), lines
    _assert_bounds(cfg, rec, trace)


def test_the_plan_reads_back_and_gives_coulomb_estimates(high_friction):
    _, ctl, _, _ = high_friction
    plan = ctl.plan()
    back = plan_report.parse_plan(plan_report.plan_text(plan))
    assert back == json.loads(json.dumps(plan))
    assert plan_report.parse_plan("not json") is None and plan_report.parse_plan("{}") is None
    est = plan_report.coulomb_from_breakaway(back, [0.2, 0.3, 0.4])
    assert est[1]["fc"] == pytest.approx(0.3 * np.mean(plan["breakaway_v"][1]))
    lines = plan_report.summary_lines(back, [0.2, 0.3, 0.4], [None, 0.5, None])
    assert "break-away" in lines[0] and "(fit 0.5)" in lines[1]
    assert plan_report.summary_lines(None, [1, 1, 1], [None] * 3)[0].startswith(
        "excitation: no excitation/plan")


def test_the_search_parameters_are_checked():
    with pytest.raises(ParameterError, match="target_share_low"):
        AmplitudeConfig(target_share_low=0.7, target_share_high=0.6)
    with pytest.raises(ParameterError, match="target_share_high"):
        AmplitudeConfig(target_share_high=0.99)
    with pytest.raises(ParameterError, match="staircase_step_v"):
        AmplitudeConfig(staircase_step_v=0.0)


@pytest.mark.ros
def test_identify_prints_the_break_away_and_the_bound(tmp_path, capsys):
    from test_identify import _write_bag

    from omni_polar_control.cli.identify import main, read_recording

    _, ctl, rec, _ = _run(voltage_limit_v=12.0, duration_s=20.0)
    plan = ctl.plan()
    _write_bag(tmp_path / "bag", rec, plan_text=plan_report.plan_text(plan))
    assert read_recording(tmp_path / "bag").plan == json.loads(json.dumps(plan))
    out = tmp_path / "params.yaml"
    main([str(tmp_path / "bag"), "--out", str(out)])
    printed = capsys.readouterr().out
    assert "Coulomb friction from the break-away" in printed
    assert "stopped by excite.voltage_limit_v" in printed
    record = json.loads(out.with_suffix(".json").read_text())["excitation"]
    assert record["breakaway_v"] == plan["breakaway_v"]
    assert all(e["fc"] > 0.0 for e in record["coulomb_from_breakaway"])
    assert record["shortfalls"] == plan_report.shortfalls(plan)
    # A run too short to identify from is refused, and still says what the excitation did.
    _write_bag(tmp_path / "short", rec.part(0, 400), plan_text=plan_report.plan_text(plan))
    assert main([str(tmp_path / "short"), "--out", str(tmp_path / "short.yaml")]) == 1
    assert "stopped by excite.voltage_limit_v" in capsys.readouterr().err
    refused = json.loads((tmp_path / "short.json").read_text())
    assert refused["verdict"]["verdict"] == "refused"
    assert refused["excitation"]["shortfalls"] == plan_report.shortfalls(plan)
