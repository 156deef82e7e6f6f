"""Tests of the adaptive law's practical form (sampling remedies; numbers in docs/adaptive.md)."""

import dataclasses
import math
from dataclasses import replace

import numpy as np
import pytest

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.paper import law_engine
from omni_polar_control.core.paper.adaptation import (
    Estimates,
    adaptation_update,
    discrete_rule,
    gradient_rule,
    regressors,
)
from omni_polar_control.core.paper.adaptation_options import (
    AdaptationRule,
    EstimateWindup,
    Leakage,
)
from omni_polar_control.plants.motor import MotorParams
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate

PRACTICAL = ControllerConfig.preset(Preset.PRACTICAL)
#: PRACTICAL as it was before the sampled-adaptation remedies (the PI baseline is defined with it).
OLD = ControllerConfig.preset(Preset.PRACTICAL, normalisation=0.0, lambda_beta=2.0,
                              lambda_f=0.0, adaptation_error_limit=None,
                              speed_scale_time_constant=0.0, speed_voltage_margin=1.0)
REAL = SimOptions(real_encoders=True, delay_steps=1)
KW = dict(L=0.23, R=0.0508, kp=(7.5, 7.5, 7.5), k1=3.0, k2=3.0, boundary_layer=0.05)


def law_result(eta_scale=1.0, f_hat=0.0):
    """Return an evaluation with a sizeable eta: robot 2 cm off, wheels 0.5 rad/s off."""
    z, zd = [0.3, 0.2, 1.6], [0.32, 0.21, math.pi / 2]
    w = np.array([2.0, -1.0, 0.5]) * eta_scale
    res = law_engine.evaluate(z, w, zd, [0.01, 0.3, 0.0], [0.0, 0.0, 0.0], 0.4, 0.4,
                       lambda_alpha=2.0, lambda_beta=2.0, f_hat=f_hat, **KW)  # fmt: skip
    return res


def cfg(**kw):
    base = dict(normalisation=0.0, lambda_beta=2.0, lambda_f=2.0, adaptation_error_limit=None)
    base.update(kw)
    return ControllerConfig.preset(Preset.PRACTICAL, **base)


# ---------------------------------------------------------------- the update, piece by piece


def test_f_hat_enters_u_and_its_rate_opposes_eta_theta():
    # f_hat adds f_hat / alpha_hat to every wheel's U: 0.3 / 0.4 = 0.75 V.
    a, b = law_result(), law_result(f_hat=0.3)
    np.testing.assert_allclose(b.voltage - a.voltage, 0.75, rtol=1e-12)
    c = cfg()
    _ad, _bd, fd = gradient_rule(c, Estimates(0.4, 0.4), a, 0.01)
    # f_hat' = -lambda_f eta_theta / L (T^-1 1 = (0, 0, 1/L)).
    assert fd == pytest.approx(-2.0 * a.eta[2] / 0.23)
    g = regressors(c, Estimates(0.4, 0.4), a)
    # Gradient form theta_i' = lambda_i g_i^T eta reproduces Eqs. 33, 34.
    assert 2.0 * np.dot(g[0], a.eta) == pytest.approx(a.alpha_hat_dot, rel=1e-12)
    assert 2.0 * np.dot(g[1], a.eta) == pytest.approx(a.beta_hat_dot, rel=1e-12)


def test_discrete_rule_is_the_gradient_for_small_steps_and_never_overshoots():
    res, c = law_result(), cfg()
    est = Estimates(0.4, 0.4)
    grad = np.array(gradient_rule(c, est, res, 0.0))
    np.testing.assert_allclose(discrete_rule(c, est, res, 0.0), grad, rtol=1e-12)
    np.testing.assert_allclose(discrete_rule(c, est, res, 1e-5), grad, rtol=1e-3)
    # Implicit step: the step d solves d = Lambda dt G^T (eta - dt G d), so the "posterior"
    # error eta - dt G d is never of the opposite sign to the gradient's (no overshoot) and
    # each step is shorter than the explicit Euler one.
    dt = 0.5
    d = dt * np.array(discrete_rule(c, est, res, dt))
    g = np.array(regressors(c, est, res)).T  # columns g_i
    post = res.eta - dt * g @ d
    lam = np.array([2.0, 2.0, 2.0])
    np.testing.assert_allclose(d, lam * dt * (g.T @ post), rtol=1e-9, atol=1e-12)
    assert np.linalg.norm(d) < np.linalg.norm(dt * grad)


def test_dead_zone_normalisation_and_leakage():
    res, est = law_result(), Estimates(0.5, 0.3, 0.1)
    # A short step keeps the unnormalised update inside the projection box.
    base, _ = adaptation_update(cfg(), est, res, 1e-5)
    # Dead zone wider than max |eta|: nothing moves.
    held, _ = adaptation_update(cfg(dead_zone=1e3), est, res, 0.01)
    assert held == est
    # Normalisation divides every rate by the same 1 + mu sum |g|^2 > 1.
    norm, _ = adaptation_update(cfg(normalisation=1.0), est, res, 1e-5)
    k = [(n - e) / (b - e) for n, b, e in zip((norm.alpha, norm.beta, norm.f),
                                                (base.alpha, base.beta, base.f),
                                                (est.alpha, est.beta, est.f))]  # fmt: skip
    assert 0 < k[0] < 1 and k[0] == pytest.approx(k[1]) == pytest.approx(k[2])
    # sigma-modification with no adaptation signal (huge dead zone): leak to (0.4, 0.4, 0).
    c = cfg(dead_zone=1e3, leakage=Leakage.SIGMA, leakage_gain=1.0)
    leak, _ = adaptation_update(c, est, res, 0.01)
    assert leak.alpha == pytest.approx(0.5 - 0.01 * 0.1)
    assert leak.beta == pytest.approx(0.3 + 0.01 * 0.1)
    assert leak.f == pytest.approx(0.1 - 0.01 * 0.1)
    # e-modification scales the leak with |eta|: none when eta = 0.
    zero = replace(res, eta=np.zeros(3))
    c = cfg(leakage=Leakage.E_MODIFICATION, leakage_gain=1.0)
    assert adaptation_update(c, est, zero, 1e-5)[0] == adaptation_update(cfg(), est, zero, 1e-5)[0]
    # ... and a leak towards nominal when eta is not (alpha_hat 0.5 > 0.4 leaks down).
    plain = adaptation_update(cfg(), est, res, 1e-5)[0]
    assert adaptation_update(c, est, res, 1e-5)[0].alpha < plain.alpha


def test_windup_modes_and_error_gate():
    res, est = law_result(), Estimates(0.4, 0.4, 0.0)
    free, _ = adaptation_update(cfg(), est, res, 0.01, 1.0)
    frozen, _ = adaptation_update(cfg(), est, res, 0.01, 0.5)
    assert frozen == est and free != est
    half, _ = adaptation_update(cfg(estimate_windup=EstimateWindup.SCALE), est, res, 0.01, 0.5)
    assert half.beta - est.beta == pytest.approx(0.5 * (free.beta - est.beta))
    # The robot is ~2.3 cm from the reference: a 1 cm gate holds the estimates.
    assert 0.01 < res.position_error_norm < 0.05
    assert adaptation_update(cfg(adaptation_error_limit=0.01), est, res, 0.01)[0] == est
    assert adaptation_update(cfg(adaptation_error_limit=0.05), est, res, 0.01)[0] == free


def test_f_hat_is_projected_and_published():
    res = law_result(eta_scale=50.0)
    c = cfg(lambda_f=1e6, f_min=-0.5, f_max=0.5)
    est, _ = adaptation_update(c, Estimates(0.4, 0.4, 0.0), res, 0.01)
    assert est.f in (-0.5, 0.5)
    from omni_polar_control.core.controllers import make_controller

    assert set(make_controller(ControllerKind.ADAPTIVE, PRACTICAL).estimates()) == {
        "alpha_hat", "beta_hat", "f_hat"}
    assert "f_hat" not in make_controller(ControllerKind.ADAPTIVE, OLD).estimates()


# ---------------------------------------------------------------- closed loop


def test_paper_preset_still_diverges_at_100_hz():
    # docs/theory.md, Eq. 33: at 100 Hz the printed law leaves even exact initial estimates; with
    # k2 = 3 and f = 0.3 alpha_hat drifts through zero. Measured: alpha_hat min -7.7 in 20 s;
    # the robust law (Eq. 20) on the same run: 5 um.
    sc = SCENARIOS["payload"].with_changes(plant=MotorParams(0.4, 0.4), duration_s=20.0,
                                           voltage_limit=None, settle_time_s=5.0)
    paper = ControllerConfig.preset(Preset.PAPER)
    ada = simulate(sc, ControllerKind.ADAPTIVE, paper).metrics
    rob = simulate(sc, ControllerKind.ROBUST, paper).metrics
    assert ada["diverged"] and ada["alpha_hat_min"] < 0
    assert not rob["diverged"] and rob["rms_position_error_m"] < 1e-4


@pytest.mark.parametrize("rate", [100.0, 200.0, 500.0, 1000.0])
def test_practical_survives_rates_and_initial_errors(rate):
    # limacon-x10-payload (the hardest runnable case: 24 V saturates ~30 % of the time),
    # 10 s; initial estimates +-50 % of the true 0.25, 0.3. Measured worst path error over
    # 5-10 s at these rates: < 3 mm; the estimates stay inside the projection box.
    sc = SCENARIOS["limacon-x10-payload"].with_changes(rate_hz=rate, duration_s=10.0,
                                                       settle_time_s=5.0)
    for fa, fb in ((1.5, 1.5), (0.5, 0.5), (1.5, 0.5), (0.5, 1.5)):
        c = replace(PRACTICAL, alpha_hat_initial=0.25 * fa, beta_hat_initial=0.3 * fb)
        res = simulate(sc, ControllerKind.ADAPTIVE, c)
        m = res.metrics
        assert not m["diverged"], (rate, fa, fb)
        assert m["rms_path_error_m"] < 0.01, (rate, fa, fb, m["rms_path_error_m"])
        assert c.alpha_min <= m["alpha_hat_min"] and m["alpha_hat_max"] <= c.alpha_max
        b = res.estimates["beta_hat"]
        assert np.all((c.beta_min <= b) & (b <= c.beta_max))


def test_payload_adaptive_twice_as_good_as_robust_with_real_sensing():
    # payload, 100 Hz, real encoders (r_g = 20, starting mid-count) + one-sample delay,
    # errors over 20-100 s. Ground truth: adaptive 0.0871 mm, robust 0.184 mm (2.11x);
    # measured (controller-visible) 0.0861 vs 0.183 mm (2.13x); heading 1.8e-5 vs 3.7e-3 rad.
    # Encoders starting exactly on a count edge (the worst case, encoder_phase = 0) bias
    # every reading by -1/2 count and dead reckoning turns the path: ground truth 0.522 vs
    # 0.365 mm, drift no controller removes; the measured pose keeps 0.0858 vs 0.183 mm.
    sc = SCENARIOS["payload"]
    ada = simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL, REAL).metrics
    rob = simulate(sc, ControllerKind.ROBUST, PRACTICAL, REAL).metrics
    assert not ada["diverged"]
    assert rob["rms_position_error_m"] > 2.0 * ada["rms_position_error_m"]
    assert rob["rms_position_error_measured_m"] > 2.0 * ada["rms_position_error_measured_m"]
    assert rob["rms_heading_error_rad"] > 20 * ada["rms_heading_error_rad"]
    edge = dataclasses.replace(REAL, encoder_phase=0.0)
    ada = simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL, edge).metrics
    rob = simulate(sc, ControllerKind.ROBUST, PRACTICAL, edge).metrics
    assert rob["rms_position_error_measured_m"] > 2.0 * ada["rms_position_error_measured_m"]
    assert ada["rms_position_error_m"] > 3.0 * ada["rms_position_error_measured_m"]  # drift


@pytest.mark.parametrize("name", ["limacon-x10", "limacon-x10-payload"])
def test_limacon_x10_adaptive_three_times_better_than_pi(name):
    # Measured path errors (10-30 s): x10 0.10 vs 4.3 mm; x10-payload 0.74 vs 5.6 mm. The
    # adaptive law also keeps a higher mean speed scale (0.96 / 0.86 vs 0.81 / 0.74), so it
    # does not win by crawling.
    sc = SCENARIOS[name]
    ada = simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL).metrics
    pi = simulate(sc, ControllerKind.CARTESIAN_PI, OLD).metrics
    assert not ada["diverged"] and ada["max_path_error_m"] < 0.02
    assert pi["rms_path_error_m"] > 3.0 * ada["rms_path_error_m"]
    assert ada["mean_speed_scale"] > pi["mean_speed_scale"]


def test_estimates_converge_towards_true_values_when_excited():
    # limacon-x10-payload excites alpha (large omega*' in the fast turns): from the nominal
    # 0.4, 0.4 alpha_hat ends at 0.27 (true 0.25), beta_hat at 0.34 (true 0.3); f_hat is
    # small because the heading error there is small.
    res = simulate(SCENARIOS["limacon-x10-payload"], ControllerKind.ADAPTIVE, PRACTICAL)
    a, b = res.estimates["alpha_hat"][-1], res.estimates["beta_hat"][-1]
    assert abs(a - 0.25) < 0.05 < abs(0.4 - 0.25)
    assert abs(b - 0.3) < abs(0.4 - 0.3)
    assert PRACTICAL.adaptation_rule is AdaptationRule.GRADIENT


def test_reset_keeps_learned_estimates_only_when_asked():
    from omni_polar_control.core.controllers import make_controller
    from omni_polar_control.core.types import Measurement

    # 10 s of `payload` (true alpha 0.25, beta 0.3; estimates start at 0.4, 0.4): they move.
    sc = SCENARIOS["payload"].with_changes(duration_s=10.0)
    ctl = make_controller(ControllerKind.ADAPTIVE, PRACTICAL)
    simulate(sc, ControllerKind.ADAPTIVE, PRACTICAL, controller=ctl)
    learned = ctl.estimates()
    assert abs(learned["alpha_hat"] - 0.4) > 1e-3 or abs(learned["beta_hat"] - 0.4) > 1e-3
    meas = Measurement(20.0, np.array([0.5, 0.1, 1.0]), np.zeros(3))
    ctl.reset(meas, keep_estimates=True)  # inputs came back after a hold: same motors
    assert ctl.estimates() == learned
    ctl.reset(meas)  # a fresh start
    assert ctl.estimates() == {"alpha_hat": 0.4, "beta_hat": 0.4, "f_hat": 0.0}


def test_pi_integrators_reset_even_when_estimates_are_kept():
    from omni_polar_control.core.controllers import make_controller
    from omni_polar_control.core.types import Measurement

    sc = SCENARIOS["payload"].with_changes(duration_s=3.0)
    ctl = make_controller(ControllerKind.CARTESIAN_PI, PRACTICAL)
    simulate(sc, ControllerKind.CARTESIAN_PI, PRACTICAL, controller=ctl)
    assert any(v != 0.0 for v in ctl._int_w)  # it integrated something
    ctl.reset(Measurement(5.0, np.array([0.5, 0.1, 1.0]), np.zeros(3)), keep_estimates=True)
    assert ctl._int_e == (0.0, 0.0, 0.0) and ctl._int_w == (0.0, 0.0, 0.0)
