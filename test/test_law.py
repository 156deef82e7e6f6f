"""Tests of omni_polar_control.core.paper.law (Eqs. 14, 20, 21, 22, 26, 33, 34)."""

import dataclasses
import math

import numpy as np
import pytest

from omni_polar_control.core import kinematics as km
from omni_polar_control.core.paper import law, law_engine

L, R = 0.23, 0.0508
KP = np.array([7.5, 6.0, 5.0])
RNG = np.random.default_rng(7)


def reference_law(z, w, zd, zdd, zddd, a, b, k1, k2, la, lb, eps, kp=KP):
    """Evaluate the law with numpy matrices from kinematics, Eq. 33 in its printed form."""
    z, w, zd, zdd, zddd = (np.asarray(v, dtype=float) for v in (z, w, zd, zdd, zddd))
    r, phi, th = z
    d = th - phi
    t = km.t_matrix(r, d, L)
    ti = km.t_inverse(r, d, L)
    ze = z - zd
    v = -kp * ze + zdd
    ws = t @ v / R
    zdot = ti @ (R * w)
    t_d = km.t_dot(r, d, zdot[0], zdot[2] - zdot[1], L)
    ti_d = km.t_inverse_dot(r, d, zdot[0], zdot[2] - zdot[1], L)
    wsd = (t_d @ v + t @ (-kp * (zdot - zdd) + zddd)) / R
    wt = w - ws
    eta = ti @ wt
    sg = np.sign(eta) if eps == 0 else np.clip(eta / eps, -1, 1)
    u = b / a * ws + wsd / a - t @ (R * ze + ti_d @ wt) / a - t @ (k1 * eta + k2 * sg)
    ad = -(la / a) * (
        R * eta @ ze + eta @ ti_d @ wt - b * eta @ ti @ ws - eta @ ti @ wsd
    )  # Eq. 33 as read in docs/theory.md
    bd = -lb * eta @ ti @ ws  # Eq. 34
    return dict(voltage=u, omega_star=ws, omega_star_dot=wsd, eta=eta, pose_error=ze,
                omega_tilde=wt, alpha_hat_dot=ad, beta_hat_dot=bd)  # fmt: skip


def random_state():
    z = np.array([RNG.uniform(0.05, 12.0), RNG.uniform(-7, 7), RNG.uniform(-7, 7)])
    zd = z + RNG.normal(0, 0.5, 3)
    return z, RNG.normal(0, 5, 3), zd, RNG.normal(0, 0.3, 3), RNG.normal(0, 0.3, 3)


KW = dict(L=L, R=R, kp=KP, k1=3.0, k2=3.0, lambda_alpha=2.0, lambda_beta=1.5)


@pytest.mark.parametrize("eps", [0.0, 0.05])
def test_adaptive_matches_matrix_implementation(eps):
    for _ in range(40):
        z, w, zd, zdd, zddd = random_state()
        a, b = RNG.uniform(0.1, 1.0), RNG.uniform(0.0, 1.0)
        got = law.adaptive_robust(z, w, zd, zdd, zddd, a, b, **KW, boundary_layer=eps)
        want = reference_law(z, w, zd, zdd, zddd, a, b, 3.0, 3.0, 2.0, 1.5, eps)
        for key, value in want.items():
            np.testing.assert_allclose(getattr(got, key), value, rtol=1e-9, atol=1e-9, err_msg=key)


def test_robust_and_kinematic_match_matrix_implementation():
    for _ in range(20):
        z, w, zd, zdd, zddd = random_state()
        got = law.robust(z, w, zd, zdd, zddd, L=L, R=R, kp=KP, k1=2.0, k2=1.0, alpha=0.3, beta=0.5)
        want = reference_law(z, w, zd, zdd, zddd, 0.3, 0.5, 2.0, 1.0, 0.0, 0.0, 0.0)
        np.testing.assert_allclose(got.voltage, want["voltage"], rtol=1e-9, atol=1e-9)
        assert got.alpha_hat_dot == 0.0 and got.beta_hat_dot == 0.0
        kin = law.kinematic(z, w, zd, zdd, zddd, L=L, R=R, kp=KP, alpha=0.4, beta=0.3)
        # U = (beta/alpha) omega* through a velocity drive.
        np.testing.assert_allclose(kin.voltage, 0.75 * want["omega_star"], rtol=1e-12)
        np.testing.assert_allclose(kin.omega_star, want["omega_star"], rtol=1e-12)


def test_law_result_is_frozen_with_arrays():
    res = law.adaptive_robust(*random_state(), 0.4, 0.4, **KW)
    assert isinstance(res.voltage, np.ndarray) and res.voltage.shape == (3,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.alpha_hat_dot = 1.0


def robot_motion(t):
    """Return the robot pose z(t) and consistent wheel speeds omega(t) = T z' / R."""
    z = np.array([1.0 + 0.3 * math.sin(t), 0.4 * t + 0.2 * math.cos(2 * t), 0.5 * math.sin(t)])
    zdot = np.array([0.3 * math.cos(t), 0.4 - 0.4 * math.sin(2 * t), 0.5 * math.cos(t)])
    return z, km.t_matrix(z[0], z[2] - z[1], L) @ zdot / R


def ref_motion(t):
    """Return z_d = [2 + 0.5 sin 0.7t, 0.3 t, 0.2 cos t] and its two derivatives."""
    zd = np.array([2 + 0.5 * math.sin(0.7 * t), 0.3 * t, 0.2 * math.cos(t)])
    zdd = np.array([0.35 * math.cos(0.7 * t), 0.3, -0.2 * math.sin(t)])
    zddd = np.array([-0.245 * math.sin(0.7 * t), 0.0, -0.2 * math.cos(t)])
    return zd, zdd, zddd


@pytest.mark.parametrize("t", [0.0, 0.9, 2.5])
def test_omega_star_dot_matches_finite_difference(t):
    def ws(tt):
        z, w = robot_motion(tt)
        return law.adaptive_robust(z, w, *ref_motion(tt), 0.4, 0.4, **KW)

    h = 1e-5
    fd = (ws(t + h).omega_star - ws(t - h).omega_star) / (2 * h)
    np.testing.assert_allclose(ws(t).omega_star_dot, fd, rtol=1e-6, atol=1e-5)


def rk4(f, x, h):
    k1 = f(x)
    k2 = f(x + 0.5 * h * k1)
    k3 = f(x + 0.5 * h * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_kinematic_law_closed_loop_on_ideal_velocity_plant():
    # Plant: omega = omega* exactly, so z' = T^-1 R omega*; expect Z_e(t) = Z_e(0) exp(-Kp t).
    def f(x):
        t, z = x[0], x[1:]
        zd, zdd, zddd = ref_motion(t)
        res = law.kinematic(z, np.zeros(3), zd, zdd, zddd, L=L, R=R, kp=KP, alpha=0.4, beta=0.4)
        return np.concatenate(
            ([1.0], km.polar_rates_from_wheel_speeds(z, res.omega_star, km.Geometry(L, R)))
        )

    z0 = np.array([1.5, 0.4, -0.3])
    x = np.concatenate(([0.0], z0))
    e0 = z0 - ref_motion(0.0)[0]
    h = 1e-3
    for _ in range(500):
        x = rk4(f, x, h)
    e = x[1:] - ref_motion(x[0])[0]
    np.testing.assert_allclose(e, e0 * np.exp(-KP * 0.5), rtol=1e-6, atol=1e-9)


def closed_loop_rhs(alpha, beta, f_dist, k1, k2, eps, lam=(0.0, 0.0)):
    """Continuous-time loop: state [t, z(3), omega(3), alpha_hat, beta_hat]."""

    def rhs(x):
        t, z, w, ah, bh = x[0], x[1:4], x[4:7], x[7], x[8]
        res = law.adaptive_robust(z, w, *ref_motion(t), ah, bh, L=L, R=R, kp=KP, k1=k1,
                                  k2=k2, lambda_alpha=lam[0], lambda_beta=lam[1],
                                  boundary_layer=eps)  # fmt: skip
        zdot = km.polar_rates_from_wheel_speeds(z, w, km.Geometry(L, R))
        wdot = alpha * res.voltage - beta * w - f_dist
        return np.concatenate(([1.0], zdot, wdot, [res.alpha_hat_dot, res.beta_hat_dot]))

    return rhs


def lyapunov(x, alpha, beta, lam=None):
    t, z, w, ah, bh = x[0], x[1:4], x[4:7], x[7], x[8]
    res = law.adaptive_robust(z, w, *ref_motion(t), ah, bh, **KW)
    v = 0.5 * res.pose_error @ res.pose_error + 0.5 * res.eta @ res.eta
    if lam:
        v += (alpha - ah) ** 2 / (2 * lam[0]) + (beta - bh) ** 2 / (2 * lam[1])
    return v


def start_state(alpha_hat, beta_hat):
    """Pose off the reference, wheel speeds 0.5 rad/s or less off omega*."""
    z0 = np.array([2.3, 0.2, 0.4])
    w_star = law.adaptive_robust(z0, np.zeros(3), *ref_motion(0.0), alpha_hat, beta_hat, **KW)
    w0 = w_star.omega_star + np.array([0.5, -0.3, 0.2])
    return np.concatenate(([0.0], z0, w0, [alpha_hat, beta_hat]))


@pytest.mark.parametrize("k2,eps", [(0.0, 0.0), (3.0, 0.02)])
def test_robust_law_v2_decreases_with_f_zero(k2, eps):
    # Eq. 20 with the true alpha, beta:
    # V2' = -Ze' Kp Ze - (beta + alpha k1) |eta|^2 - alpha k2 eta . sat(eta / eps) < 0.
    rhs = closed_loop_rhs(0.4, 0.4, 0.0, 3.0, k2, eps)
    x = start_state(0.4, 0.4)
    v = [lyapunov(x, 0.4, 0.4)]
    for _ in range(400):
        x = rk4(rhs, x, 1e-3)
        v.append(lyapunov(x, 0.4, 0.4))
    v = np.array(v)
    assert np.all(np.diff(v) < 0), "V2 must decrease at every step"
    assert v[-1] < 0.5 * v[0]


def test_eq21_eta_dynamics_with_disturbance():
    # eta' = -(beta + alpha k1) eta - R Z_e - alpha k2 sat(eta/eps) - T^-1 f  (Eq. 21),
    # Z_e' = -Kp Z_e + R eta (Eq. 22): checked by central differences along the loop.
    alpha, beta, k1, k2, eps = 0.4, 0.4, 3.0, 3.0, 0.5
    f = np.array([0.3, -0.2, 0.1])
    rhs = closed_loop_rhs(alpha, beta, f, k1, k2, eps)
    x = start_state(alpha, beta)
    for _ in range(50):
        x = rk4(rhs, x, 1e-3)
    h = 1e-5
    xp, xm = rk4(rhs, x, h), rk4(rhs, x, -h)

    def ev(xx):
        return law.adaptive_robust(xx[1:4], xx[4:7], *ref_motion(xx[0]), alpha, beta, L=L, R=R,
                                   kp=KP, k1=k1, k2=k2, lambda_alpha=0.0, lambda_beta=0.0,
                                   boundary_layer=eps)  # fmt: skip

    r0, rp, rm = ev(x), ev(xp), ev(xm)
    eta_dot = (rp.eta - rm.eta) / (2 * h)
    ze_dot = (rp.pose_error - rm.pose_error) / (2 * h)
    z = x[1:4]
    ti = km.t_inverse(z[0], z[2] - z[1], L)
    sat = np.clip(r0.eta / eps, -1, 1)
    want = -(beta + alpha * k1) * r0.eta - R * r0.pose_error - alpha * k2 * sat - ti @ f
    np.testing.assert_allclose(eta_dot, want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(ze_dot, -KP * r0.pose_error + R * r0.eta, rtol=1e-6, atol=1e-8)


def test_adaptive_law_v3_derivative_is_negative_definite_part_only():
    # At any state with alpha_hat != 0 (f = 0, k2 = 0) the adaptation cancels the alpha~, beta~
    # terms of V3' exactly: V3' = -Ze' Kp Ze - (beta + alpha k1) |eta|^2, whatever the estimates.
    lam = (2.0, 1.5)
    rhs = closed_loop_rhs(0.4, 0.4, 0.0, 3.0, 0.0, 0.0, lam)
    for _ in range(10):
        x = start_state(0.6, 0.3)
        x[1:4] += RNG.normal(0, 0.2, 3)
        x[4:7] += RNG.normal(0, 2.0, 3)
        x[7], x[8] = RNG.uniform(0.1, 2.0), RNG.uniform(0.0, 2.0)
        d, h = rhs(x), 1e-7
        v_dot = (lyapunov(x + h * d, 0.4, 0.4, lam) - lyapunov(x - h * d, 0.4, 0.4, lam)) / (2 * h)
        res = law.adaptive_robust(x[1:4], x[4:7], *ref_motion(x[0]), x[7], x[8], **KW)
        want = -res.pose_error @ (KP * res.pose_error) - (0.4 + 0.4 * 3.0) * res.eta @ res.eta
        assert v_dot == pytest.approx(want, rel=1e-5, abs=1e-7)


def test_adaptive_law_v3_decreases_in_continuous_time():
    # Wrong initial estimates (0.6, 0.3 for true 0.4, 0.4), f = 0, near the reference with
    # omega = omega*: V3 = V2 + a~^2/(2 la) + b~^2/(2 lb) decreases along an RK4 solution.
    # (From states far from omega* alpha_hat can reach 0 in finite time even in continuous
    # time -- alpha_hat^2 moves at a finite rate -- which is why the practical preset projects.)
    lam = (2.0, 1.5)
    rhs = closed_loop_rhs(0.4, 0.4, 0.0, 3.0, 0.0, 0.0, lam)
    z0 = ref_motion(0.0)[0] + np.array([0.05, 0.02, -0.03])
    w0 = law.adaptive_robust(z0, np.zeros(3), *ref_motion(0.0), 0.6, 0.3, **KW).omega_star
    x = np.concatenate(([0.0], z0, w0, [0.6, 0.3]))
    v = [lyapunov(x, 0.4, 0.4, lam)]
    for _ in range(1000):
        x = rk4(rhs, x, 5e-4)
        v.append(lyapunov(x, 0.4, 0.4, lam))
    assert np.all(np.diff(v) < 0)
    assert v[-1] < 0.9 * v[0]
    assert x[7] != 0.6  # the estimates moved


def test_boundary_layer_zero_is_sgn_and_sgn_zero_is_zero():
    z, w, zd, zdd, zddd = random_state()
    exact = law.adaptive_robust(z, w, zd, zdd, zddd, 0.4, 0.4, **KW, boundary_layer=0.0)
    tiny = law.adaptive_robust(z, w, zd, zdd, zddd, 0.4, 0.4, **KW, boundary_layer=1e-300)
    wide = law.adaptive_robust(z, w, zd, zdd, zddd, 0.4, 0.4, **KW, boundary_layer=1e6)
    assert np.min(np.abs(exact.eta)) > 1e-200  # so sat(eta/1e-300) = sgn(eta)
    np.testing.assert_array_equal(exact.voltage, tiny.voltage)
    assert not np.allclose(exact.voltage, wide.voltage)
    # omega = omega* gives eta = 0 exactly, and sgn(0) = 0: U is then the k2 = 0 voltage.
    w_star = law.adaptive_robust(z, w, zd, zdd, zddd, 0.4, 0.4, **KW).omega_star
    on = law.adaptive_robust(z, w_star, zd, zdd, zddd, 0.4, 0.4, **KW)
    kw0 = dict(KW, k2=0.0)
    off = law.adaptive_robust(z, w_star, zd, zdd, zddd, 0.4, 0.4, **kw0)
    assert np.max(np.abs(on.eta)) < 1e-12
    np.testing.assert_allclose(on.voltage, off.voltage, atol=1e-6 * np.max(np.abs(off.voltage)))


def test_singular_state_gives_non_finite_not_exception():
    # The law never raises: r = 0 without a guard, alpha_hat = 0 give non-finite numbers.
    args = ([0.0, 0.1, 0.2], [1.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0] * 3, [0.0] * 3)
    res = law.adaptive_robust(*args, 0.4, 0.4, **KW)
    assert not np.all(np.isfinite(res.voltage))
    res = law.adaptive_robust([1.0, 0, 0], *args[1:], 0.0, 0.4, **KW)
    assert not np.all(np.isfinite(res.voltage))


@pytest.mark.parametrize("r", [0.0, 1e-9, 0.01])
def test_small_r_guard_gives_finite_output(r):
    args = ([r, 0.1, 0.2], [1.0, -2.0, 3.0], [0.2, 0.0, 1.5], [0.0, 0.1, 0.0], [0.0] * 3)
    res = law_engine.evaluate(*args, 0.4, 0.4, **KW, r_min=0.05)
    for f in dataclasses.fields(res):
        assert np.all(np.isfinite(getattr(res, f.name))), f.name
    # Inside the guard r enters only through Z_e[0]: move r_d with r and nothing changes.
    zd2 = [0.2 + 0.03 - r, 0.0, 1.5]
    res2 = law_engine.evaluate([0.03, 0.1, 0.2], args[1], zd2, *args[3:], 0.4, 0.4, **KW,
                               r_min=0.05)
    np.testing.assert_allclose(res2.voltage, res.voltage, rtol=1e-12)
    np.testing.assert_allclose(res2.eta, res.eta, atol=1e-12)
    # Outside it the guard does nothing.
    far = law_engine.evaluate([0.3, 0.1, 0.2], *args[1:], 0.4, 0.4, **KW, r_min=0.05)
    plain = law_engine.evaluate([0.3, 0.1, 0.2], *args[1:], 0.4, 0.4, **KW)
    np.testing.assert_array_equal(far.voltage, plain.voltage)


def test_omega_star_limit_scales_uniformly():
    z, w, zd, zdd, zddd = random_state()
    free = law_engine.evaluate(z, w, zd, zdd, zddd, 0.4, 0.4, **KW)
    m = np.max(np.abs(free.omega_star))
    lim = law_engine.evaluate(z, w, zd, zdd, zddd, 0.4, 0.4, **KW, omega_star_limit=0.5 * m)
    assert lim.omega_star_scale == pytest.approx(0.5)
    np.testing.assert_allclose(lim.omega_star, 0.5 * free.omega_star, rtol=1e-12)
    assert np.max(np.abs(lim.omega_star)) == pytest.approx(0.5 * m)
    assert lim.omega_star_unlimited_max == pytest.approx(m)
