"""The cmd_vel teleop reference without ROS (core/reference/velocity_reference.py).

A hand-set clock; the reference stepped every P = 10 ms as the trajectory node's
time base steps it. Limits: the defaults (0.3 m/s, 1 rad/s,
0.5 s timeout, bound 10): max_linear_accel 0.2 m/s^2, max_yaw_accel 1 rad/s^2.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.reference.curves import ellipse
from omni_polar_control.core.reference.references import TrackingReference
from omni_polar_control.core.reference.time_base import ReferenceTimeBase, RunState
from omni_polar_control.core.reference.velocity_reference import (
    VelocityLimits,
    VelocityReference,
    anchor_of,
    cartesian_state,
    polar_state,
    refused_component,
)

P = 0.01
LIM = VelocityLimits()


class Clock:
    def __init__(self, t=100.0):
        self.t = t

    def __call__(self):
        return self.t


def _ref(z=(0.01, 0.0, 0.0), z_dot=(0.0, 0.0, 0.0), limits=LIM):
    clock = Clock()
    ref = VelocityReference(limits, clock)
    ref.anchor(z, z_dot)
    return ref, clock


def _xy(sample):
    r, phi = sample.z_d[0], sample.z_d[1]
    return r * math.cos(phi), r * math.sin(phi)


def _run(ref, clock, seconds, command=None, every=0.05):
    """Step ``seconds``; send ``command`` every ``every`` s (None: send nothing)."""
    samples = []
    next_cmd = clock.t
    for _ in range(round(seconds / P)):
        if command is not None and clock.t >= next_cmd - 1e-9:
            assert ref.command(command) is None
            next_cmd += every
        clock.t += P
        ref.advance(P)
        samples.append(ref.sample(clock.t))
    return samples


def _speeds(samples):
    xy = np.array([_xy(s) for s in samples])
    return np.hypot(*np.diff(xy, axis=0).T) / P


# --- the polar form -------------------------------------------------------------------


def _cart(t):
    # A curve passing 4 mm from the pole, turning: x, y, theta and two rates, exact.
    return ((0.004 + 0.1 * t * t, 0.05 * t - 0.02, 0.3 * t + 0.1),
            (0.2 * t, 0.05, 0.3), (0.2, 0.0, 0.0))


def _polar_fd(t, h=1e-5):
    def z(tt):
        x, y, th = _cart(tt)[0]
        return np.array((math.hypot(x, y), math.atan2(y, x), th))

    return (z(t + h) - z(t - h)) / (2 * h), (z(t + h) - 2 * z(t) + z(t - h)) / (h * h)


@pytest.mark.parametrize("t", [0.0, 0.3, 0.4, 1.0])
def test_polar_rates_match_the_derivatives_of_the_polar_coordinates(t):
    # Near the pole too (r = 4.5 mm at t = 0.4, where phi' is about 11 rad/s).
    p, p_dot, p_ddot = _cart(t)
    z, z_dot, z_ddot = polar_state(p, p_dot, p_ddot, math.atan2(p[1], p[0]))
    fd1, fd2 = _polar_fd(t)
    assert z[0] == pytest.approx(math.hypot(p[0], p[1]))
    assert np.allclose(z_dot, fd1, rtol=1e-6, atol=1e-6)
    assert np.allclose(z_ddot, fd2, rtol=1e-4, atol=1e-3)


def test_cartesian_state_inverts_the_polar_form():
    p, p_dot, p_ddot = _cart(0.7)
    z, z_dot, _ = polar_state(p, p_dot, p_ddot, 0.0)
    q, q_dot = cartesian_state(z, z_dot)
    assert np.allclose(q, p) and np.allclose(q_dot, p_dot)


def test_at_the_pole_phi_is_kept_and_the_rates_are_finite():
    z, z_dot, z_ddot = polar_state((0.0, 0.0, 0.5), (0.0, 0.1, 0.2), (0.0, 0.3, 0.0), 1.25)
    assert z == (0.0, 1.25, 0.5)
    assert z_dot == pytest.approx((0.1, 0.0, 0.2)) and z_ddot == pytest.approx((0.3, 0.0, 0.0))
    z, z_dot, z_ddot = polar_state((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.3, 0.4, 0.0), 0.0)
    assert z_ddot == pytest.approx((0.5, 0.0, 0.0))


# --- integration and limits ------------------------------------------------------------


def test_forward_for_two_seconds_then_zero_moves_x_by_the_commanded_distance():
    # From the demo's start (r = 0.01 m, theta = 0): 0.1 m/s for 2 s, then a zero twist.
    ref, clock = _ref()
    s = _run(ref, clock, 2.0, (0.1, 0.0, 0.0)) + _run(ref, clock, 1.0, (0.0, 0.0, 0.0))
    x, y = _xy(s[-1])
    # Ramp-up loses v^2 / (2a) = 25 mm, the stop gains as much: 0.2 m exactly.
    assert x - 0.01 == pytest.approx(0.2, abs=1e-6) and y == pytest.approx(0.0, abs=1e-12)
    v = _speeds(s)
    assert max(v) <= 0.1 + 1e-9
    assert np.max(np.abs(np.diff(v))) / P <= LIM.max_linear_accel * (1 + 1e-6)
    assert s[-1].z_d_dot.tolist() == [0.0, 0.0, 0.0]


def test_sideways_from_the_pole_moves_y():
    # linear.y at theta = 0 from r = 0.01 m: tangential at first, phi' up to ~3 rad/s.
    ref, clock = _ref()
    s = _run(ref, clock, 2.0, (0.0, 0.1, 0.0)) + _run(ref, clock, 1.0, (0.0, 0.0, 0.0))
    x, y = _xy(s[-1])
    assert x == pytest.approx(0.01, abs=1e-9) and y == pytest.approx(0.2, abs=1e-6)
    assert all(np.all(np.isfinite(np.r_[m.z_d, m.z_d_dot, m.z_d_ddot])) for m in s)
    # The published rates are the derivatives of the published poses.
    for a, b in zip(s[5:40], s[6:41], strict=True):
        mid = 0.5 * (a.z_d_dot + b.z_d_dot)
        assert np.allclose((b.z_d - a.z_d) / P, mid, rtol=2e-2, atol=2e-3)


def test_the_body_command_turns_with_the_reference_heading():
    ref, clock = _ref(z=(0.2, 0.0, math.pi / 2))
    s = _run(ref, clock, 1.0, (0.1, 0.0, 0.0)) + _run(ref, clock, 0.5, (0.0, 0.0, 0.0))
    x, y = _xy(s[-1])
    assert x == pytest.approx(0.2, abs=1e-9) and y == pytest.approx(0.1, abs=1e-6)
    # And a yaw command: limited rate and acceleration, the heading integrates it.
    s = _run(ref, clock, 2.0, (0.0, 0.0, 5.0))
    rates = [m.z_d_dot[2] for m in s]
    assert max(rates) == pytest.approx(LIM.max_yaw_rate)
    assert np.max(np.abs(np.diff(rates))) <= LIM.max_yaw_accel * P * (1 + 1e-9)


def test_a_fast_command_is_clipped_to_the_speed_limit():
    ref, clock = _ref()
    s = _run(ref, clock, 3.0, (2.0, 2.0, 0.0))
    assert max(_speeds(s)) <= LIM.max_linear_speed * (1 + 1e-9)
    assert _speeds(s)[-1] == pytest.approx(LIM.max_linear_speed)
    x, y = _xy(s[-1])
    assert x - 0.01 == pytest.approx(y)  # along the commanded direction


def test_without_commands_it_decelerates_after_the_timeout_and_holds():
    ref, clock = _ref()
    _run(ref, clock, 2.0, (0.3, 0.0, 0.0))
    t_last = clock.t - 0.05 + P  # the last command's arrival (every 0.05 s)
    s = _run(ref, clock, 3.0)
    t = t_last + np.arange(1, len(s) + 1) * P + (clock.t - 3.0 - t_last)
    v = np.array([math.hypot(m.z_d_dot[0], m.z_d[0] * m.z_d_dot[1]) for m in s])
    rest = t[np.argmax(v < 1e-12)]
    assert rest - t_last <= LIM.timeout_s + 0.3 / LIM.max_linear_accel + 2 * P
    assert v[0] == pytest.approx(0.3)  # still moving inside the timeout
    assert np.max(np.abs(np.diff(v))) <= LIM.max_linear_accel * P * (1 + 1e-9)  # no jump
    held = [m.z_d for m in s if m.t > rest]
    assert held and all(np.array_equal(h, held[0]) for h in held)


@pytest.mark.parametrize("bad,name", [((math.nan, 0.0, 0.0), "linear.x"),
                                      ((0.0, math.inf, 0.0), "linear.y"),
                                      ((0.0, 0.0, -math.inf), "angular.z"),
                                      ((1e9, 0.0, 0.0), "linear.x"),
                                      ((0.0, 0.0, 10.5), "angular.z")])
def test_bad_commands_are_refused_by_name_and_do_not_move_it(bad, name):
    ref, clock = _ref()
    z0 = ref.sample(clock.t).z_d
    why = ref.command(bad)
    assert why is not None and why.startswith(name)
    assert refused_component(bad, LIM.command_bound) == why
    for _ in range(100):
        clock.t += P
        ref.advance(P)
        assert ref.command(bad) is not None
    assert np.array_equal(ref.sample(clock.t).z_d, z0) and ref.refused == 101


def test_a_refused_command_stops_a_moving_reference_within_the_limit():
    ref, clock = _ref()
    _run(ref, clock, 2.0, (0.3, 0.0, 0.0))
    assert ref.command((math.nan, 0.0, 0.0)) is not None
    s = _run(ref, clock, 2.0)
    v = _speeds(s)
    assert v[-1] == 0.0 and np.all(np.diff(v) <= 1e-9)
    assert v[0] > 0.29  # not a jump to rest: decelerating
    assert refused_component((10.0, -10.0, 0.0), 10.0) is None


def test_limits_are_checked_by_name():
    with pytest.raises(ParameterError, match="max_linear_accel"):
        VelocityLimits(max_linear_accel=0.0)
    with pytest.raises(ParameterError, match="timeout_s"):
        VelocityLimits(timeout_s=math.nan)
    assert LIM.stop_time() == pytest.approx(1.5)


# --- anchoring, with the time base -----------------------------------------------------


def _base_with(ref, clock, running=True):
    base = ReferenceTimeBase(ref, "ref", P, clock, clock, running=running)
    return base


def test_it_anchors_on_the_robot_pose_and_publishes_nothing_before():
    clock = Clock()
    base = None
    ref = VelocityReference(LIM, clock, lambda: anchor_of(base))
    base = _base_with(ref, clock)
    assert base.tick(clock.t) is None  # no pose known yet
    base.on_state((clock.t, (0.01, 0.0, 0.0)), 1.0, False, 0)
    clock.t += P
    s = base.tick(clock.t)
    assert s.z_d.tolist() == [0.01, 0.0, 0.0] and s.z_d_dot.tolist() == [0.0, 0.0, 0.0]
    assert ref.anchored and base.last_sample is s


def test_a_switch_from_a_trajectory_is_continuous_in_pose_and_rate():
    clock = Clock()
    track = TrackingReference(ellipse(0.2, 0.3), 0.0, 0.2)
    base = ReferenceTimeBase(track, "ellipse", P, clock, clock)
    base.tick(clock.t)
    for _ in range(150):
        clock.t += P
        last = base.tick(clock.t)
    base.switch(VelocityReference(LIM, clock, lambda: anchor_of(base)), "velocity")
    clock.t += P
    first = base.tick(clock.t)
    # One period on from the last trajectory sample, braking from its velocity (no
    # command): no jump in pose or velocity, within the acceleration limit.
    p0, v0 = cartesian_state(last.z_d, last.z_d_dot)
    p1, v1 = cartesian_state(first.z_d, first.z_d_dot)
    a = LIM.max_linear_accel
    assert math.dist(p1[:2], np.add(p0[:2], np.multiply(v0[:2], P))) <= 0.5 * a * P * P + 1e-12
    assert 0.0 < math.hypot(v0[0], v0[1]) - math.hypot(v1[0], v1[1]) <= a * P + 1e-12
    # With no command it comes to rest within the acceleration limit, and holds.
    xy = []
    for _ in range(200):
        clock.t += P
        xy.append(_xy(base.tick(clock.t)))
    v = np.hypot(*np.diff(np.array(xy), axis=0).T) / P
    assert v[-1] == 0.0 and np.max(np.abs(np.diff(v))) <= LIM.max_linear_accel * P * 1.01


def test_after_a_pause_it_leaves_the_held_pose_from_rest_and_wants_a_fresh_command():
    clock = Clock()
    base = None
    ref = VelocityReference(LIM, clock, lambda: anchor_of(base))
    base = _base_with(ref, clock)

    def step():  # the controller drives, the robot on its reference: a state, a tick
        clock.t += P
        z = (0.2, 0.0, 0.0) if base.last_sample is None else tuple(base.last_sample.z_d)
        base.on_state((clock.t, z), 1.0, False, 0)
        return base.tick(clock.t)

    step()
    for _ in range(50):
        ref.command((0.2, 0.0, 0.0))
        step()
    assert base.pause()
    held = step()
    base.start()
    assert base.state is RunState.RUNNING
    for _ in range(20):
        s = step()
    assert np.array_equal(s.z_d, held.z_d) and not np.any(s.z_d_dot)  # no stale command
    ref.command((0.2, 0.0, 0.0))
    s = step()
    assert 0.0 < s.z_d_dot[0] <= LIM.max_linear_accel * P + 1e-12  # from rest


def test_after_a_hold_it_goes_on_from_where_the_robot_coasted_to():
    # The controller holds 0 V (a command timeout); the robot coasts 40 mm on. When it
    # drives again the reference goes on from the robot's pose, at rest: not pulled back.
    from omni_polar_control.core.types import HoldReason

    clock = Clock()
    base = None
    ref = VelocityReference(LIM, clock, lambda: anchor_of(base))
    base = _base_with(ref, clock)
    pose = [0.2, 0.0, 0.0]

    def step(holds=False):
        clock.t += P
        base.on_state((clock.t, tuple(pose)), 1.0, holds, HoldReason.COMMAND_TIMEOUT
                      if holds else HoldReason.NONE)
        return base.tick(clock.t)

    step()
    for _ in range(100):
        ref.command((0.1, 0.0, 0.0))
        s = step()
        pose[0] = s.z_d[0]
    held = step(holds=True)
    assert base.state is RunState.HELD
    for _ in range(30):
        pose[0] += 0.04 / 30
        assert step(holds=True).z_d[0] == held.z_d[0]
    s = step()
    assert base.state is RunState.RUNNING
    assert s.z_d[0] == pytest.approx(pose[0]) and not np.any(s.z_d_dot)
    assert ref._cmd is None  # a fresh command is needed


def test_phi_d_is_the_branch_nearest_the_robot():
    # Reference and robot passed the pole on either side: their phi a turn apart. The
    # published phi_d is the one within pi of the robot's, so the law's phi - phi_d is small.
    robot = [(0.01, 2 * math.pi + 0.1, 0.0)]
    clock = Clock()
    ref = VelocityReference(LIM, clock, robot=lambda: robot[0])
    ref.anchor((0.01, 0.0, 0.0))
    assert ref.sample(clock.t).z_d[1] == pytest.approx(2 * math.pi)
    robot[0] = None
    assert ref.sample(clock.t).z_d[1] == pytest.approx(2 * math.pi)  # then its own, continuous
