"""The points the viewer draws: a reference's curve, a polar pose, the travelled path."""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.curves import curve_from_text, ellipse
from omni_polar_control.core.reference.path_points import (
    PathDecimator,
    curve_points,
    polar_to_xy,
    reference_points,
    turns_to_close,
)
from omni_polar_control.core.reference.references import (
    PathFollowingReference,
    RegulationReference,
    ThetaMode,
    TrackingReference,
)
from omni_polar_control.core.reference.start_ramp import StartRamp
from omni_polar_control.sim.scenarios import SCENARIOS


def off_curve(points, curve, origin=(0.0, 0.0)):
    """Return the largest |r - f(phi)| [m] of ``points`` about ``origin``."""
    return max(abs(math.hypot(x - origin[0], y - origin[1])
                   - curve.f(math.atan2(y - origin[1], x - origin[0]))) for x, y, _ in points)


def gaps(points):
    return [math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(points, points[1:])]


@pytest.mark.parametrize("name", ["ellipse-robot", "limacon-x10"])
def test_a_scenarios_points_lie_on_its_curve_and_close_it(name):
    sc = SCENARIOS[name]
    pts = reference_points(sc.make_reference(), spacing_m=0.005)
    assert off_curve(pts, sc.curve) < 1e-9
    assert max(gaps(pts)) <= 0.005 * (1 + 1e-6)
    assert math.hypot(pts[0][0] - pts[-1][0], pts[0][1] - pts[-1][1]) < 1e-9  # one whole turn
    # Fewer than twice the points the length needs: the spacing is the bound, not far below.
    length = sum(gaps(pts))
    assert len(pts) - 1 < 2 * length / 0.005


def test_a_curve_that_repeats_after_three_turns_is_drawn_whole():
    sc = SCENARIOS["rose-1/3"]
    assert turns_to_close(sc.curve) == 3
    assert turns_to_close(ellipse(0.2, 0.3)) == 1
    assert turns_to_close(curve_from_text("0.2 + 0.01*phi")) == 1  # a spiral: one turn
    pts = reference_points(sc.make_reference(), spacing_m=0.05)
    angles = np.unwrap([math.atan2(y, x) for x, y, _ in pts])  # phi over the three turns
    assert max(abs(math.hypot(x, y) - sc.curve.f(a)) for (x, y, _), a in zip(pts, angles)) \
        < 1e-9
    assert angles[-1] - angles[0] == pytest.approx(6 * math.pi)


def test_points_follow_the_pole_direction_and_ramp():
    curve = ellipse(0.2, 0.3)
    back = TrackingReference(curve, phi0=1.0, omega=-0.2)
    pts = reference_points(StartRamp(back, 2.0), spacing_m=0.01, origin=(0.5, -0.25))
    assert off_curve(pts, curve, (0.5, -0.25)) < 1e-9
    first = math.atan2(pts[0][1] + 0.25, pts[0][0] - 0.5)
    second = math.atan2(pts[1][1] + 0.25, pts[1][0] - 0.5)
    assert first == pytest.approx(1.0)
    assert second < first  # it runs backwards, as the reference does


def test_the_heading_is_held_or_tangent():
    curve = curve_from_text("0.2 + 0.05*cos(2*phi)")
    held = reference_points(PathFollowingReference(curve, phi_dot=0.1, theta_d=0.3), 0.01)
    assert {t for _, _, t in held} == {0.3}
    tangent = TrackingReference(curve, omega=0.1, theta_mode=ThetaMode.TANGENT)
    pts = reference_points(tangent, 0.01)
    for (x, y, th) in pts[::17]:
        phi = math.atan2(y, x) % (2 * math.pi)
        want = tangent.sample((phi - tangent.phi0) / tangent.omega).z_d[2]
        assert math.remainder(th - want, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)


def test_regulation_is_its_goal_and_a_long_curve_is_bounded():
    assert reference_points(RegulationReference([0.3, math.pi / 2, 1.0])) == [
        pytest.approx((0.0, 0.3, 1.0))]
    pts = curve_points(ellipse(2.0, 3.0), 0.0, 2 * math.pi, 0.001, 100)
    assert len(pts) == 100


def test_polar_to_xy():
    assert polar_to_xy((2.0, math.pi, 0.5), (1.0, 1.0)) == pytest.approx((-1.0, 1.0, 0.5))


def test_bad_arguments_are_refused_by_name():
    with pytest.raises(ParameterError, match="spacing_m"):
        curve_points(ellipse(0.2, 0.3), 0.0, 1.0, 0.0, 10)
    with pytest.raises(ParameterError, match="max_points"):
        PathDecimator(0.01, 1)
    with pytest.raises(ParameterError, match="curve"):
        curve_points(curve_from_text("1/phi"), 0.0, 1.0, 0.01, 10)


def test_the_travelled_path_is_decimated_by_distance_and_bounded():
    path = PathDecimator(0.01, 5)
    assert path.add(0.0, 0.0, 0.0) and path.take_changed()
    assert not path.add(0.005, 0.0, 0.0)  # closer than the spacing
    assert not path.take_changed()
    assert not path.add(math.nan, 0.0, 0.0)
    for i in range(1, 10):
        assert path.add(0.0101 * i, 0.0, 0.0)
    assert len(path.points) == 5 and path.points[0][0] == pytest.approx(0.0505)
    path.clear()
    assert not path.points and path.take_changed()
