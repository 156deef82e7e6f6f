"""Polar references along curves ``r = f(phi)``: tracking, path following, regulation.

Every reference returns a `ReferenceSample` with ``z_d``, ``ż_d`` and ``z̈_d``
computed exactly from the curve's derivatives (docs/theory.md, "Path
following"): ``r_d = f(φ_d)``, ``ṙ_d = f′ φ̇_d``, ``r̈_d = f″ φ̇_d² + f′ φ̈_d``.
The heading is either held (``θ_d``, the paper's π/2) or the tangent of Eq. 42,
``θ_d = π/2 + φ_d − atan2(f′, f)``, with
``θ̇_d = φ̇_d (f² + 2f′² − f f″) / (f² + f′²)`` (Eq. 43) and ``θ̈_d`` from
differentiating that once more (which needs ``f‴``). The curves are in
`omni_polar_control.core.reference.curves`, the wheel-speed checks in
`omni_polar_control.core.reference.feasibility`.
"""

import enum
import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import unwrap_near
from omni_polar_control.core.reference.curves import third_derivative
from omni_polar_control.core.reference.feasibility import rim_speed_tuple
from omni_polar_control.core.types import ReferenceKind, ReferenceSample, floats3


class ThetaMode(enum.Enum):
    """How the desired heading is chosen."""

    FIXED = 0
    TANGENT = 1


# --- the polar state from (phi, phi_dot, phi_ddot) ---------------------------


class _Heading:
    """Desired heading; remembers the last tangent angle to unwrap atan2."""

    def __init__(self, theta_mode, theta_d):
        if not isinstance(theta_mode, ThetaMode):
            raise ParameterError("theta_mode", theta_mode, "must be a ThetaMode")
        self.mode = theta_mode
        self.theta_d = require_finite("theta_d", theta_d)
        self._psi = None

    def state(self, f, f1, f2, f3, phi, phi_dot, phi_ddot):
        if self.mode is ThetaMode.FIXED:
            return self.theta_d, 0.0, 0.0
        psi = math.atan2(f1, f)
        if self._psi is not None:
            psi = unwrap_near(psi, self._psi)
        self._psi = psi
        d = f * f + f1 * f1
        n = f * f + 2.0 * f1 * f1 - f * f2
        dn = 2.0 * f * f1 + 3.0 * f1 * f2 - f * f3
        dd = 2.0 * f * f1 + 2.0 * f1 * f2
        g = n / d
        dg = (dn * d - n * dd) / (d * d)
        return (
            0.5 * math.pi + phi - psi,
            phi_dot * g,
            phi_ddot * g + phi_dot * phi_dot * dg,
        )


def _polar_sample(curve, heading, t, phi, phi_dot, phi_ddot, kind, path_parameter, limit,
                  derivatives=None):
    # ``derivatives``: (f, f', f'') at phi when the caller already has them.
    f, f1, f2 = derivatives or (curve.f(phi), curve.df(phi), curve.ddf(phi))
    f3 = third_derivative(curve, phi) if heading.mode is ThetaMode.TANGENT else 0.0
    feasible = f > 0.0 and (f * f + f1 * f1) > 0.0
    if heading.mode is ThetaMode.TANGENT and not feasible:
        th = (math.nan, math.nan, math.nan)
    else:
        th = heading.state(f, f1, f2, f3, phi, phi_dot, phi_ddot)
    zd = (f1 * phi_dot, phi_dot, th[1])
    if feasible and limit is not None:
        rim = rim_speed_tuple(f, phi, th[0], zd[0], zd[1], zd[2], limit[1])
        feasible = max(abs(rim[0]), abs(rim[1]), abs(rim[2])) <= limit[0] * limit[2]
    return ReferenceSample(float(t), np.array((f, phi, th[0])), np.array(zd),
                           np.array((f2 * phi_dot * phi_dot + f1 * phi_ddot, phi_ddot, th[2])),
                           kind, path_parameter, bool(feasible))  # fmt: skip


def _limit_tuple(wheel_speed_limit, wheel_base, wheel_radius):
    if wheel_speed_limit is None:
        return None
    w = require_range("wheel_speed_limit", wheel_speed_limit, 0.0, low_open=True)
    return (w, require_range("wheel_base", wheel_base, 0.0, low_open=True),
            require_range("wheel_radius", wheel_radius, 0.0, low_open=True))


# --- references ---------------------------------------------------------------


class TrackingReference:
    """Trajectory tracking of a curve with ``φ_d(t) = φ₀ + ω t``.

    Parameters
    ----------
    curve : Curve
        Object with ``f``, ``df``, ``ddf`` (and ideally ``d3f``) of φ [m].
    phi0 : float
        φ_d at t = 0 [rad].
    omega : float
        φ̇_d [rad/s].
    theta_mode : ThetaMode
        Held heading or tangent heading (Eq. 42).
    theta_d : float
        The held heading [rad] (FIXED mode).
    wheel_speed_limit : float or None
        If given [rad/s], samples asking for a faster wheel are marked
        ``feasible = False``.
    wheel_base, wheel_radius : float
        ``L``, ``R`` [m] for that check.
    """

    kind = ReferenceKind.TRACKING

    def __init__(self, curve, phi0=0.0, omega=0.05, theta_mode=ThetaMode.FIXED,
                 theta_d=math.pi / 2, wheel_speed_limit=None, wheel_base=0.23,
                 wheel_radius=0.0508):
        self.curve = curve
        self.phi0 = require_finite("phi0", phi0)
        self.omega = require_finite("omega", omega)
        self._heading = _Heading(theta_mode, theta_d)
        self._limit = _limit_tuple(wheel_speed_limit, wheel_base, wheel_radius)

    @property
    def theta_mode(self):
        """The `ThetaMode`."""
        return self._heading.mode

    @property
    def theta_d(self):
        """The held heading [rad] (FIXED mode)."""
        return self._heading.theta_d

    def sample(self, t):
        """Return the `ReferenceSample` at time ``t`` [s]."""
        phi = self.phi0 + self.omega * t
        return _polar_sample(self.curve, self._heading, t, phi, self.omega, 0.0,
                             ReferenceKind.TRACKING, math.nan, self._limit)

    def advance(self, dt, speed_scale=1.0):
        """Do nothing: a tracking reference is a function of time only."""


class PathFollowingReference:
    """Path following: the path parameter φ_d advances at a speed the wheels allow.

    Give exactly one of ``phi_dot`` (constant φ̇_d, the paper's runs, φ̈_d = 0)
    or ``v_d`` (constant speed along the path: φ̇_d = v_d / sqrt(f² + f′²),
    Eq. 40, and φ̈_d = −f′ (f + f″) φ̇_d² / (f² + f′²), Eq. 41).

    ``advance(dt, speed_scale)`` moves φ_d forward by ``speed_scale`` times the
    nominal rate; the next `sample` reports rates scaled by the same factor,
    so ``ż_d`` is the derivative of the slowed reference (the scale is taken
    as constant over a step, so its own rate does not enter ``z̈_d``).

    Parameters
    ----------
    curve : Curve
    phi_dot : float or None
        Constant φ̇_d [rad/s].
    v_d : float or None
        Constant path speed [m/s] (negative runs backwards).
    phi0 : float
        Initial path parameter [rad].
    theta_mode, theta_d, wheel_speed_limit, wheel_base, wheel_radius
        As for `TrackingReference`.
    """

    kind = ReferenceKind.PATH_FOLLOWING

    def __init__(self, curve, phi_dot=None, v_d=None, phi0=0.0, theta_mode=ThetaMode.FIXED,
                 theta_d=math.pi / 2, wheel_speed_limit=None, wheel_base=0.23,
                 wheel_radius=0.0508):
        if (phi_dot is None) == (v_d is None):
            raise ParameterError("phi_dot/v_d", (phi_dot, v_d), "must give exactly one")
        self.curve = curve
        self.phi_dot = None if phi_dot is None else require_finite("phi_dot", phi_dot)
        self.v_d = None if v_d is None else require_finite("v_d", v_d)
        self.phi0 = require_finite("phi0", phi0)
        self._heading = _Heading(theta_mode, theta_d)
        self._limit = _limit_tuple(wheel_speed_limit, wheel_base, wheel_radius)
        self.reset()

    @property
    def theta_mode(self):
        """The `ThetaMode`."""
        return self._heading.mode

    @property
    def theta_d(self):
        """The held heading [rad] (FIXED mode)."""
        return self._heading.theta_d

    def reset(self, phi0=None):
        """Restart at ``phi0`` (default: the constructor's) with scale 1."""
        if phi0 is not None:
            self.phi0 = require_finite("phi0", phi0)
        self.phi = self.phi0
        self.scale = 1.0
        self.time = 0.0

    def nominal_rate(self, phi):
        """Return φ̇_d [rad/s] at parameter ``phi`` for speed scale 1."""
        if self.phi_dot is not None:
            return self.phi_dot
        f, f1 = self.curve.f(phi), self.curve.df(phi)
        return self.v_d / math.sqrt(f * f + f1 * f1)

    def advance(self, dt, speed_scale=1.0):
        """Move φ_d on by ``dt`` [s] at ``speed_scale`` ∈ [0, 1] of the nominal rate."""
        if not (isinstance(dt, float) and 0.0 <= dt < math.inf):  # checked path: rare
            dt = require_range("dt", dt, 0.0)
        if not (isinstance(speed_scale, float) and math.isfinite(speed_scale)):
            speed_scale = require_finite("speed_scale", speed_scale)
        s = min(1.0, max(0.0, speed_scale))
        self.scale = s
        self.time += dt
        if self.phi_dot is not None:
            self.phi += s * self.phi_dot * dt
            return
        # RK4: φ̇ depends on φ through the curve.
        rate = self.nominal_rate
        p = self.phi
        k1 = rate(p)
        k2 = rate(p + 0.5 * s * dt * k1)
        k3 = rate(p + 0.5 * s * dt * k2)
        k4 = rate(p + s * dt * k3)
        self.phi = p + s * dt * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0

    def sample(self, t):
        """Return the `ReferenceSample` at the current path parameter, stamped ``t`` [s]."""
        phi = self.phi
        derivatives = None
        if self.phi_dot is not None:
            rate, accel = self.scale * self.phi_dot, 0.0
        else:
            f, f1, f2 = derivatives = self.curve.f(phi), self.curve.df(phi), self.curve.ddf(phi)
            d = f * f + f1 * f1
            rate = self.scale * self.v_d / math.sqrt(d)
            accel = -f1 * (f + f2) * rate * rate / d
        return _polar_sample(self.curve, self._heading, t, phi, rate, accel,
                             ReferenceKind.PATH_FOLLOWING, phi, self._limit, derivatives)


class RegulationReference:
    """Hold a fixed polar pose ``z_goal = [r, φ, θ]`` [m, rad, rad]."""

    kind = ReferenceKind.REGULATION
    curve = None

    def __init__(self, z_goal):
        z = np.asarray(z_goal, dtype=float)
        if z.shape != (3,) or not np.all(np.isfinite(z)):
            raise ParameterError("z_goal", z_goal, "must be 3 finite numbers")
        self.z_goal = z

    def sample(self, t):
        """Return the constant `ReferenceSample` stamped ``t`` [s]."""
        z3 = np.zeros(3)
        return ReferenceSample(float(t), self.z_goal.copy(), z3, z3.copy(),
                               ReferenceKind.REGULATION)

    def advance(self, dt, speed_scale=1.0):
        """Do nothing: the goal does not move."""


def carry(z_d, z_d_dot, z_d_ddot, d):
    """Carry a reference sample ``d`` seconds along its own derivatives.

    ``z_d + ż_d d + z̈_d d²/2`` and ``ż_d + z̈_d d``: how the controller node
    and ``bag_report`` take a sample stamped at one instant to the instant a
    pose was measured (``d`` of a few periods, either sign).

    Parameters
    ----------
    z_d, z_d_dot, z_d_ddot : sequence of 3 float
        The sample [m, rad, rad] and its first two time derivatives.
    d : float
        Time to carry it [s].

    Returns
    -------
    z_d, z_d_dot : tuple of 3 float
    """
    # Plain floats (the controller node does this once per sample, before the law):
    # the same IEEE operations in the same order as on arrays, so the same values.
    (p0, p1, p2), (v0, v1, v2), (a0, a1, a2) = floats3(z_d), floats3(z_d_dot), floats3(z_d_ddot)
    return ((p0 + v0 * d + 0.5 * a0 * d * d, p1 + v1 * d + 0.5 * a1 * d * d,
             p2 + v2 * d + 0.5 * a2 * d * d),
            (v0 + a0 * d, v1 + a1 * d, v2 + a2 * d))
