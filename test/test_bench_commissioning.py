"""bench_commissioning's per-draw function: one family draw, short, commissioned twice.

The draw is excited, identified and tracked with and without its overlay
(`commissioning_runs.run_draw`) on a short run: a coarser staircase and
fewer probes than the node's defaults, 8 s of signal, 3 s of tracking. Its
figures must be sane (a verdict, finite errors, a body close to the draw's,
an overlay that changed the law's description) and the same the second time.
"""

import math
import os
import pathlib
import sys

import numpy as np

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_commissioning  # noqa: E402
import commissioning_runs  # noqa: E402

# Draw 0 of seed 5: rigid_body (even draws), with its read->write timing replayed.
SHORT = (("staircase_step_v", 1.0), ("probe_s", 1.5), ("amplitude_probes", 2))
CASE = (5, 0, 3.0, 8.0, SHORT)


def _figures():
    case, out = commissioning_runs.run_draw(CASE)
    assert case == CASE
    return out


def test_one_draw_is_sane_and_the_same_twice():
    first, second = _figures(), _figures()
    strip = {k: v for k, v in first.items() if k != "wall_s"}
    for runs in (first["runs"], second["runs"]):
        for pair in runs.values():
            for fig in pair.values():
                fig.pop("wall_s")
    assert strip == {k: v for k, v in second.items() if k != "wall_s"}

    assert first["kind"] == "rigid_body"
    assert first["verdict"] in ("trusted", "not trusted")   # a fit ran: files written
    assert (first["verdict"] == "trusted") == (first["reasons"] == [])
    errs = [*first["alpha_err"], *first["beta_err"], *first["alpha_own_err"],
            *first["beta_own_err"], first["mass_err"], first["yaw_inertia_err"]]
    assert all(math.isfinite(e) for e in errs)
    # The coupled model's own-wheel alpha is the floor's, not the lifted wheel's: below it.
    assert all(e < 0.0 for e in first["alpha_err"])
    assert max(abs(e) for e in first["alpha_own_err"]) < 0.1
    assert abs(first["mass_err"]) < 0.2 and abs(first["yaw_inertia_err"]) < 0.3
    # The overlay gives the platform law the identified body, as its YAML reads back.
    member = commissioning_runs.family(CASE[0]).draw(CASE[1])
    rows = first["rows"]
    assert rows["robot.body_mass_kg"] == float(f"{rows['robot.body_mass_kg']:.6g}")
    assert abs(rows["robot.body_mass_kg"] / member.platform.body_mass - 1.0) < 0.2
    model = commissioning_runs.law_config(rows).platform.model
    assert model.body_mass == rows["robot.body_mass_kg"]
    assert commissioning_runs.law_config({}).platform.model.body_mass == 12.0
    for sc in commissioning_runs.SCENARIOS:
        nominal, overlay = first["runs"][sc]["nominal"], first["runs"][sc]["overlay"]
        assert 0.0 < nominal["rms_measured_m"] < 1.0 and 0.0 < overlay["rms_measured_m"] < 1.0
        assert nominal["rms_measured_m"] != overlay["rms_measured_m"]   # another description
        assert not nominal["diverged"] and not overlay["diverged"]
        assert bench_commissioning.gain({"runs": first["runs"]}, sc) == \
            nominal["rms_measured_m"] / overlay["rms_measured_m"]
    row = {"seed": CASE[0], "draw": CASE[1], **first}
    table = "\n".join(bench_commissioning.draw_lines([row]))
    assert f"| {CASE[0]} | {CASE[1]} | rigid_body | {first['verdict']} |" in table
    assert "| trusted in ≥ 90% of draws |" in "\n".join(bench_commissioning.target_lines([row]))


def test_the_lifted_wheel_and_floor_truths_of_a_draw():
    p = commissioning_runs.family(2029).draw(4).platform
    lift_a, lift_b = commissioning_runs.lifted_wheels(p)
    own_a, own_b = commissioning_runs.own_wheel_truth(p)
    j = p.wheel_inertia * np.asarray(p.inertia_factors)
    gain = p.gear_ratio * p.torque_constant * np.asarray(p.gain_factors) / p.armature_resistance
    assert np.allclose(lift_a, gain / j)
    # On the floor the body adds inertia to each wheel: a smaller own-wheel response.
    assert np.all(own_a < lift_a) and np.all(own_b < lift_b)
    sheet = commissioning_runs.datasheet(p)
    assert math.isclose(sheet.wheel_inertia, float(np.mean(j)))
    assert math.isclose(sheet.gain, float(np.mean(gain)))
