"""Dead reckoning through Eq. 2: exact arcs, fusion rule, covariance growth."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry, p_matrix
from omni_polar_control.core.odometry import DeadReckoning

GEOM = Geometry()


def wheel_rates_for_world_twist(theta, twist):
    # Eq. 1: R omega = P(theta) [x', y', theta'].
    return p_matrix(theta, GEOM.L) @ np.asarray(twist) / GEOM.R


def drive_constant_body_twist(odo, body_twist, duration, steps):
    # A constant body twist means constant wheel speeds: omega = P(0) v_b / R.
    omega = p_matrix(0.0, GEOM.L) @ np.asarray(body_twist) / GEOM.R
    q = np.zeros(3)
    odo.update(q, 0.0)
    for k in range(1, steps + 1):
        q = omega * duration * k / steps
        odo.update(q, duration * k / steps)
    return odo.pose


def test_rotation_in_place_changes_only_theta():
    odo = DeadReckoning(GEOM)
    pose = drive_constant_body_twist(odo, [0.0, 0.0, 0.5], 4.0, 7)
    # theta' = 0.5 rad/s for 4 s = 2 rad, no translation.
    assert pose == pytest.approx([0.0, 0.0, 2.0], abs=1e-12)


def test_arc_is_exact_even_in_one_step():
    # Body twist v = (0.2, 0, 0.5): a circle of radius v/w = 0.4 m centred at
    # (0, 0.4). After t: x = 0.4 sin(w t), y = 0.4 (1 - cos(w t)), theta = w t.
    for steps in (1, 3, 100):
        odo = DeadReckoning(GEOM)
        pose = drive_constant_body_twist(odo, [0.2, 0.0, 0.5], 2.0, steps)
        expect = [0.4 * math.sin(1.0), 0.4 * (1 - math.cos(1.0)), 1.0]
        assert pose == pytest.approx(expect, abs=1e-12), steps


def test_matches_fine_integration_of_eq2_for_varying_speeds():
    # Wheel speeds that vary in time: exact-per-interval at 100 Hz vs a
    # 10 kHz Euler integration of Eq. 2 agree to well under a millimetre.
    def omega(t):
        return np.array([3 * math.sin(t), 2 * math.cos(0.7 * t), -1 + 0.5 * t])

    fine_dt, t_end = 1e-4, 3.0
    x = np.zeros(3)
    q = np.zeros(3)
    odo = DeadReckoning(GEOM)
    odo.update(q, 0.0)
    n = round(t_end / fine_dt)
    for k in range(n):
        t = k * fine_dt
        w = omega(t + 0.5 * fine_dt)
        x += np.linalg.solve(p_matrix(x[2], GEOM.L), GEOM.R * w) * fine_dt
        q += w * fine_dt
        if (k + 1) % 100 == 0:
            odo.update(q, (k + 1) * fine_dt)
    assert odo.pose == pytest.approx(x, abs=2e-4)


def test_polar_pose_is_continuous_about_origin():
    # Facing +y at (0.3, 0) with body twist (0.2 m/s, 0, 1 rad/s): a circle of
    # radius 0.2 m about (0.1, 0), the polar origin. After 13 s, phi = 13 rad
    # (more than two turns), unwrapped, and r stays 0.2 m.
    odo = DeadReckoning(GEOM, initial_pose=(0.3, 0.0, math.pi / 2), polar_origin=(0.1, 0.0))
    drive_constant_body_twist(odo, [0.2, 0.0, 1.0], 13.0, 1300)
    r, phi = odo.polar
    assert r == pytest.approx(0.2, abs=1e-9)
    assert phi == pytest.approx(13.0, abs=1e-9)
    assert odo.polar_rates() == pytest.approx([0.0, 1.0, 1.0], abs=1e-9)


def test_polar_rates_finite_at_the_pole():
    odo = DeadReckoning(GEOM)
    drive_constant_body_twist(odo, [0.0, 0.0, 0.0], 1.0, 2)
    odo.twist_body = np.array([0.1, 0.0, 0.0])
    rates = odo.polar_rates()
    assert np.all(np.isfinite(rates)) and rates[0] == pytest.approx(0.1)


def test_covariance_grows_with_distance_and_correction_shrinks_it():
    odo = DeadReckoning(GEOM)
    drive_constant_body_twist(odo, [0.2, 0.0, 0.0], 1.0, 10)
    c1 = odo.covariance.copy()
    drive_constant_body_twist(odo, [0.2, 0.0, 0.0], 1.0, 10)
    assert np.trace(odo.covariance) > np.trace(c1) > 0
    assert np.allclose(odo.covariance, odo.covariance.T)
    before = odo.pose.copy()
    # A correction 1 cm off in x with the same variance as ours: the Kalman
    # rule moves halfway in x (gain 1/2 when P_xx == R_xx and x is decoupled).
    pxx = odo.covariance[0, 0]
    rm = np.diag([pxx, 1e6, 1e6])
    odo.correct(before[0] + 0.01, before[1], before[2] + 2 * math.pi, rm)
    assert odo.pose[0] == pytest.approx(before[0] + 0.005, abs=1e-4)
    # The 2 pi heading branch of the measurement does not yank theta.
    assert abs(odo.pose[2] - before[2]) < 1e-6
    assert odo.covariance[0, 0] == pytest.approx(pxx / 2, rel=1e-3)


def test_bad_inputs_named():
    odo = DeadReckoning(GEOM)
    with pytest.raises(ParameterError, match="wheel_angles"):
        odo.update([0.0, math.nan, 0.0], 0.0)
    with pytest.raises(ParameterError, match="covariance"):
        odo.correct(0, 0, 0, -np.eye(3))
    with pytest.raises(ParameterError, match="slip_fraction"):
        DeadReckoning(GEOM, slip_fraction=-1)
