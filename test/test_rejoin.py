"""A held reference rejoins its path where the robot coasted to (core/reference/rejoin.py)."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.curves import ellipse, limacon
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    RegulationReference,
    TrackingReference,
)
from omni_polar_control.core.reference.rejoin import first_minimum, rejoin
from omni_polar_control.core.reference.start_ramp import StartRamp

# The robot ellipse (r1 = 0.2 m, r2 = 0.3 m, phi_d' = 0.2 rad/s): 0.04-0.06 m/s on the path.
ELLIPSE = ellipse(0.2, 0.3)


def _tracking():
    return TrackingReference(ELLIPSE, 0.0, 0.2)


def test_first_minimum_finds_the_first_dip_not_a_deeper_later_one():
    # |u - 1.234| dips at 1.234; (u - 4)^2 - 5 would dip deeper later, but the search stops
    # at the first rise.
    def dist(u):
        return abs(u - 1.234) if u < 3.0 else (u - 4.0) ** 2 - 5.0

    assert first_minimum(dist, 6.0, 0.01) == pytest.approx(1.234, abs=0.01)
    # A smooth dip: the parabola through the grid points puts it between them.
    assert first_minimum(lambda u: (u - 0.1234) ** 2, 1.0, 0.01) == pytest.approx(0.1234,
                                                                                  abs=1e-9)
    assert first_minimum(lambda u: u, 5.0, 0.01) == 0.0       # rises at once: stay
    assert first_minimum(lambda u: -u, 5.0, 0.01) == 5.0      # falls throughout: horizon
    assert first_minimum(lambda u: -u, 0.0, 0.01) == 0.0      # nothing to search


def test_tracking_moves_on_to_where_the_robot_coasted():
    ref = _tracking()
    held = 2.0
    # The robot coasted on along the path for 1.5 s of reference time (~75 mm): the rejoined
    # time is that of the path point it stands on (the heading does not count).
    z = ref.sample(3.5).z_d + np.array([0.0, 0.0, 0.3])
    assert rejoin(ref, held, z, horizon_s=5.0) == pytest.approx(3.5, abs=1e-4)
    # 1 mm off the path radially: the nearest point moves by less than the 1 mm itself
    # (0.02 s of reference at 0.05 m/s).
    z = ref.sample(3.5).z_d + np.array([0.001, 0.0, 0.0])
    assert rejoin(ref, held, z, horizon_s=5.0) == pytest.approx(3.5, abs=0.02)


def test_tracking_stays_when_the_robot_stands_at_or_behind_the_held_point():
    ref = _tracking()
    assert rejoin(ref, 2.0, ref.sample(2.0).z_d, 5.0) == 2.0   # a plain pause
    assert rejoin(ref, 2.0, ref.sample(1.0).z_d, 5.0) == 2.0   # never backwards


def test_tracking_goes_no_further_than_the_hold_would_have_let_it():
    ref = _tracking()
    # Coasted 6 s of path in a 1 s hold is impossible; the reference stops at held + 1 s,
    # where it would be had it never waited.
    assert rejoin(ref, 2.0, ref.sample(8.0).z_d, 1.0) == pytest.approx(3.0)


def test_tracking_after_a_lap_does_not_jump_to_the_next_one():
    ref = _tracking()
    lap = 2 * math.pi / 0.2
    # Standing at the held point with a horizon of two laps: the path comes back to it
    # after a lap, but the first minimum is where it stands.
    assert rejoin(ref, 2.0, ref.sample(2.0 + 1e-4).z_d, 2 * lap) == pytest.approx(2.0,
                                                                              abs=1e-3)


def test_start_ramp_tracking_rejoins_on_its_warped_time():
    ref = StartRamp(_tracking(), 2.0)
    # Past the first ramp (t > 2 s), tau = t - 1 s: the sample at t = 4.5 is the raw one at 3.5.
    z = ref.sample(4.5).z_d
    np.testing.assert_allclose(z, _tracking().sample(3.5).z_d)
    t = rejoin(ref, 3.0, z, 5.0)
    assert t == pytest.approx(4.5, abs=1e-3)
    ref.resume(t)  # and the ramp starts again from there, at rest
    np.testing.assert_allclose(ref.sample(t).z_d, z, atol=1e-6)
    np.testing.assert_array_equal(ref.sample(t).z_d_dot, 0.0)


def test_path_following_moves_its_parameter_on():
    curve = limacon(0.2, 0.15)
    ref = PathFollowingReference(curve, phi_dot=0.1, phi0=0.5)
    phi_robot = 0.62  # 1.2 s of parameter at 0.1 rad/s
    z = (curve.f(phi_robot), phi_robot, 0.0)
    assert rejoin(ref, 7.0, z, 5.0) == 7.0  # the time stamp is not the path's clock
    assert ref.phi == pytest.approx(phi_robot, abs=1e-4)
    ramped = StartRamp(PathFollowingReference(curve, phi_dot=0.1, phi0=0.5), 2.0)
    rejoin(ramped, 7.0, z, 0.5)  # horizon 0.5 s: at most 0.05 rad on
    assert ramped.reference.phi == pytest.approx(0.55)


def test_regulation_stays_and_bad_arguments_are_refused():
    reg = RegulationReference([0.2, 0.0, 0.0])
    assert rejoin(reg, 1.0, (0.3, 0.1, 0.0), 5.0) == 1.0
    with pytest.raises(ParameterError, match="horizon_s"):
        rejoin(_tracking(), 0.0, (0.2, 0.0, 0.0), -1.0)
    with pytest.raises(ParameterError, match="step_s"):
        rejoin(_tracking(), 0.0, (0.2, 0.0, 0.0), 1.0, step_s=0.0)
    with pytest.raises(ParameterError, match="z"):
        rejoin(_tracking(), 0.0, (math.nan, 0.0, 0.0), 1.0)
