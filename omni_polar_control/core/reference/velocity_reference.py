"""A reference driven by velocity commands (cmd_vel teleop), limited in speed and acceleration.

No ROS here: the trajectory node converts each ``cmd_vel`` message into
`VelocityReference.command` and runs the reference through its time base
like any other (`time_base.ReferenceTimeBase`).

The command is a body-frame twist ``(v_x, v_y, w)`` [m/s, m/s, rad/s]
(``linear.x`` forward, ``linear.y`` to the left, ``angular.z`` yaw, as
REP-103's ``base_link``). Each `advance` turns it into the ``odom`` frame
through the *reference's* heading, clips it to ``max_linear_speed`` (the
planar speed) and ``max_yaw_rate``, and moves the reference's Cartesian
velocity toward it by at most ``max_linear_accel dt`` and
``max_yaw_accel dt`` (the planar acceleration, limited in the odom frame, as
the robot feels it). Over a step the acceleration is constant, so the pose
is integrated exactly: ``p += v dt + a dt^2 / 2``.

With no command for ``timeout_s`` (judged on the injected clock: the node's,
at the commands' arrival), and after a refused one (not finite, or a
component beyond ``command_bound``: `refused_component`), the target is
zero: the reference decelerates to rest within the acceleration limits (at
most `VelocityLimits.stop_time`) and then holds its pose. It never jumps.

Where it starts: a new (or reset) reference anchors at its first `advance`
or `sample` on what ``origin()`` gives (`anchor_of`: the time base's last
published sample, pose and rates, so a switch from a trajectory is
continuous; before any, the robot's pose at rest). After a pause or a hold it
goes on from where the robot stands (`rejoin_at`, the time base's rejoin: with
the drives off the robot coasted on, and pulling it back to the held pose
would be a lurch the operator did not ask for), from rest (`resume`), on a
fresh command.

The sample has the form of every other reference: polar ``z_d``, ``ż_d``,
``z̈_d`` about the pole, from the Cartesian state through the one polar
transform (`omni_polar_control.core.kinematics.PolarFrame`, `polar_state`):
the rim speeds ``P(θ) p'`` read back through ``T(r, δ)^-1``. Anywhere off the
pole that is exact; within `POLE_M` of it, where φ is undefined, φ keeps its
last value and ``ż_d = (|p'|, 0, θ')`` (as `odometry.DeadReckoning.polar_rates`).
Driving close by the pole, φ_d turns fast (``φ̇ = v_t / r``) and goes round
by π on a pass through it, as the robot's own φ does: the polar laws'
small-r guard (``r_min``) is what handles that, here as for any reference.
The laws take ``φ − φ_d`` as it is (unwrapped): so that reference and robot
never end up a turn apart (passing the pole on either side of it), φ_d is the
branch nearest the robot's φ (``robot()``) when that is known.
"""

import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import require_finite, require_range
from omni_polar_control.core.kinematics import PolarFrame, polar_of_offset
from omni_polar_control.core.types import ReferenceKind, ReferenceSample, floats3

#: [m] nearer the pole than this, φ is undefined: it keeps its last value.
POLE_M = 1e-9
#: The wheel distance in the transforms below: it cancels (``T z' = P p'``), any value > 0.
_L = 1.0
COMPONENTS = ("linear.x", "linear.y", "angular.z")


@dataclass(frozen=True)
class VelocityLimits:
    """Limits of a `VelocityReference`.

    Attributes
    ----------
    max_linear_speed : float
        Planar speed [m/s] > 0; faster commands are clipped to it.
    max_yaw_rate : float
        |w| [rad/s] > 0; clipped.
    max_linear_accel : float
        Planar acceleration [m/s^2] > 0. The default, 0.2, leaves the 24 V drives of the
        demo robot (14.2 kg) a margin: at 0.5 they saturated, the robot lagged 7 mm and
        overshot the stop by 6 mm.
    max_yaw_accel : float
        Yaw acceleration [rad/s^2] > 0.
    timeout_s : float
        No command this long [s] > 0: decelerate to rest.
    command_bound : float
        A component beyond ±this [m/s or rad/s] > 0 is refused, not clipped.
    """

    max_linear_speed: float = 0.3
    max_yaw_rate: float = 1.0
    max_linear_accel: float = 0.2
    max_yaw_accel: float = 1.0
    timeout_s: float = 0.5
    command_bound: float = 10.0

    def __post_init__(self):
        for name in ("max_linear_speed", "max_yaw_rate", "max_linear_accel", "max_yaw_accel",
                     "timeout_s", "command_bound"):
            require_range(name, getattr(self, name), 0.0, low_open=True)

    def stop_time(self):
        """Return the longest time [s] from the fastest motion to rest."""
        return max(self.max_linear_speed / self.max_linear_accel,
                   self.max_yaw_rate / self.max_yaw_accel)


def refused_component(command, bound):
    """Return why the twist ``command`` is refused (naming its component), or None.

    Parameters
    ----------
    command : sequence of 3 float
        ``(linear.x, linear.y, angular.z)`` [m/s, m/s, rad/s].
    bound : float
        Largest |component| accepted [m/s or rad/s].
    """
    for name, value in zip(COMPONENTS, command, strict=True):
        if not math.isfinite(value):
            return f"{name} = {value} is not finite"
        if abs(value) > bound:
            return f"{name} = {value:g} is beyond the bound {bound:g}"
    return None


def polar_state(p, p_dot, p_ddot, phi_near):
    """Return ``(z, z', z'')`` of a Cartesian state about the pole.

    Parameters
    ----------
    p, p_dot, p_ddot : sequence of 3 float
        ``(x, y, θ)`` [m, m, rad] relative to the pole, and its two rates.
    phi_near : float
        φ [rad] the result's branch is nearest to (kept at the pole).

    Returns
    -------
    z, z_dot, z_ddot : tuple of 3 float
        ``(r, φ, θ)`` [m, rad, rad] and its rates [/s, /s²].
    """
    x, y, th = p
    th_dot = p_dot[2]
    r, phi = polar_of_offset(x, y, phi_near)
    if r < POLE_M:
        speed = math.hypot(p_dot[0], p_dot[1])
        along = math.hypot(p_ddot[0], p_ddot[1]) if speed == 0.0 else \
            (p_dot[0] * p_ddot[0] + p_dot[1] * p_ddot[1]) / speed
        return (r, phi, th), (speed, 0.0, th_dot), (along, 0.0, p_ddot[2])
    body = PolarFrame(1.0, th, _L)           # T(1, θ) = P(θ) of Eq. 1
    polar = PolarFrame(r, th - phi, _L)      # T(r, δ)
    rim = body.t(p_dot)                      # R ω = P p'
    z_dot = polar.t_inv(rim)                 # z' = T^-1 P p'
    # z'' = T^-1 (P' p' + P p'') + (T^-1)' P p'
    a0, a1, a2 = body.t_dot(0.0, th_dot, p_dot)
    b0, b1, b2 = body.t(p_ddot)
    c0, c1, c2 = polar.t_inv((a0 + b0, a1 + b1, a2 + b2))
    d0, d1, d2 = polar.t_inv_dot(z_dot[0], z_dot[2] - z_dot[1], rim)
    return (r, phi, th), z_dot, (c0 + d0, c1 + d1, c2 + d2)


def cartesian_state(z, z_dot):
    """Return ``(p, p')`` of a polar pose and its rate (`polar_state`'s first two, inverted)."""
    r, phi, th = floats3(z)
    rim = PolarFrame(r, th - phi, _L).t(floats3(z_dot))     # R ω = T z'
    return (r * math.cos(phi), r * math.sin(phi), th), PolarFrame(1.0, th, _L).t_inv(rim)


def anchor_of(base):
    """Return ``(z, z')`` a new velocity reference starts from, or None (nothing known yet).

    ``base`` (a `time_base.ReferenceTimeBase`): its last published sample if
    any (continuous with what the controller follows), else the robot's pose
    at rest.
    """
    last = getattr(base, "last_sample", None)
    if last is not None:
        return last.z_d, last.z_d_dot
    if base.pose_z is not None:
        return base.pose_z, (0.0, 0.0, 0.0)
    return None


def _limited(target, current, step):
    """Return the change toward ``target`` from ``current`` (2-vectors), at most ``step`` long."""
    d0, d1 = target[0] - current[0], target[1] - current[1]
    n = math.hypot(d0, d1)
    if n > step:
        k = step / n
        return d0 * k, d1 * k
    return d0, d1


class VelocityReference:
    """The cmd_vel teleop reference (see the module doc).

    Parameters
    ----------
    limits : VelocityLimits
    clock : callable
        ``clock() -> float`` [s]: the commands' arrival times and the timeout count on it.
    origin : callable, optional
        ``origin() -> (z, z') or None``: where it anchors (`anchor_of`).
    robot : callable, optional
        ``robot() -> z or None``: the robot's latest pose, whose φ picks φ_d's branch.
    """

    kind = ReferenceKind.TRACKING
    curve = None

    def __init__(self, limits, clock, origin=None, robot=None):
        self.limits = limits
        self._clock = clock
        self.origin = origin
        self.robot = robot
        self.refused = 0  # commands refused so far
        self.reset()

    def reset(self):
        """Forget the pose (anchor again on the next step) and the command."""
        self._p = None
        self._v = [0.0, 0.0, 0.0]
        self._a = [0.0, 0.0, 0.0]
        self._phi = 0.0
        self._cmd = None
        self._cmd_time = -math.inf

    @property
    def anchored(self):
        """True once the reference has a pose."""
        return self._p is not None

    def anchor(self, z, z_dot=(0.0, 0.0, 0.0)):
        """Start from the polar pose ``z`` [m, rad, rad] moving at ``z_dot``."""
        z = [require_finite("z", v) for v in floats3(z)]
        z_dot = [require_finite("z_dot", v) for v in floats3(z_dot)]
        p, v = cartesian_state(z, z_dot)
        self._p, self._v, self._a = list(p), list(v), [0.0, 0.0, 0.0]
        self._phi = z[1]

    def _ensure_anchored(self):
        if self._p is None and self.origin is not None:
            got = self.origin()
            if got is not None:
                self.anchor(*got)
        return self._p is not None

    def command(self, twist):
        """Take a body-frame command ``(v_x, v_y, w)``; return None, or why it was refused.

        A refused command (`refused_component`) stops the reference (decelerating).
        """
        values = tuple(float(v) for v in twist)
        why = refused_component(values, self.limits.command_bound)
        if why is not None:
            self.refuse()
            return why
        self._cmd, self._cmd_time = values, self._clock()
        return None

    def refuse(self):
        """Count a refused command and stop: the target becomes zero (decelerating)."""
        self.refused += 1
        self._cmd = None

    def _target(self):
        """Return the world-frame target velocity ``(x', y', θ')``, clipped."""
        cmd = self._cmd
        if cmd is None or self._clock() - self._cmd_time > self.limits.timeout_s:
            self._cmd = None
            return 0.0, 0.0, 0.0
        u, v, w = cmd
        c, s = math.cos(self._p[2]), math.sin(self._p[2])
        tx, ty = c * u - s * v, s * u + c * v
        n = math.hypot(tx, ty)
        vmax = self.limits.max_linear_speed
        if n > vmax:
            tx, ty = tx * vmax / n, ty * vmax / n
        wmax = self.limits.max_yaw_rate
        return tx, ty, min(wmax, max(-wmax, w))

    def advance(self, dt, speed_scale=1.0):
        """Move on by ``dt`` [s] toward the command, within the limits (``speed_scale`` unused).

        The limits are the operator's: the controller's speed scale is not followed.
        """
        dt = require_range("dt", dt, 0.0)
        if dt == 0.0 or not self._ensure_anchored():
            return
        lim = self.limits
        t0, t1, t2 = self._target()
        v = self._v
        d0, d1 = _limited((t0, t1), v, lim.max_linear_accel * dt)
        d2 = min(lim.max_yaw_accel * dt, max(-lim.max_yaw_accel * dt, t2 - v[2]))
        p = self._p
        for i, d in enumerate((d0, d1, d2)):
            p[i] += (v[i] + 0.5 * d) * dt  # constant acceleration d / dt over the step
            v[i] += d
            self._a[i] = d / dt

    def rejoin_at(self, z):
        """Go on from the robot's pose ``z`` [m, rad, rad] at rest (after a pause or hold)."""
        self.anchor(z)
        self._cmd = None

    def resume(self, _t):
        """Leave the held pose from rest (after a pause or hold): a fresh command is needed."""
        self._v = [0.0, 0.0, 0.0]
        self._a = [0.0, 0.0, 0.0]
        self._cmd = None

    def speed(self):
        """Return ``(planar speed [m/s], |yaw rate| [rad/s])`` of the reference."""
        return math.hypot(self._v[0], self._v[1]), abs(self._v[2])

    def sample(self, t):
        """Return the `ReferenceSample` stamped ``t`` [s], or None before it has a pose."""
        if not self._ensure_anchored():
            return None
        robot = None if self.robot is None else self.robot()
        near = self._phi if robot is None or not math.isfinite(robot[1]) else float(robot[1])
        z, z_dot, z_ddot = polar_state(self._p, self._v, self._a, near)
        self._phi = z[1]
        return ReferenceSample(float(t), np.array(z), np.array(z_dot), np.array(z_ddot),
                               ReferenceKind.TRACKING, math.nan, True)
