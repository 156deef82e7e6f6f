"""References: exact derivatives of every curve, both heading modes, path speed."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.curves import (
    circle,
    curve_from_text,
    ellipse,
    limacon,
    rose,
)
from omni_polar_control.core.reference.feasibility import (
    exceeds_wheel_limit,
    peak_speed,
    peak_wheel_speed,
)
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    RegulationReference,
    ThetaMode,
    TrackingReference,
)
from omni_polar_control.core.types import ReferenceKind

CURVES = {
    "rose-1/3": rose(5.0, 6.0, 1.0 / 3.0),
    "rose-4": rose(5.0, 8.0, 4.0),
    "ellipse": ellipse(0.2, 0.3),
    "circle": circle(0.5),
    "limacon": limacon(0.20, 0.15),
    "text": curve_from_text("r = 0.2 + 0.1*cos(phi) + 0.02*sin(3*phi)"),
}


def _fd(g, x, h):
    return (g(x + h) - g(x - h)) / (2 * h)


@pytest.mark.parametrize("name", CURVES)
def test_curve_derivatives(name):
    c = CURVES[name]
    for phi in np.linspace(-3.0, 3.0, 13):
        assert c.df(phi) == pytest.approx(_fd(c.f, phi, 1e-5), rel=1e-6, abs=1e-8)
        assert c.ddf(phi) == pytest.approx(_fd(c.df, phi, 1e-5), rel=1e-6, abs=1e-8)
        assert c.d3f(phi) == pytest.approx(_fd(c.ddf, phi, 1e-5), rel=1e-6, abs=1e-8)
    f, df, ddf = c.evaluate(np.array([0.1, 1.2]))
    np.testing.assert_allclose(f, [c.f(0.1), c.f(1.2)], rtol=1e-12)
    np.testing.assert_allclose(ddf, [c.ddf(0.1), c.ddf(1.2)], rtol=1e-12)


def test_ellipse_is_the_ellipse():
    c = ellipse(0.2, 0.3)
    # On the axes r equals the semi-axes; every point satisfies x²/r1² + y²/r2² = 1.
    assert c.f(0.0) == pytest.approx(0.2)
    assert c.f(math.pi / 2) == pytest.approx(0.3)
    for phi in np.linspace(0, 6, 17):
        x, y = c.f(phi) * math.cos(phi), c.f(phi) * math.sin(phi)
        assert (x / 0.2) ** 2 + (y / 0.3) ** 2 == pytest.approx(1.0)


def test_limacon_and_rose_values():
    assert limacon(15, 10).f(0.0) == pytest.approx(25.0)
    assert limacon(15, 10).f(math.pi) == pytest.approx(5.0)
    assert rose(5, 6, 1 / 3).f(0.0) == pytest.approx(11.0)


def _check_sample_derivatives(sample_at, t, h=1e-4):
    s = sample_at(t)
    zp, zm = sample_at(t + h), sample_at(t - h)
    np.testing.assert_allclose(s.z_d_dot, (zp.z_d - zm.z_d) / (2 * h), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(
        s.z_d_ddot, (zp.z_d_dot - zm.z_d_dot) / (2 * h), rtol=1e-5, atol=1e-6
    )


@pytest.mark.parametrize("mode", list(ThetaMode))
@pytest.mark.parametrize("name", CURVES)
def test_tracking_derivatives(name, mode):
    ref = TrackingReference(CURVES[name], phi0=0.3, omega=0.7, theta_mode=mode)
    for t in (0.0, 1.3, 4.0, 7.7):
        _check_sample_derivatives(ref.sample, t)
    s = ref.sample(2.0)
    assert s.kind is ReferenceKind.TRACKING
    assert s.z_d[1] == pytest.approx(0.3 + 1.4)
    if mode is ThetaMode.FIXED:
        assert s.z_d[2] == pytest.approx(math.pi / 2)


def test_tangent_heading_is_the_tangent():
    # The direction of dp/dphi must equal theta_d - pi/2 + ... : Eq. 42 says the
    # tangent direction angle is theta_d - pi/2 + pi/2 = theta_d - (pi/2 - pi/2);
    # concretely, atan2 of the Cartesian tangent equals theta_d (mod 2 pi).
    c = CURVES["limacon"]
    ref = TrackingReference(c, omega=1.0, theta_mode=ThetaMode.TANGENT)
    for t in np.linspace(0, 6, 13):
        s = ref.sample(t)
        phi = s.z_d[1]
        tx = c.df(phi) * math.cos(phi) - c.f(phi) * math.sin(phi)
        ty = c.df(phi) * math.sin(phi) + c.f(phi) * math.cos(phi)
        diff = math.atan2(ty, tx) - s.z_d[2]
        assert math.remainder(diff, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_tangent_heading_is_continuous_over_laps():
    ref = TrackingReference(rose(5, 8, 4), omega=0.5, theta_mode=ThetaMode.TANGENT)
    th = np.array([ref.sample(t).z_d[2] for t in np.arange(0, 30, 0.01)])
    assert np.max(np.abs(np.diff(th))) < 1.0  # no 2 pi jumps (fast turns at petal tips are ~0.13)


@pytest.mark.parametrize("mode", list(ThetaMode))
@pytest.mark.parametrize("name", CURVES)
def test_path_following_vd_speed_and_derivatives(name, mode):
    v = 0.3
    ref = PathFollowingReference(CURVES[name], v_d=v, theta_mode=mode)

    def at(phi):
        ref.phi = phi
        return ref.sample(0.0)

    for phi in (0.0, 0.7, 2.5):
        s = at(phi)
        r, dr, dphi = s.z_d[0], s.z_d_dot[0], s.z_d_dot[1]
        assert math.hypot(dr, r * dphi) == pytest.approx(v, rel=1e-12)
        assert s.path_parameter == pytest.approx(phi)
        # Time derivatives along the motion: d/dt = phi_dot d/dphi.
        h = 1e-5
        sp, sm = at(phi + h), at(phi - h)
        np.testing.assert_allclose(
            s.z_d_ddot, dphi * (sp.z_d_dot - sm.z_d_dot) / (2 * h), rtol=1e-5, atol=1e-7
        )
        np.testing.assert_allclose(
            s.z_d_dot, dphi * (sp.z_d - sm.z_d) / (2 * h), rtol=1e-5, atol=1e-7
        )


def test_path_following_advance_keeps_arc_speed():
    # Arc length covered in T seconds at v_d must be v_d T (RK4 on phi).
    c = CURVES["limacon"]
    ref = PathFollowingReference(c, v_d=0.05)
    for _ in range(1000):
        ref.advance(0.01)
    phi = np.linspace(0.0, ref.phi, 20001)
    f, df, _ = c.evaluate(phi)
    arc = np.trapezoid(np.hypot(f, df), phi)
    assert arc == pytest.approx(0.05 * 10.0, rel=1e-6)
    assert ref.time == pytest.approx(10.0)


def test_path_following_constant_rate_and_speed_scale():
    ref = PathFollowingReference(limacon(15, 10), phi_dot=0.3)
    s = ref.sample(0.0)
    # Paper: v_d = sqrt(29.25 + 27 cos phi) m/s at phi_dot = 0.3 -> sqrt(56.25) = 7.5 at 0.
    assert math.hypot(s.z_d_dot[0], s.z_d[0] * s.z_d_dot[1]) == pytest.approx(7.5)
    assert s.z_d_ddot[1] == 0.0
    ref.advance(1.0, speed_scale=0.5)
    assert ref.phi == pytest.approx(0.15)
    s = ref.sample(1.0)
    assert s.z_d_dot[1] == pytest.approx(0.15)  # rates follow the slowed parameter
    assert s.z_d_dot[0] == pytest.approx(limacon(15, 10).df(0.15) * 0.15)
    ref.advance(1.0, speed_scale=7.0)  # clamped to 1
    assert ref.phi == pytest.approx(0.45)
    ref.reset()
    assert ref.phi == 0.0 and ref.scale == 1.0


def test_regulation_and_errors():
    s = RegulationReference([1.0, 0.5, 0.2]).sample(3.0)
    assert s.kind is ReferenceKind.REGULATION
    np.testing.assert_array_equal(s.z_d_dot, 0.0)
    with pytest.raises(ParameterError, match="z_goal"):
        RegulationReference([1.0, math.nan, 0.0])
    with pytest.raises(ParameterError, match="exactly one"):
        PathFollowingReference(circle(1.0))
    with pytest.raises(ParameterError, match="exactly one"):
        PathFollowingReference(circle(1.0), phi_dot=1.0, v_d=1.0)
    with pytest.raises(ParameterError, match="theta_mode"):
        TrackingReference(circle(1.0), theta_mode="tangent")
    with pytest.raises(ParameterError, match="radius"):
        circle(-1.0)
    with pytest.raises(ParameterError, match="omega"):
        TrackingReference(circle(1.0), omega=math.inf)


def test_feasibility():
    # rose-1/3 at 0.05 rad/s: max 0.05 * 11 = 0.55 m/s at phi = 0 (docs/theory.md: <= 0.56).
    ref = TrackingReference(rose(5, 6, 1 / 3), omega=0.05)
    assert peak_speed(ref, 6 * math.pi / 0.05) == pytest.approx(0.55, abs=1e-3)
    # rose-4 at 0.05 rad/s would need 1.08 m/s.
    fast = TrackingReference(rose(5, 8, 4), omega=0.05)
    assert peak_speed(fast, 2 * math.pi / 0.05) == pytest.approx(1.08, abs=0.01)
    # The paper's limacon: 7.5 m/s; 24 V allows ~24 rad/s per wheel.
    lim = PathFollowingReference(limacon(15, 10), phi_dot=0.3)
    assert exceeds_wheel_limit(lim, 30.0, 24.0)
    robot = PathFollowingReference(limacon(0.2, 0.15), phi_dot=0.1)
    assert not exceeds_wheel_limit(robot, 70.0, 24.0)
    assert robot.phi == 0.0  # the check never moves the caller's reference
    # A wheel speed is at least the rim speed of the fastest wheel / R.
    assert peak_wheel_speed(robot, 70.0) >= 0.0035 / 0.0508
    flagged = TrackingReference(rose(5, 8, 4), omega=0.05, wheel_speed_limit=10.0)
    assert not all(flagged.sample(t).feasible for t in np.arange(0, 40, 0.5))
