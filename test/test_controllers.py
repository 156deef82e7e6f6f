"""Tests of omni_polar_control.core.controllers, presets, limits and adaptation."""

import itertools
import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from omni_polar_control.core import kinematics as km
from omni_polar_control.core.control.limits import quintic_weight, soft_start
from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
    robustness_check,
)
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.paper import law
from omni_polar_control.core.platform.config import PlatformLawConfig
from omni_polar_control.core.types import LimitFlags, Measurement, ReferenceKind, ReferenceSample

PAPER = ControllerConfig.preset(Preset.PAPER)
PRACTICAL = ControllerConfig.preset(Preset.PRACTICAL)
POLAR_KINDS = (ControllerKind.KINEMATIC, ControllerKind.ROBUST, ControllerKind.ADAPTIVE)
ALL_KINDS = tuple(ControllerKind)


def meas(z, omega=(0.0, 0.0, 0.0), t=0.0):
    return Measurement(t, np.asarray(z, dtype=float), np.asarray(omega, dtype=float))


def ref(z_d, z_d_dot=(0.0, 0.0, 0.0), z_d_ddot=(0.0, 0.0, 0.0), t=0.0, **kw):
    arr = [np.asarray(v, dtype=float) for v in (z_d, z_d_dot, z_d_ddot)]
    return ReferenceSample(t, *arr, **kw)


# ---------------------------------------------------------------- configuration


def test_paper_preset_is_the_printed_law_unlimited():
    c = PAPER
    assert c.kp == (7.5, 7.5, 7.5) and (c.k1, c.k2) == (3.0, 3.0)
    assert (c.lambda_alpha, c.lambda_beta, c.alpha_nominal, c.beta_nominal) == (2, 2, 0.4, 0.4)
    assert c.voltage_limit_value == math.inf and c.omega_star_limit_value == math.inf
    assert c.boundary_layer == 0.0 and c.r_min == 0.0 and c.soft_start_time_s == 0.0
    assert not c.projection and not c.anti_windup
    assert (c.geometry.L, c.geometry.R) == (0.23, 0.0508)


def test_practical_preset_switches_everything_on():
    c = PRACTICAL
    assert c.voltage_limit == 24.0 and c.omega_star_limit > 0 and c.boundary_layer > 0
    assert c.projection and c.anti_windup and c.soft_start_time_s > 0 and c.r_min > 0
    assert 0 < c.alpha_min < c.alpha_nominal < c.alpha_max
    # Same gains as the paper: only the practical switches differ.
    assert (c.kp, c.k1, c.k2, c.lambda_alpha) == (PAPER.kp, PAPER.k1, PAPER.k2, 2.0)
    assert c.preset_name is Preset.PRACTICAL


def test_preset_overrides_and_unknown_field():
    c = ControllerConfig.preset(Preset.PRACTICAL, voltage_limit=12.0, kp=(1.0, 2.0, 3.0))
    assert c.voltage_limit == 12.0 and c.kp == (1.0, 2.0, 3.0)
    with pytest.raises(ParameterError, match="volt_limit"):
        ControllerConfig.preset(Preset.PAPER, volt_limit=3.0)
    with pytest.raises(ParameterError, match="preset"):
        ControllerConfig.preset("paper")


@pytest.mark.parametrize(
    "field,value,pattern",
    [
        ("kp", (7.5, -1.0, 7.5), r"kp\[1\] must be > 0.*-1\.0"),
        ("kp", (7.5, 7.5), r"kp must have 3 values"),
        ("k2", float("nan"), r"k2 must be finite"),
        ("k1", -3.0, r"k1 must be >= 0.*-3\.0"),
        ("alpha_nominal", 0.0, r"alpha_nominal must be > 0"),
        ("voltage_limit", -24.0, r"voltage_limit must be > 0.*-24\.0"),
        ("omega_star_limit", float("nan"), r"omega_star_limit"),
        ("boundary_layer", -0.1, r"boundary_layer"),
        ("alpha_min", 0.0, r"alpha_min must be > 0"),
        ("beta_max", -1.0, r"beta_max must be >= 0"),
        ("soft_start_time_s", -1.0, r"soft_start_time_s"),
        ("r_min", -0.01, r"r_min"),
        ("pi_kwi", -10.0, r"pi_kwi"),
        ("alpha_hat_initial", 100.0, r"alpha_hat_initial must be <= 4\.0.*100"),
        ("projection", "yes", r"projection must be a bool"),
    ],
)
def test_validation_names_field_and_value(field, value, pattern):
    with pytest.raises(ParameterError, match=pattern):
        ControllerConfig.preset(Preset.PRACTICAL, **{field: value})


def test_unlimited_is_inf_only():
    c = ControllerConfig.preset(Preset.PAPER)
    assert c.voltage_limit == math.inf and c.omega_star_limit == math.inf
    c = ControllerConfig.preset(Preset.PAPER, voltage_limit=math.inf, omega_star_limit=math.inf)
    assert c.voltage_limit_value == math.inf
    for name in ("voltage_limit", "omega_star_limit"):
        with pytest.raises(ParameterError, match=rf"{name} must be a number \(inf = unlimited\)"):
            ControllerConfig.preset(Preset.PAPER, **{name: None})


# ---------------------------------------------------------------- robustness check


def brute_force_k_max(f, r, length=0.23, n=721):
    # max over delta grid and the 8 sign patterns of ||T^-1 f||_inf.
    best = 0.0
    for d in np.linspace(-math.pi, math.pi, n):
        ti = km.t_inverse(r, d, length)
        for signs in itertools.product((-1, 1), repeat=3):
            best = max(best, float(np.max(np.abs(ti @ (f * np.array(signs))))))
    return best


@pytest.mark.parametrize("r,expected", [(1.0, 3.26), (0.2, 5.0), (0.01, 100.0)])
def test_robustness_values_of_equations_md(r, expected):
    rep = robustness_check(PAPER, 0.3, r)
    # theta row: 3 * 0.3 / (3 * 0.23) / 0.4 = 3.26; phi row: 4 * 0.3 / (3 r) / 0.4 = 1 / r.
    assert rep.k_required == pytest.approx(expected, rel=2e-3)
    assert rep.k_max == pytest.approx(brute_force_k_max(0.3, r), rel=1e-6)
    assert not rep.satisfied and rep.k2 == 3.0
    assert rep.r_holds_from == math.inf  # the theta row alone needs 3.26 > 3
    assert rep.worst_row == (2 if r == 1.0 else 1)


def test_theta_row_alone_and_when_condition_holds():
    # Equal f_i = 0.3: T^-1 f = [0, 0, f / L] at every r -> 0.3 / 0.23 / 0.4 = 3.26.
    f = np.full(3, 0.3)
    for r, d in [(1.0, 0.3), (0.05, 2.0)]:
        kmax = np.max(np.abs(km.t_inverse(r, d, 0.23) @ f))
        assert kmax / 0.4 == pytest.approx(3.2609, rel=1e-4)
    cfg = ControllerConfig.preset(Preset.PAPER, k2=6.0)
    rep = robustness_check(cfg, 0.3, 0.2)
    # phi row: 4 * 0.3 / (3 r 0.4) <= 6  <=>  r >= 1/6 m.
    assert rep.satisfied and rep.r_holds_from == pytest.approx(1 / 6)
    assert not robustness_check(cfg, 0.3, 0.1).satisfied
    with pytest.warns(RuntimeWarning, match="k2 = 3.0"):
        robustness_check(PAPER, 0.3, 0.2, warn=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        robustness_check(cfg, 0.3, 0.2, warn=True)


# ---------------------------------------------------------------- the paper preset is the law


def test_paper_controllers_equal_the_law():
    z, w = [1.3, 0.4, 1.2], [3.0, -2.0, 1.5]
    r = ref([1.2, 0.35, math.pi / 2], [0.01, 0.05, 0.0], [0.0, 0.001, 0.0])
    kw = dict(L=0.23, R=0.0508, kp=(7.5, 7.5, 7.5))
    args = (z, w, r.z_d, r.z_d_dot, r.z_d_ddot)
    out = make_controller(ControllerKind.ROBUST, PAPER).step(meas(z, w), r, 0.01)
    want = law.robust(*args, **kw, k1=3.0, k2=3.0, alpha=0.4, beta=0.4)
    np.testing.assert_array_equal(out.voltage, want.voltage)
    np.testing.assert_array_equal(out.eta, want.eta)
    assert out.flags == LimitFlags.NONE and out.speed_scale == 1.0
    out = make_controller(ControllerKind.KINEMATIC, PAPER).step(meas(z, w), r, 0.01)
    np.testing.assert_allclose(out.voltage, 1.0 * want.omega_star)  # beta/alpha = 1
    ctl = make_controller(ControllerKind.ADAPTIVE, PAPER)
    out = ctl.step(meas(z, w), r, 0.01)
    want = law.adaptive_robust(*args, 0.4, 0.4, **kw, k1=3.0, k2=3.0, lambda_alpha=2.0,
                               lambda_beta=2.0)  # fmt: skip
    np.testing.assert_array_equal(out.voltage, want.voltage)
    # Explicit Euler; the published estimates are those for the next period.
    assert out.estimates["alpha_hat"] == pytest.approx(0.4 + 0.01 * want.alpha_hat_dot)
    assert out.estimates["beta_hat"] == pytest.approx(0.4 + 0.01 * want.beta_hat_dot)


def test_paper_adaptive_blows_up_on_rose_start_but_projection_holds():
    # docs/theory.md, Eq. 33: from [1,0,0] against [11, 0, pi/2] the printed adaptation runs away.
    m, r = meas([1.0, 0.0, 0.0]), ref([11.0, 0.0, math.pi / 2], [0.0, 0.05, 0.0])
    out = make_controller(ControllerKind.ADAPTIVE, PAPER).step(m, r, 0.001)
    assert abs(out.estimates["alpha_hat"] - 0.4) > 10
    cfg = ControllerConfig.preset(Preset.PAPER, projection=True, alpha_min=0.1, alpha_max=1.0,
                                  beta_min=0.1, beta_max=1.0)  # fmt: skip
    out = make_controller(ControllerKind.ADAPTIVE, cfg).step(m, r, 0.001)
    assert 0.1 <= out.estimates["alpha_hat"] <= 1.0 and 0.1 <= out.estimates["beta_hat"] <= 1.0
    assert out.flags & LimitFlags.ALPHA_PROJECTED and out.flags & LimitFlags.BETA_PROJECTED


# ---------------------------------------------------------------- limits


def test_voltage_limit_scales_uniformly_and_sets_speed_scale():
    cfg = ControllerConfig.preset(Preset.PAPER, voltage_limit=24.0)
    m, r = meas([1.0, 0.0, 0.0]), ref([1.5, 0.3, 0.2])
    free = make_controller(ControllerKind.ROBUST, PAPER).step(m, r, 0.01)
    out = make_controller(ControllerKind.ROBUST, cfg).step(m, r, 0.01)
    peak = np.max(np.abs(free.voltage))
    assert peak > 24
    np.testing.assert_allclose(out.voltage, free.voltage * 24 / peak)
    assert out.flags & LimitFlags.VOLTAGE_SATURATED
    assert out.speed_scale == pytest.approx(24 / peak)


def test_anti_windup_freezes_adaptation_while_saturated():
    m, r = meas([1.0, 0.0, 0.0], [1.0, 0.5, -0.2]), ref([1.5, 0.3, 0.2])
    for aw, moves in ((True, False), (False, True)):
        cfg = ControllerConfig.preset(Preset.PAPER, voltage_limit=1.0, anti_windup=aw)
        out = make_controller(ControllerKind.ADAPTIVE, cfg).step(m, r, 0.01)
        assert out.flags & LimitFlags.VOLTAGE_SATURATED
        assert (out.estimates["alpha_hat"] != 0.4) is moves


def test_omega_star_limit_tracking_flags_infeasible_keeps_reference():
    cfg = ControllerConfig.preset(Preset.PAPER, omega_star_limit=20.0)
    # Feed-forward alone: r_d phi_d' = 10 * 0.5 = 5 m/s, far beyond 20 rad/s * 0.0508 m.
    r = ref([10.0, 0.0, 0.0], [0.0, 0.5, 0.0])
    m = meas([10.0, 0.0, 0.0])
    for kind in ALL_KINDS:
        out = make_controller(kind, cfg).step(m, r, 0.01)
        assert np.max(np.abs(out.omega_star)) == pytest.approx(20.0), kind
        assert out.flags & LimitFlags.OMEGA_STAR_LIMITED
        assert out.speed_scale < 1.0
        np.testing.assert_allclose(out.pose_error, [0.0, 0.0, 0.0])  # reference kept
        if kind is not ControllerKind.CARTESIAN_PI:
            assert out.flags & LimitFlags.REFERENCE_INFEASIBLE, kind
    # Path following: the same numbers slow the path instead of flagging it infeasible.
    pf = ref([10.0, 0.0, 0.0], [0.0, 0.5, 0.0], kind=ReferenceKind.PATH_FOLLOWING)
    out = make_controller(ControllerKind.ROBUST, cfg).step(m, pf, 0.01)
    assert not out.flags & LimitFlags.REFERENCE_INFEASIBLE
    # omega* was scaled by 20 / max|omega*|: that is the fraction the path may keep.
    free = make_controller(ControllerKind.ROBUST, PAPER).step(m, pf, 0.01)
    assert out.speed_scale == pytest.approx(20.0 / np.max(np.abs(free.omega_star)))
    # A reference that says it is infeasible is flagged as such.
    out = make_controller(ControllerKind.ROBUST, PAPER).step(m, ref([1, 0, 0], feasible=False), 0)
    assert out.flags & LimitFlags.REFERENCE_INFEASIBLE


# ---------------------------------------------------------------- soft start


def test_quintic_weight_and_its_derivatives():
    assert quintic_weight(-1.0) == (0.0, 0.0, 0.0) and quintic_weight(2.0) == (1.0, 0.0, 0.0)
    assert quintic_weight(0.5)[0] == pytest.approx(0.5)
    h = 1e-6
    for s in (0.1, 0.37, 0.8):
        w, dw, ddw = quintic_weight(s)
        assert dw == pytest.approx((quintic_weight(s + h)[0] - quintic_weight(s - h)[0]) / 2 / h)
        assert ddw == pytest.approx(
            (quintic_weight(s + h)[1] - quintic_weight(s - h)[1]) / 2 / h, rel=1e-6
        )


def test_soft_start_blend_is_consistent():
    z0 = np.array([0.01, 0.0, 0.0])

    def real(t):
        return ref([0.3 + 0.1 * t, 0.2 * t, math.pi / 2], [0.1, 0.2, 0.0], [0.0, 0.0, 0.0], t=t)

    h = 1e-6
    for t in (0.3, 1.0, 1.7):
        b, active = soft_start(real(t), z0, t, 2.0)
        bp, _ = soft_start(real(t + h), z0, t + h, 2.0)
        bm, _ = soft_start(real(t - h), z0, t - h, 2.0)
        assert active
        np.testing.assert_allclose(b.z_d_dot, (bp.z_d - bm.z_d) / (2 * h), rtol=1e-6, atol=1e-8)
        np.testing.assert_allclose(b.z_d_ddot, (bp.z_d_dot - bm.z_d_dot) / (2 * h), atol=1e-6)
    b, active = soft_start(real(2.5), z0, 2.5, 2.0)
    assert not active and b is not None
    np.testing.assert_array_equal(b.z_d, real(2.5).z_d)


def test_soft_start_begins_at_measured_pose():
    # The platform law stretches its soft start for a long way (10 m here): not with
    # blend rates of 100 m/s and 100 rad/s (15/8 * 10 m / 100 m/s = 0.19 s < 2 s).
    cfg = ControllerConfig.preset(Preset.PRACTICAL, soft_start_time_s=2.0,
                                  platform=PlatformLawConfig(soft_start_speed=100.0,
                                                             soft_start_yaw_rate=100.0))
    for kind in ALL_KINDS:
        ctl = make_controller(kind, cfg)
        m0 = meas([1.0, 0.0, 0.0], t=5.0)
        ctl.reset(m0)
        out = ctl.step(m0, ref([11.0, 0.0, math.pi / 2], [0.0, 0.05, 0.0], t=5.0), 0.01)
        np.testing.assert_allclose(out.pose_error, 0.0, atol=1e-15)
        assert out.flags & LimitFlags.SOFT_START
        m1 = meas([1.0, 0.0, 0.0], t=7.5)
        out = ctl.step(m1, ref([11.0, 0.0, math.pi / 2], t=7.5), 0.01)
        assert not out.flags & LimitFlags.SOFT_START
        np.testing.assert_allclose(out.pose_error, [-10.0, 0.0, -math.pi / 2])


# ---------------------------------------------------------------- guards


@pytest.mark.parametrize("r", [0.0, 1e-9])
def test_small_r_guard_finite_and_flagged(r):
    m = meas([r, 0.3, 0.1], [2.0, -1.0, 0.5])
    rr = ref([0.2, 0.0, math.pi / 2], [0.0, 0.2, 0.0])
    cfg = ControllerConfig.preset(Preset.PRACTICAL, soft_start_time_s=0.0)
    for kind in POLAR_KINDS:
        ctl = make_controller(kind, cfg)
        out = ctl.step(m, rr, 0.01)
        assert np.all(np.isfinite(out.voltage)) and np.any(out.voltage != 0), kind
        assert out.flags & LimitFlags.SMALL_R_GUARD and ctl.last_fault is None


def test_paper_at_r_zero_returns_zero_voltage_and_records_fault():
    ctl = make_controller(ControllerKind.ROBUST, PAPER)
    out = ctl.step(meas([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]), ref([1.0, 0.0, 0.0]), 0.01)
    np.testing.assert_array_equal(out.voltage, 0.0)
    assert out.speed_scale == 0.0 and ctl.fault_count == 1 and "non-finite" in ctl.last_fault
    out = ctl.step(meas([1.0, 0.0, 0.0]), ref([1.0, 0.0, 0.0]), 0.01)
    assert ctl.last_fault is None and ctl.fault_count == 1


def test_non_finite_inputs_give_zero_voltage_and_keep_estimates():
    ctl = make_controller(ControllerKind.ADAPTIVE, PRACTICAL)
    out = ctl.step(meas([1.0, math.nan, 0.0]), ref([1.0, 0.0, 0.0]), 0.01)
    np.testing.assert_array_equal(out.voltage, 0.0)
    assert ctl.last_fault and out.estimates == {"alpha_hat": 0.4, "beta_hat": 0.4, "f_hat": 0.0}
    with pytest.raises(ParameterError, match="dt"):
        ctl.step(meas([1.0, 0.0, 0.0]), ref([1.0, 0.0, 0.0]), -0.01)
    with pytest.raises(ParameterError, match="kind"):
        make_controller("robust", PAPER)


finite = st.floats(allow_nan=True, allow_infinity=True, width=64)
huge = st.floats(min_value=-1e300, max_value=1e300)
vec = st.lists(st.one_of(huge, finite), min_size=3, max_size=3)


@settings(max_examples=150, deadline=None)
@given(vec, vec, vec, vec, vec, st.sampled_from(ALL_KINDS), st.booleans(),
       st.floats(0.0, 1.0))  # fmt: skip
def test_never_non_finite_output(z, w, zd, zdd, zddd, kind, practical, dt):
    cfg = PRACTICAL if practical else PAPER
    ctl = make_controller(kind, cfg)
    out = ctl.step(meas(z, w), ref(zd, zdd, zddd), dt)
    for a in (out.voltage, out.omega_star, out.eta, out.pose_error):
        assert np.all(np.isfinite(a))
    assert all(math.isfinite(v) for v in out.estimates.values())
    assert 0.0 <= out.speed_scale <= 1.0
    if practical:
        assert np.max(np.abs(out.voltage)) <= 24.0 * (1 + 1e-12)
    out = ctl.step(meas(z, w, t=0.5), ref(zd, zdd, zddd), dt)  # and again, with state
    assert np.all(np.isfinite(out.voltage))


# ---------------------------------------------------------------- closed loop


def run_loop(ctl, alpha, beta, f, z0, reference, rate=100.0, duration=10.0, substeps=10):
    """Zero-order-hold loop on Eq. 11 + Eq. 2 (RK4 substeps); return final pose error."""
    geom = km.Geometry()
    x, y = km.polar_to_cartesian(z0[0], z0[1])
    p, w = np.array([x, y, z0[2]]), np.zeros(3)
    phi = z0[1]
    ctl.reset(meas(z0))
    dt = 1.0 / rate
    h = dt / substeps

    def deriv(s, u):
        pp, ww = s[:3], s[3:]
        return np.concatenate(
            (km.body_from_wheel_speeds(pp[2], ww, geom), alpha * u - beta * ww - f)
        )

    for k in range(int(duration * rate)):
        t = k * dt
        r, phi = km.cartesian_to_polar(p[0], p[1], phi_near=phi)
        z = np.array([r, phi, p[2]])
        out = ctl.step(meas(z, w, t), reference(t), dt)
        s = np.concatenate((p, w))
        for _ in range(substeps):
            k1 = deriv(s, out.voltage)
            k2 = deriv(s + h / 2 * k1, out.voltage)
            k3 = deriv(s + h / 2 * k2, out.voltage)
            k4 = deriv(s + h * k3, out.voltage)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        p, w = s[:3], s[3:]
    return out.pose_error


def circle(t):
    # r_d = 0.25 m, phi_d = 0.2 t, theta_d = pi/2.
    return ref([0.25, 0.2 * t, math.pi / 2], [0.0, 0.2, 0.0], [0.0, 0.0, 0.0], t=t)


@pytest.mark.parametrize("kind,tol", [(ControllerKind.ROBUST, 2e-3),
                                      (ControllerKind.ADAPTIVE, 2e-3),
                                      (ControllerKind.CARTESIAN_PI, 2e-2)])  # fmt: skip
def test_practical_controllers_converge_on_circle(kind, tol):
    # Start 5 cm inside, heading off by 0.3 rad; true alpha, beta = nominal; f = 0.3.
    e = run_loop(make_controller(kind, PRACTICAL), 0.4, 0.4, 0.3, [0.2, 0.0, math.pi / 2 - 0.3],
                 circle, duration=8.0)  # fmt: skip
    assert np.max(np.abs(e)) < tol, e


@settings(max_examples=300, deadline=None)
@given(st.lists(st.lists(st.one_of(huge, st.sampled_from([math.nan, math.inf, -math.inf])),
                         min_size=3, max_size=3), min_size=1, max_size=4))
def test_all_finite_agrees_with_an_element_test_on_the_safe_side(vectors):
    from omni_polar_control.core.control.limits import all_finite

    arrays = [np.array(v) for v in vectors]
    exact = all(np.all(np.isfinite(a)) for a in arrays)
    got = all_finite(*arrays)
    # Never "finite" when something is not; "non-finite" for finite values only when
    # their sum overflows (a sum of at most 12 values each <= 1e300 cannot).
    assert got == exact
    assert all_finite(np.array([1e308, 1e308])) is False  # overflow: the safe side
    assert all_finite((1.0, 2.0), np.zeros((2, 3))) is True
    assert all_finite((1.0, math.inf), np.zeros(3)) is False
