"""The offline simulator: plant integration, realism switches, metrics, and measured claims."""

import math

import numpy as np
import pytest

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.odometry import DeadReckoning
from omni_polar_control.core.reference.curves import circle, limacon
from omni_polar_control.core.types import ControlOutput, LimitFlags, ReferenceKind
from omni_polar_control.plants.motor import MotorParams
from omni_polar_control.sim.analysis import SimResult, metrics
from omni_polar_control.sim.curve_distance import distance_to_curve
from omni_polar_control.sim.scenarios import SCENARIOS, scenario_from_curve
from omni_polar_control.sim.simulate import (
    Disturbance,
    SimOptions,
    dead_reckon_step,
    simulate,
)

PAPER = ControllerConfig.preset(Preset.PAPER)
PRACTICAL = ControllerConfig.preset(Preset.PRACTICAL)
G = Geometry()


class Scripted:
    """A stand-in controller: voltages from a function of the step index."""

    def __init__(self, volts, speed_scale=1.0):
        self.volts = volts
        self.speed_scale = speed_scale
        self.k = 0
        self.seen = []

    def reset(self, measurement):
        self.k = 0

    def step(self, measurement, reference, dt):
        self.seen.append(measurement)
        u = np.asarray(self.volts(self.k), dtype=float)
        self.k += 1
        z = np.zeros(3)
        return ControlOutput(u, z, z, measurement.z - reference.z_d, {}, LimitFlags.NONE,
                             self.speed_scale)


def _scenario(**changes):
    base = scenario_from_curve("0.3", omega=0.2, rate_hz=100.0, duration_s=2.0,
                               settle_time_s=0.0, voltage_limit=None,
                               initial_pose=[0.3, 0.0, 0.0])
    return base.with_changes(**changes)


def test_dead_reckoning_matches_odometry_module():
    dr = DeadReckoning(G, initial_pose=(0.1, -0.2, 0.3))
    dr.update([0.0, 0.0, 0.0], 0.0)
    pose = (0.1, -0.2, 0.3)
    q = np.zeros(3)
    rng = np.random.default_rng(1)
    for k in range(1, 50):
        dq = rng.uniform(-0.3, 0.3, 3)
        q = q + dq
        dr.update(q, 0.01 * k)
        pose = dead_reckon_step(*pose, dq, G.R, G.L)
    np.testing.assert_allclose(pose, dr.pose, atol=1e-12)


def test_wheel_speed_matches_eq11_exactly():
    # Constant U, f: omega(t) = (alpha U - f)/beta (1 - exp(-beta t)) from rest.
    sc = _scenario(duration_s=3.0)
    res = simulate(sc, None, PAPER, SimOptions(), controller=Scripted(lambda k: (5, -3, 2)))
    t = res.t[-1]
    expect = (0.4 * np.array([5, -3, 2]) - 0.3) / 0.4 * (1 - math.exp(-0.4 * t))
    np.testing.assert_allclose(res.omega[-1], expect, rtol=1e-9)


def test_passing_through_the_pole():
    # Pure translation along +x from (-0.2, 0): rim speeds R w = P(0) [v, 0, 0] give
    # w ~ [0, -sin(pi/3), sin(pi/3)] * v / R; hold U so the wheels stay at that speed.
    v = 0.1
    w = np.array([0.0, -math.sin(math.pi / 3), math.sin(math.pi / 3)]) * v / G.R
    u = (0.4 * w + 0.0) / 0.4  # steady state of Eq. 11 with f = 0
    sc = _scenario(initial_pose=[0.2, math.pi, 0.0], duration_s=6.0)
    opts = SimOptions(disturbance=Disturbance.NONE)
    ctrl = Scripted(lambda k: u)
    res = simulate(sc, None, PAPER, opts, controller=ctrl)
    assert np.all(np.isfinite(res.z)) and np.all(np.isfinite(res.xy))
    # The wheels spin up from rest (tau = 1/beta = 2.5 s): x = -0.2 + v (t - tau (1 - e^-t/tau));
    # y and theta never move.
    tau = 2.5
    expect = -0.2 + v * (res.t - tau * (1 - np.exp(-res.t / tau)))
    np.testing.assert_allclose(res.xy[:, 0], expect, atol=1e-10)
    np.testing.assert_allclose(res.xy[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(res.z[:, 2], 0.0, atol=1e-12)
    assert res.xy[-1, 0] > 0.05  # crossed x = 0
    assert np.min(res.z[:, 0]) < 0.01
    # phi is continuous away from the pole: pi before, ~pi or 0 after, no 2 pi jumps.
    assert np.max(np.abs(np.diff(res.z[:, 1]))) <= math.pi + 1e-9
    # Controller saw the same pose (ideal encoders).
    np.testing.assert_allclose(ctrl.seen[-1].z, res.z[-1])


def test_quantized_encoders():
    sc = _scenario(duration_s=1.0)
    opts = SimOptions(real_encoders=True)
    res = simulate(sc, None, PAPER, opts, controller=Scripted(lambda k: (6, -2, 3)))
    step = 2 * math.pi / (300 * 4 * 20) / 0.01  # one count per 10 ms = 0.0262 rad/s
    assert step == pytest.approx(0.026, abs=1e-3)
    ratio = res.omega_meas / step
    np.testing.assert_allclose(ratio, np.round(ratio), atol=1e-6)
    assert len(np.unique(res.omega_meas[:, 0])) > 3
    # Speeds within two counts per period of the truth (one period late: count differences).
    assert np.max(np.abs(res.omega_meas[1:] - res.omega[:-1])) < 2 * step + 0.05
    # Measured pose: dead reckoning of whole counts stays within ~1 mm here.
    assert 0 < np.max(np.abs(res.z_meas[:, 0] - res.z[:, 0])) < 1e-3


def test_encoder_phase_sets_the_reading_bias():
    # A reading floor(q/c + p) c errs by (p - 1, p] counts: on average -1/2 count per wheel
    # at p = 0 (start on an edge) and 0 at p = 1/2 (mid-count), once the wheels have turned
    # through many counts. theta is linear in the wheel angles (R/(3L) times their sum, no
    # slip), so the measured heading's mean error is R/(3L) * 3 * (p - 1/2) counts.
    c = 2 * math.pi / (300 * 4 * 20)
    sc = _scenario(duration_s=4.0)
    bias = {}
    for phase in (0.0, 0.5):
        res = simulate(sc, None, PAPER, SimOptions(real_encoders=True, encoder_phase=phase),
                       controller=Scripted(lambda k: (6, -2, 3)))
        bias[phase] = float(np.mean(res.z_meas[100:, 2] - res.z[100:, 2]))
    expect = G.R / (3 * G.L) * 3 * (0.0 - 0.5) * c
    assert bias[0.0] == pytest.approx(expect, rel=0.1)
    assert abs(bias[0.5]) < 0.1 * abs(expect)
    with pytest.raises(ParameterError, match="encoder_phase"):
        SimOptions(encoder_phase=1.0).validate()


def test_one_sample_delay_dac_and_clamp():
    sc = _scenario(duration_s=0.1)
    cmd = lambda k: (k + 0.3, -k - 0.3, 100.0)  # noqa: E731
    res = simulate(sc, None, PAPER, SimOptions(delay_steps=1), controller=Scripted(cmd))
    np.testing.assert_allclose(res.voltage[0], 0.0)
    np.testing.assert_allclose(res.voltage[1:, 0], res.voltage_cmd[:-1, 0])
    res = simulate(sc, None, PAPER, SimOptions(dac_bits=8, dac_range_v=24.0,
                                                plant_voltage_limit=12.0),
                   controller=Scripted(cmd))
    lsb = 48.0 / 256
    np.testing.assert_allclose(res.voltage / lsb, np.round(res.voltage / lsb), atol=1e-9)
    assert np.max(np.abs(res.voltage)) == pytest.approx(12.0)
    assert res.voltage[0, 0] == pytest.approx(round(0.3 / lsb) * lsb)


def test_random_disturbance_and_schedule_and_slip():
    sc = _scenario(duration_s=1.0)
    opts = SimOptions(disturbance=Disturbance.RANDOM, seed=3)
    a = simulate(sc, None, PAPER, opts, controller=Scripted(lambda k: (1, 1, 1)))
    b = simulate(sc, None, PAPER, opts, controller=Scripted(lambda k: (1, 1, 1)))
    assert np.max(np.abs(a.disturbance)) <= 0.3
    assert np.std(a.disturbance) > 0.1
    np.testing.assert_array_equal(a.omega, b.omega)
    c = simulate(sc, None, PAPER, SimOptions(plant=MotorParams(0.2, 0.1)),
                 controller=Scripted(lambda k: (1, 1, 1)))
    assert np.all(c.alpha_true == 0.2) and np.all(c.beta_true == 0.1)
    # Slip: the body moves 20 % less than the wheels say; odometry does not see it.
    pure = lambda k: (0.0, -5.0, 5.0)  # noqa: E731 - a translation along +x
    s = simulate(sc, None, PAPER, SimOptions(slip_fraction=0.2, disturbance=Disturbance.NONE),
                 controller=Scripted(pure))
    moved_true = s.xy[-1, 0] - s.xy[0, 0]
    moved_meas = s.z_meas[-1, 0] * math.cos(s.z_meas[-1, 1]) - 0.3
    assert moved_true == pytest.approx(0.8 * moved_meas, rel=1e-3)


def test_speed_scale_drives_the_path_parameter():
    sc = scenario_from_curve("0.3", kind=ReferenceKind.PATH_FOLLOWING, omega=0.5,
                             duration_s=2.0, rate_hz=100.0)
    res = simulate(sc, None, PAPER, controller=Scripted(lambda k: (0, 0, 0), speed_scale=0.5))
    # 200 steps; the parameter at the start of the last row has advanced 199 * 0.01 * 0.25.
    assert res.path_parameter[-1] == pytest.approx(199 * 0.01 * 0.5 * 0.5)
    assert res.z_d_dot[-1, 1] == pytest.approx(0.25)
    assert res.metrics["mean_speed_scale"] == pytest.approx(0.5)


def test_metrics_on_a_synthetic_run():
    # On the circle r = 1 with the robot 0.1 m outside and 0.05 rad of heading error
    # (+ 2 pi, which must wrap away): position and path error are both 0.1 m after 1 s.
    n = 300
    t = np.arange(n) * 0.01
    phi = 0.5 * t
    z_d = np.column_stack((np.ones(n), phi, np.full(n, math.pi / 2)))
    z = z_d + [0.1, 0.0, 0.05 + 2 * math.pi]
    z[:100, 0] += 1.0  # before settling: ignored
    volts = np.tile([3.0, -4.0, 0.0], (n, 1))
    run = SimResult.from_arrays(t, z, z_d, volts, curve=circle(1.0), settle_time_s=1.0,
                                rate_hz=100.0, estimates={"alpha_hat": np.full(n, 0.4)})
    m = run.metrics
    assert m["rms_position_error_m"] == pytest.approx(0.1)
    assert m["max_position_error_m"] == pytest.approx(0.1)
    assert m["rms_path_error_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["rms_heading_error_rad"] == pytest.approx(0.05)
    assert m["max_abs_voltage_v"] == 4.0
    assert m["rms_voltage_v"] == pytest.approx(math.sqrt((9 + 16) / 3))
    assert m["duration_s"] == pytest.approx(3.0)
    assert m["settle_time_s"] == 1.0
    assert m["alpha_hat_final"] == 0.4 and math.isnan(m["beta_hat_final"])
    assert m["diverged"] is False
    bad = np.full(n, 0.4)
    bad[200] = -1.0  # crossed zero
    assert metrics(SimResult.from_arrays(t, z, z_d, volts,
                                         estimates={"alpha_hat": bad}))["diverged"]
    z_nan = z.copy()
    z_nan[5, 0] = math.nan
    assert SimResult.from_arrays(t, z_nan, z_d, volts).metrics["diverged"]


def test_distance_to_curve_is_not_distance_to_the_point():
    # A point on the limacon but far from the moving reference point: path error 0.
    c = limacon(0.2, 0.15)
    phi = np.array([0.3, 2.0])
    xy = np.column_stack((c.f(phi[0]) * np.cos(phi), c.f(phi[0]) * np.sin(phi)))
    xy[0] = (c.f(0.3) * math.cos(0.3), c.f(0.3) * math.sin(0.3))
    xy[1] = (1.1 * c.f(2.0) * math.cos(2.0), 1.1 * c.f(2.0) * math.sin(2.0))
    d = distance_to_curve(c, xy, phi + 0.4)
    assert d[0] == pytest.approx(0.0, abs=1e-9)
    # Off the curve by 10 % radially; the normal distance is at most that.
    assert 0 < d[1] <= 0.1 * c.f(2.0) + 1e-12


# --- the real controllers (measured claims; see docs/results.md) ----------------


def test_paper_mode_adaptive_diverges_on_rose_one_third():
    # docs/theory.md, Eq. 33: alpha_hat leaves 0.4 for ~1e6 within ~10 ms at 1 kHz, then crosses 0.
    sc = SCENARIOS["rose-1/3"].with_changes(duration_s=0.05, settle_time_s=0.0)
    res = simulate(sc, ControllerKind.ADAPTIVE, PAPER)
    a = res.estimates["alpha_hat"]
    assert np.max(np.abs(a[:10])) > 1e5  # measured: 3.0e6 after 3 steps
    assert res.metrics["diverged"] is True
    # The same start with the robust law (known alpha, beta) stays finite and bounded.
    rob = simulate(sc, ControllerKind.ROBUST, PAPER)
    assert rob.metrics["diverged"] is False


@pytest.mark.parametrize("kind", [ControllerKind.ADAPTIVE, ControllerKind.ROBUST,
                                  ControllerKind.CARTESIAN_PI])
@pytest.mark.parametrize("name", ["ellipse-robot", "limacon-robot"])
def test_practical_mode_converges_on_robot_scenarios(name, kind):
    # From r = 0.01 m, 100 Hz, 24 V: within 1 mm of the reference after 10 s
    # (measured: < 0.1 mm for all three).
    sc = SCENARIOS[name].with_changes(duration_s=15.0)
    m = simulate(sc, kind, PRACTICAL).metrics
    assert m["diverged"] is False
    assert m["rms_position_error_m"] < 1e-3
    assert m["max_abs_voltage_v"] <= 24.0 + 1e-9


def test_limacon_x10_polar_beats_cartesian_pi():
    # Measured (practical preset, 30 s, path error over 10-30 s): robust 1.7 mm,
    # Cartesian PI 4.3 mm. Claim: the polar robust law is at least 1.5x better.
    sc = SCENARIOS["limacon-x10"]
    robust = simulate(sc, ControllerKind.ROBUST, PRACTICAL).metrics["rms_path_error_m"]
    pi = simulate(sc, ControllerKind.CARTESIAN_PI, PRACTICAL).metrics["rms_path_error_m"]
    assert robust < pi / 1.5
    assert pi < 0.02


def test_limacon_x10_payload_adaptation_helps():
    # With the payload's alpha = 0.25, beta = 0.3 (nominal 0.4, 0.4), measured path
    # errors: adaptive 0.7 mm, robust 13 mm. Claim: adaptive at least 5x better.
    sc = SCENARIOS["limacon-x10-payload"]
    ada = simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL).metrics["rms_path_error_m"]
    rob = simulate(sc, ControllerKind.ROBUST, PRACTICAL).metrics["rms_path_error_m"]
    assert ada < rob / 5


def test_paper_limacon_polar_beats_cartesian_as_the_paper_says():
    # Paper scale (Fig. 5 vs Fig. 6), paper preset, unlimited plant, 1 kHz. Measured over
    # 10-30 s: robust 1.5e-5 m, Cartesian PI 0.032 m path error. Claim: >= 100x better.
    sc = SCENARIOS["limacon"].with_changes(duration_s=12.0, settle_time_s=8.0)
    rob = simulate(sc, ControllerKind.ROBUST, PAPER).metrics
    pi = simulate(sc, ControllerKind.CARTESIAN_PI, PAPER).metrics
    assert not rob["diverged"] and not pi["diverged"]
    assert rob["rms_path_error_m"] < pi["rms_path_error_m"] / 100


@pytest.mark.parametrize("kind", [ControllerKind.ROBUST, ControllerKind.ADAPTIVE])
def test_practical_follows_the_paper_limacon_at_reduced_speed(kind):
    # The paper's 15 + 10 cos phi limacon asks 1.5-7.5 m/s; on 24 V drives (limacon-24v,
    # 100 Hz, from r = 1 m) the practical preset slows the path parameter instead.
    # Measured over 60-120 s: path error 7.4 mm, mean speed scale 0.175, phi_d 6.3 rad.
    res = simulate(SCENARIOS["limacon-24v"], kind, PRACTICAL)
    m = res.metrics
    assert not m["diverged"] and m["max_abs_voltage_v"] <= 24.0 + 1e-9
    assert m["rms_path_error_m"] < 0.02 and m["max_path_error_m"] < 0.05
    assert 0.1 < m["mean_speed_scale"] < 0.3  # reduced, and still moving
    assert res.path_parameter[-1] > 2 * math.pi * 0.9  # about a lap


@pytest.mark.slow
def test_jump_scenario_robust_vs_adaptive_practical():
    # The paper says the adaptive law handles the 30-35 s jump of alpha, beta better.
    # Measured here (practical preset, 1 kHz, f = 0.3): the robust law's error grows
    # ~80x during the jump (0.03 um -> ~3 um) but stays micrometres; the adaptive
    # law (normalised gradient + f_hat, docs/adaptive.md) stays micrometres too,
    # at about 2x the robust law's: a 2.5 % change of alpha, beta is inside what
    # the robust law absorbs, so the paper's claim is not reproduced.
    sc = SCENARIOS["rose-1/3-jump"].with_changes(duration_s=40.0)

    def window(res, a, b):
        sel = (res.t >= a) & (res.t < b)
        zd = res.z_d[sel]
        xd = np.column_stack((zd[:, 0] * np.cos(zd[:, 1]), zd[:, 0] * np.sin(zd[:, 1])))
        return float(np.sqrt(np.mean(np.sum((res.xy[sel] - xd) ** 2, axis=1))))

    rob = simulate(sc, ControllerKind.ROBUST, PRACTICAL)
    ada = simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL)
    assert not rob.metrics["diverged"] and not ada.metrics["diverged"]
    assert window(rob, 30, 36) > 10 * window(rob, 20, 30)  # the jump is visible
    assert window(rob, 30, 36) < 1e-4
    assert window(ada, 30, 36) < 1e-4  # both hold the reference through the jump
    assert window(ada, 30, 36) > window(rob, 30, 36)  # not the paper's claim
