"""The start ramp: a reference that starts from rest (reference/start_ramp.py)."""

import math

import numpy as np
import pytest

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.curves import rose
from omni_polar_control.core.reference.references import PathFollowingReference, TrackingReference
from omni_polar_control.core.reference.start_ramp import StartRamp, ramp_time
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate

T = 2.0


def test_ramp_time_is_smooth_and_lags_half_the_ramp():
    # tau(T) = T (2.5 - 3 + 1) = T/2 = T - T/2: continuous with the line after the ramp.
    assert ramp_time(T, T) == (T / 2, 1.0, 0.0)
    assert ramp_time(T * (1 - 1e-12), T)[0] == pytest.approx(T / 2)
    assert ramp_time(0.0, T) == (0.0, 0.0, 0.0) and ramp_time(-1.0, T) == (0.0, 0.0, 0.0)
    h = 1e-6
    for t in np.linspace(0.05, 1.95, 20):
        tau, d1, d2 = ramp_time(t, T)
        # Central differences of tau and tau'.
        assert d1 == pytest.approx((ramp_time(t + h, T)[0] - ramp_time(t - h, T)[0]) / (2 * h),
                                   abs=1e-8)
        assert d2 == pytest.approx((ramp_time(t + h, T)[1] - ramp_time(t - h, T)[1]) / (2 * h),
                                   abs=1e-6)
        assert 0.0 <= d1 <= 1.0 and 0.0 <= tau <= t


def test_tracking_reference_starts_at_rest_with_consistent_derivatives():
    raw = TrackingReference(rose(0.1, 0.3, 2.0), 0.0, 0.5)
    ramped = StartRamp(TrackingReference(rose(0.1, 0.3, 2.0), 0.0, 0.5), T)
    s0 = ramped.sample(0.0)
    np.testing.assert_array_equal(s0.z_d, raw.sample(0.0).z_d)  # starts where it would
    np.testing.assert_array_equal(s0.z_d_dot, 0.0)  # but at rest
    h = 1e-6
    for t in np.linspace(0.1, 3.0, 15):
        s, a, b = ramped.sample(t), ramped.sample(t - h), ramped.sample(t + h)
        np.testing.assert_allclose(s.z_d_dot, (b.z_d - a.z_d) / (2 * h), atol=1e-7)
        np.testing.assert_allclose(s.z_d_ddot, (b.z_d_dot - a.z_d_dot) / (2 * h), atol=1e-5)
        # Never faster than the unwrapped reference at the same warped time.
        tau, _, _ = ramp_time(t, T)
        assert np.all(np.abs(s.z_d_dot) <= np.abs(raw.sample(tau).z_d_dot) + 1e-15)
        assert s.t == t
    # After the ramp: the same reference, T/2 late.
    np.testing.assert_allclose(ramped.sample(5.0).z_d, raw.sample(5.0 - T / 2).z_d, atol=1e-15)
    np.testing.assert_allclose(ramped.sample(5.0).z_d_dot, raw.sample(4.0).z_d_dot, atol=1e-15)


def test_path_following_advances_half_a_ramp_less_and_starts_at_rest():
    def make():
        return PathFollowingReference(rose(0.1, 0.3, 2.0), phi_dot=0.4, phi0=0.0)

    raw, ramped = make(), StartRamp(make(), T)
    assert ramped.sample(0.0).z_d_dot[1] == 0.0  # phi_d' = 0 before the first step
    dt = 0.01
    for _ in range(int(4.0 / dt)):
        raw.advance(dt)
        ramped.advance(dt)
    # phi_d = 0.4 (4 s - T/2) with the ramp; midpoint rule on a quintic: close to exact.
    assert raw.phi == pytest.approx(0.4 * 4.0)
    assert ramped.reference.phi == pytest.approx(0.4 * (4.0 - T / 2), abs=1e-6)
    assert ramped.sample(4.0).z_d_dot[1] == pytest.approx(0.4)
    ramped.reset()
    assert ramped.reference.phi == 0.0 and ramped.sample(0.0).z_d_dot[1] == 0.0


def test_resume_leaves_the_held_pose_from_rest_and_lags_another_half_ramp():
    # Paused at t = 5 s (after the first ramp: tau = 5 - T/2 = 4 s), resumed at the same
    # reference time: z_d continues from the held value at rest, and once the second ramp
    # is over the reference is T/2 later again: tau(t) = t - T.
    raw = TrackingReference(rose(0.1, 0.3, 2.0), 0.0, 0.5)
    ramped = StartRamp(TrackingReference(rose(0.1, 0.3, 2.0), 0.0, 0.5), T)
    held = ramped.sample(5.0)
    ramped.resume(5.0)
    s = ramped.sample(5.0)
    np.testing.assert_array_equal(s.z_d, held.z_d)
    np.testing.assert_array_equal(s.z_d_dot, 0.0)
    h = 1e-6
    for t in np.linspace(5.1, 7.5, 9):
        a, b = ramped.sample(t - h), ramped.sample(t + h)
        np.testing.assert_allclose(ramped.sample(t).z_d_dot, (b.z_d - a.z_d) / (2 * h),
                                   atol=1e-7)
    np.testing.assert_allclose(ramped.sample(8.0).z_d, raw.sample(8.0 - T).z_d, atol=1e-15)
    np.testing.assert_allclose(ramped.sample(8.0).z_d_dot, raw.sample(8.0 - T).z_d_dot,
                               atol=1e-15)
    ramped.reset()  # a restart forgets the resumes
    np.testing.assert_allclose(ramped.sample(5.0).z_d, raw.sample(5.0 - T / 2).z_d, atol=1e-15)
    # A path keeps its parameter and starts again at rest.
    path = StartRamp(PathFollowingReference(rose(0.1, 0.3, 2.0), phi_dot=0.4, phi0=0.0), T)
    for _ in range(400):
        path.advance(0.01)
    phi = path.reference.phi
    path.resume(4.0)
    assert path.reference.phi == phi and path.sample(4.0).z_d_dot[1] == 0.0
    for _ in range(400):
        path.advance(0.01)
    assert path.reference.phi == pytest.approx(phi + 0.4 * (4.0 - T / 2), abs=1e-6)


def test_bad_duration_is_refused_by_name():
    with pytest.raises(ParameterError, match="duration"):
        StartRamp(TrackingReference(rose(0.1, 0.3, 2.0), 0.0, 0.5), 0.0)
    with pytest.raises(ParameterError, match="start_ramp_s"):
        SimOptions(start_ramp_s=-1.0).validate()


def test_payload_start_saturates_less_with_the_ramp():
    # payload: the reference leaves r = 11 m at 0.55 m/s while the robot stands, and the
    # loaded drive (alpha = 0.25) accelerates a rim by at most 0.25 * 24 * R = 0.3 m/s^2.
    # Measured (adaptive, practical, 100 Hz, first 10 s): no ramp 470 saturated periods
    # and 621 mm peak error (the soft start's blend asks ~1.8x the speed); a 4 s ramp
    # (peak demand 1.875 * 0.55 / 4 = 0.26 m/s^2) 73 periods and 10 mm.
    sc = SCENARIOS["payload"].with_changes(duration_s=10.0)
    cfg = ControllerConfig.preset(Preset.PRACTICAL)
    plain = simulate(sc, ControllerKind.ADAPTIVE, cfg)
    ramped = simulate(sc, ControllerKind.ADAPTIVE, cfg, SimOptions(start_ramp_s=4.0))
    sat_plain = int(np.sum(plain.flags & 1))
    sat_ramped = int(np.sum(ramped.flags & 1))
    assert sat_plain > 300 and sat_ramped < 0.3 * sat_plain, (sat_plain, sat_ramped)

    def peak_error(r):  # against each run's own reference
        xd = r.z_d[:, 0] * np.cos(r.z_d[:, 1]), r.z_d[:, 0] * np.sin(r.z_d[:, 1])
        return np.hypot(r.xy[:, 0] - xd[0], r.xy[:, 1] - xd[1]).max()

    assert peak_error(ramped) < 0.1 * peak_error(plain), (peak_error(ramped), peak_error(plain))
    assert math.isfinite(peak_error(ramped))
