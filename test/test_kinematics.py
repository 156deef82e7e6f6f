"""Tests of omni_polar_control.core.kinematics (Eqs. 1, 2, 8)."""

import math

import numpy as np
import pytest

from omni_polar_control.core import kinematics as km
from omni_polar_control.core.errors import ParameterError

L = 0.23
R = 0.0508
GEOM = km.Geometry(L, R)
RNG = np.random.default_rng(1234)


def _printed_p(theta):
    # docs/theory.md, Geometry, written out independently of sc_vectors.
    return np.array(
        [
            [-math.sin(theta), math.cos(theta), L],
            [-math.sin(math.pi / 3 - theta), -math.cos(math.pi / 3 - theta), L],
            [math.sin(math.pi / 3 + theta), -math.cos(math.pi / 3 + theta), L],
        ]
    )


def _printed_t(r, d):
    return np.array(
        [
            [-math.sin(d), r * math.cos(d), L],
            [-math.sin(math.pi / 3 - d), -r * math.cos(math.pi / 3 - d), L],
            [math.sin(math.pi / 3 + d), -r * math.cos(math.pi / 3 + d), L],
        ]
    )


@pytest.mark.parametrize("theta", [0.0, 0.3, -2.0, 5.5])
def test_p_matrix_matches_printed_and_inverse(theta):
    p = km.p_matrix(theta, L)
    np.testing.assert_allclose(p, _printed_p(theta), atol=1e-15)
    np.testing.assert_allclose(km.p_inverse(theta, L) @ p, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("r,d", [(1.0, 0.0), (0.01, 1.2), (11.0, -2.5), (1e-4, 3.0)])
def test_t_matrix_matches_printed_and_inverse(r, d):
    t = km.t_matrix(r, d, L)
    np.testing.assert_allclose(t, _printed_t(r, d), atol=1e-15)
    np.testing.assert_allclose(t @ km.t_inverse(r, d, L), np.eye(3), atol=1e-10)
    np.testing.assert_allclose(km.t_inverse(r, d, L), np.linalg.inv(t), rtol=1e-9, atol=1e-12)


def test_printed_t_inverse_rows():
    # Eq. 8 as corrected: rows 2/3 s, 2/(3 r) c, 1/(3L) -- first row written out.
    r, d = 2.0, 0.7
    ti = km.t_inverse(r, d, L)
    row0 = [
        -2 / 3 * math.sin(d),
        -2 / 3 * math.sin(math.pi / 3 - d),
        2 / 3 * math.sin(math.pi / 3 + d),
    ]
    row1 = [math.cos(d), -math.cos(math.pi / 3 - d), -math.cos(math.pi / 3 + d)]
    np.testing.assert_allclose(ti[0], row0, atol=1e-15)
    np.testing.assert_allclose(ti[1], np.array(row1) * 2 / (3 * r), atol=1e-15)
    np.testing.assert_allclose(ti[2], [1 / (3 * L)] * 3, atol=1e-15)


def test_t_inverse_refuses_r_zero():
    with pytest.raises(ParameterError, match="r"):
        km.t_inverse(0.0, 0.1, L)
    with pytest.raises(ParameterError, match="r"):
        km.t_inverse_dot(0.0, 0.1, 1.0, 1.0, L)


def _motion(t):
    # A smooth polar motion z(t) and its derivative (analytic).
    z = np.array(
        [1.0 + 0.3 * math.sin(t), 0.5 * t + 0.2 * math.cos(2 * t), 0.4 * math.sin(1.5 * t)]
    )
    zd = np.array([0.3 * math.cos(t), 0.5 - 0.4 * math.sin(2 * t), 0.6 * math.cos(1.5 * t)])
    return z, zd


@pytest.mark.parametrize("t", [0.0, 0.7, 2.3])
def test_p_and_t_describe_the_same_motion(t):
    z, zd = _motion(t)
    r, phi, theta = z
    x_dot = zd[0] * math.cos(phi) - r * zd[1] * math.sin(phi)
    y_dot = zd[0] * math.sin(phi) + r * zd[1] * math.cos(phi)
    rim_p = km.p_matrix(theta, L) @ [x_dot, y_dot, zd[2]]
    rim_t = km.t_matrix(r, theta - phi, L) @ zd
    np.testing.assert_allclose(rim_p, rim_t, atol=1e-12)
    omega = km.wheel_speeds_from_polar_rates(z, zd, GEOM)
    np.testing.assert_allclose(omega, rim_p / R, atol=1e-10)
    np.testing.assert_allclose(
        km.wheel_speeds_from_body(theta, [x_dot, y_dot, zd[2]], GEOM), omega
    )
    np.testing.assert_allclose(km.polar_rates_from_wheel_speeds(z, omega, GEOM), zd, atol=1e-12)
    np.testing.assert_allclose(
        km.body_from_wheel_speeds(theta, omega, GEOM), [x_dot, y_dot, zd[2]], atol=1e-12
    )


@pytest.mark.parametrize("t", [0.0, 1.1, 4.0])
def test_time_derivatives_match_finite_differences(t):
    h = 1e-6

    def t_of(tt):
        z, _ = _motion(tt)
        return km.t_matrix(z[0], z[2] - z[1], L), km.t_inverse(z[0], z[2] - z[1], L)

    z, zd = _motion(t)
    r_dot, delta_dot = zd[0], zd[2] - zd[1]
    fd_t = (t_of(t + h)[0] - t_of(t - h)[0]) / (2 * h)
    fd_ti = (t_of(t + h)[1] - t_of(t - h)[1]) / (2 * h)
    tdot = km.t_dot(z[0], z[2] - z[1], r_dot, delta_dot, L)
    tidot = km.t_inverse_dot(z[0], z[2] - z[1], r_dot, delta_dot, L)
    np.testing.assert_allclose(tdot, fd_t, atol=1e-8)
    np.testing.assert_allclose(tidot, fd_ti, atol=1e-8)
    ti = km.t_inverse(z[0], z[2] - z[1], L)
    np.testing.assert_allclose(tidot, -ti @ tdot @ ti, atol=1e-12)


def test_unwrap_near():
    assert km.unwrap_near(0.1, 2 * math.pi) == pytest.approx(0.1 + 2 * math.pi)
    assert km.unwrap_near(3.1, -3.1) == pytest.approx(3.1 - 2 * math.pi)
    assert km.unwrap_near(-1.0, 100.0) - 100.0 == pytest.approx(
        math.remainder(-1.0 - 100.0, 2 * math.pi)
    )
    for a, n in RNG.uniform(-50, 50, size=(50, 2)):
        u = km.unwrap_near(a, n)
        assert abs(u - n) <= math.pi + 1e-12
        assert math.remainder(u - a, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_cartesian_polar_round_trip_and_continuity():
    r, phi = km.cartesian_to_polar(-1.0, 1e-9, origin=(0.0, 0.0))
    assert r == pytest.approx(1.0) and phi == pytest.approx(math.pi)
    # Crossing the negative x axis: without phi_near atan2 jumps, with it phi continues.
    track = []
    near = 3.0
    for a in np.linspace(3.0, 3.4, 9):
        _, near = km.cartesian_to_polar(2 + math.cos(a), 1 + math.sin(a), (2.0, 1.0), near)
        track.append(near)
    np.testing.assert_allclose(track, np.linspace(3.0, 3.4, 9), atol=1e-12)
    x, y = km.polar_to_cartesian(1.5, 7.0, origin=(1.0, -1.0))
    assert km.cartesian_to_polar(x, y, (1.0, -1.0), 7.0) == pytest.approx((1.5, 7.0))
    # At the pole phi is undefined: phi_near is kept.
    assert km.cartesian_to_polar(1.0, -1.0, (1.0, -1.0), 4.2) == (0.0, 4.2)



def test_the_unchecked_offset_conversion_is_the_checked_one():
    # polar_of_offset (the odometry's per-sample call) skips the checks only: the same
    # (r, phi) as cartesian_to_polar with phi_near, to the bit, on either side of a wrap,
    # and phi_near at the pole. The checked one still names a bad phi_near.
    for x, y, near in RNG.uniform(-3, 3, size=(200, 3)) * (1.0, 1.0, 10.0):
        assert km.polar_of_offset(x - 0.5, y + 0.25, near) == \
            km.cartesian_to_polar(x, y, (0.5, -0.25), near)
    assert km.polar_of_offset(0.0, 0.0, 4.2) == (0.0, 4.2)
    with pytest.raises(ParameterError, match="phi_near"):
        km.cartesian_to_polar(1.0, 0.0, (0.0, 0.0), float("nan"))

def test_geometry_validation_names_field():
    assert km.Geometry().L == 0.23 and km.Geometry().R == 0.0508
    with pytest.raises(ParameterError, match=r"geometry\.L .*-1"):
        km.Geometry(L=-1.0)
    with pytest.raises(ParameterError, match=r"geometry\.R"):
        km.Geometry(R=float("nan"))


def test_shape_errors_name_argument():
    with pytest.raises(ParameterError, match="omega"):
        km.body_from_wheel_speeds(0.0, [1.0, 2.0], GEOM)
