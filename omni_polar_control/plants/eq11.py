"""The paper's plant: three independent drives (Eq. 11) carrying the body (Eq. 2).

Each wheel follows ``omega' = alpha U - beta omega - f`` with alpha, beta from
a `ParamSchedule` (common to the three drives) and f per wheel. Two friction
modes (`Friction`): ``CONSTANT`` is Eq. 11 as printed (f a constant term of
either sign, what the paper's simulations use); ``COULOMB`` makes f a
friction torque against the motion, ``f sign(omega)``, with stiction: a
wheel at rest stays at rest while ``|alpha U| <= f``, and friction stops a
wheel at zero instead of reversing it.

Integration, over substeps of at most ``substep_s`` with U held (ZOH):

- Wheels: exact. With ``a = alpha U - f_eff`` constant over a substep,
  ``omega(s) = omega0 E(s) + a phi(s)`` and ``q(s) - q0 = omega0 phi(s) + a psi(s)``
  with ``E = exp(-beta s)``, ``phi = (1 - E) / beta``, ``psi = (s - phi) / beta``
  (series near ``beta s = 0``). A Coulomb stop inside a substep is found in
  closed form and the wheel restarts (or sticks) for the rest of it.
- Heading: exact, ``theta`` is linear in the wheel angles (Eq. 2, third row).
- Position: ``integral of R(theta(s)) b(s) ds`` by two-point Gauss quadrature on
  the exact ``theta(s)`` and body twist ``b(s)`` (both closed form), so the
  local error is O(h^5) with two sin/cos pairs per substep (RK4 needs four);
  a substep in which a wheel stops uses the constant-twist SE(2) step instead.

Slip: wheel i's rim moves the ground by ``(1 - slip_i) R omega_i``; the wheel
angles (the encoders) keep the full turn. Acceleration noise: white, standard
deviation ``accel_noise`` [rad/s²], redrawn per wheel and substep.

Everything inside a step is Python floats: numpy on 3-vectors costs more
than the arithmetic (the offline simulator steps this 10^5 times a run).
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.odometry import arc_chord
from omni_polar_control.plants.base import Plant, PlantKind, PlantState, StepClock
from omni_polar_control.plants.eq11_wheel import basis, coulomb_wheel
from omni_polar_control.plants.motor import MotorParams, ParamSchedule

_SQ3 = 1.0 / math.sqrt(3.0)
_new_tuple = tuple.__new__
_GAUSS = (0.5 - 0.5 * _SQ3, 0.5 + 0.5 * _SQ3)  # two-point Gauss nodes on [0, 1]


class Friction(enum.Enum):
    """How f of Eq. 11 acts."""

    CONSTANT = "constant"  # Eq. 11 as printed: a constant term (either sign)
    COULOMB = "coulomb"    # f >= 0 against the motion; stiction at rest


@dataclass(frozen=True)
class Eq11Config:
    """Parameters of the Eq. 11 plant.

    Attributes
    ----------
    geometry : Geometry
        L, R [m] of the true platform.
    motor : MotorParams or ParamSchedule
        True alpha [rad/(s² V)], beta [1/s] (a schedule: piecewise constant in time).
    f : tuple of 3 float
        f per wheel [rad/s²] (>= 0 for ``COULOMB``).
    friction : Friction
    slip : tuple of 3 float
        Fraction in [0, 1) of each wheel's rim speed lost at the ground.
    accel_noise : float
        Standard deviation [rad/s²] of white noise on each wheel's acceleration, >= 0.
    substep_s : float
        Largest integration substep [s], > 0 (each step is split evenly).
    """

    geometry: Geometry = field(default_factory=Geometry)
    motor: object = field(default_factory=MotorParams)
    f: tuple = (0.0, 0.0, 0.0)
    friction: Friction = Friction.CONSTANT
    slip: tuple = (0.0, 0.0, 0.0)
    accel_noise: float = 0.0
    substep_s: float = 0.001

    def __post_init__(self):
        if not isinstance(self.motor, (MotorParams, ParamSchedule)):
            raise ParameterError("motor", self.motor, "must be MotorParams or ParamSchedule")
        if not isinstance(self.friction, Friction):
            raise ParameterError("friction", self.friction, "must be a Friction")
        _check_f(self.f, self.friction)
        if len(self.slip) != 3:
            raise ParameterError("slip", self.slip, "must have 3 entries")
        for i, s in enumerate(self.slip):
            require_range(f"slip[{i}]", s, 0.0, 1.0, high_open=True)
        require_range("accel_noise", self.accel_noise, 0.0)
        require_range("substep_s", self.substep_s, 0.0, low_open=True)

    def schedule(self):
        """Return the alpha, beta schedule (a constant one for plain `MotorParams`)."""
        m = self.motor
        return m if isinstance(m, ParamSchedule) else ParamSchedule(m)


def _check_f(f, friction):
    """Return ``f`` as 3 floats; finite, and >= 0 for Coulomb friction."""
    try:
        out = (float(f),) * 3 if np.ndim(f) == 0 else tuple(float(v) for v in f)
    except (TypeError, ValueError):
        raise ParameterError("f", f, "must be a number or 3 numbers [rad/s^2]") from None
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise ParameterError("f", f, "must be a finite number or 3 of them [rad/s^2]")
    if friction is Friction.COULOMB and min(out) < 0.0:
        raise ParameterError("f", f, "must be >= 0 for Coulomb friction")
    return out


class Eq11Plant(Plant):
    """The Eq. 11 plant (see the module docstring).

    Parameters
    ----------
    config : Eq11Config or None
        None = the defaults (alpha = beta = 0.4, f = 0, constant mode).
    initial_pose : tuple of 3 float
        ``(x, y, theta)`` [m, m, rad] at rest, time 0.
    seed : int
        Seed of the acceleration noise.
    """

    kind = PlantKind.EQ11

    def __init__(self, config=None, initial_pose=(0.0, 0.0, 0.0), seed=0):
        c = self.config = config if config is not None else Eq11Config()
        self.schedule = c.schedule()
        base = self.schedule.base
        self._ab = None if self.schedule.intervals else (float(base.alpha), float(base.beta))
        big_r = c.geometry.R
        self._g = tuple(big_r * (1.0 - float(s)) for s in c.slip)
        self._k3 = 1.0 / (3.0 * c.geometry.L)
        self._coulomb = c.friction is Friction.COULOMB
        self._f = _check_f(c.f, c.friction)
        self._seed = seed
        self._rng = None  # created at the first noisy substep: it costs more than a step
        self._cache = (None, None, None)  # (beta, h) -> the exponential basis, see _bases
        self.reset(initial_pose)

    # --- the Plant interface ------------------------------------------------------
    def reset(self, pose, t=0.0):
        """Put the body at rest at ``pose`` = ``(x, y, theta)`` [m, m, rad]; clock to ``t`` [s].

        The wheel angles restart at 0 (the counters do too).
        """
        x, y, th = (float(v) for v in pose)
        self._x, self._y, self._th = x, y, th
        self._w = [0.0, 0.0, 0.0]
        self._q = [0.0, 0.0, 0.0]
        self._vel = (0.0, 0.0, 0.0)
        self._clock = StepClock(t)

    @property
    def t(self):
        """The plant's time [s]."""
        return self._clock.t

    def wheel_angles(self):
        """Return the wheel angles [rad], shape (3,)."""
        return np.array(self._q)

    def wheel_speeds(self):
        """Return the wheel speeds [rad/s], shape (3,)."""
        return np.array(self._w)

    def pose(self):
        """Return the true pose ``(x, y, theta)`` [m, m, rad] (theta unwrapped), shape (3,)."""
        return np.array((self._x, self._y, self._th))

    def body_velocity(self):
        """Return ``(x', y', theta')`` [m/s, m/s, rad/s] at the end of the last step."""
        return np.array(self._vel)

    def state(self):
        """Return the `PlantState` as floats."""
        q, w = self._q, self._w
        # tuple.__new__ skips the named tuple's Python-level __new__ (half the cost).
        return _new_tuple(PlantState, (self.t, self._x, self._y, self._th, q[0], q[1], q[2],
                                       w[0], w[1], w[2]))

    # --- Eq. 11 specifics -------------------------------------------------------
    @property
    def disturbance(self):
        """The f per wheel [rad/s²] now in force."""
        return self._f

    def set_disturbance(self, f):
        """Set f [rad/s²] (a number or 3) for the following steps (a random disturbance)."""
        self._f = _check_f(f, self.config.friction)

    def params_at(self, t):
        """Return the true ``(alpha, beta)`` in force at ``t`` [s]."""
        return self._ab if self._ab is not None else self.schedule.at(t)

    def _bases(self, beta, h):
        """Compute and cache ``(beta, h, bases at h and at the two Gauss nodes)``."""
        self._cache = (beta, h, (basis(beta, h), basis(beta, _GAUSS[0] * h),
                                 basis(beta, _GAUSS[1] * h)))
        return self._cache

    def step(self, volts, dt):
        """Advance ``dt`` [s] with ``volts`` (3 numbers [V]) held constant.

        Raises
        ------
        ParameterError
            For ``dt < 0``.
        """
        if not dt > 0.0:
            if dt == 0.0:
                return
            raise ParameterError("dt", dt, "must be >= 0")
        t0, changed = self._clock.start_step(dt)
        if changed:
            n = max(1, math.ceil(dt / self.config.substep_s - 1e-9))
            self._nh = (n, dt / n)
        u1, u2, u3 = float(volts[0]), float(volts[1]), float(volts[2])
        n, h = self._nh
        g1, g2, g3 = self._g
        k3 = self._k3
        f1, f2, f3 = self._f
        w1, w2, w3 = self._w
        q1, q2, q3 = self._q
        x, y, th = self._x, self._y, self._th
        noise = self.config.accel_noise
        for j in range(n):
            alpha, beta = self._ab if self._ab is not None else self.schedule.at(t0 + j * h)
            cache = self._cache
            if cache[0] != beta or cache[1] != h:
                cache = self._bases(beta, h)
            (eh, ph, sh), (e_a, p_a, s_a), (e_b, p_b, s_b) = cache[2]
            d1, d2, d3 = alpha * u1, alpha * u2, alpha * u3
            if noise > 0.0:
                if self._rng is None:
                    self._rng = np.random.default_rng(self._seed)
                n1, n2, n3 = self._rng.normal(0.0, noise, 3).tolist()
                d1, d2, d3 = d1 + n1, d2 + n2, d3 + n3
            smooth = True
            if self._coulomb:
                w1e, dq1, a1, s1 = coulomb_wheel(w1, d1, f1, beta, h, eh, ph, sh)
                w2e, dq2, a2, s2 = coulomb_wheel(w2, d2, f2, beta, h, eh, ph, sh)
                w3e, dq3, a3, s3 = coulomb_wheel(w3, d3, f3, beta, h, eh, ph, sh)
                smooth = s1 and s2 and s3
            else:
                a1, a2, a3 = d1 - f1, d2 - f2, d3 - f3
                w1e, w2e, w3e = w1 * eh + a1 * ph, w2 * eh + a2 * ph, w3 * eh + a3 * ph
                dq1, dq2, dq3 = w1 * ph + a1 * sh, w2 * ph + a2 * sh, w3 * ph + a3 * sh
            v1, v2, v3 = g1 * dq1, g2 * dq2, g3 * dq3  # ground travel of each rim [m]
            dth = k3 * (v1 + v2 + v3)
            if smooth:
                # Body twist b(s) = B (g w(s)) = b_w E(s) + b_a phi(s); theta(s) = th +
                # om_w phi(s) + om_a psi(s), both exact: Gauss on R(theta(s)) b(s).
                r1, r2, r3 = g1 * w1, g2 * w2, g3 * w3
                c1, c2, c3 = g1 * a1, g2 * a2, g3 * a3
                bwx, bwy, om_w = _SQ3 * (r3 - r2), (2.0 * r1 - r2 - r3) / 3.0, k3 * (r1 + r2 + r3)
                bax, bay, om_a = _SQ3 * (c3 - c2), (2.0 * c1 - c2 - c3) / 3.0, k3 * (c1 + c2 + c3)
                bx, by = bwx * e_a + bax * p_a, bwy * e_a + bay * p_a
                ang = th + om_w * p_a + om_a * s_a
                c, s = math.cos(ang), math.sin(ang)
                sx, sy = c * bx - s * by, s * bx + c * by
                bx, by = bwx * e_b + bax * p_b, bwy * e_b + bay * p_b
                ang = th + om_w * p_b + om_a * s_b
                c, s = math.cos(ang), math.sin(ang)
                x += 0.5 * h * (sx + c * bx - s * by)
                y += 0.5 * h * (sy + s * bx + c * by)
            else:
                # A wheel stopped inside the substep: constant twist over it (exact on SE(2)).
                lx, ly = arc_chord(_SQ3 * (v3 - v2), (2.0 * v1 - v2 - v3) / 3.0, dth)
                c, s = math.cos(th), math.sin(th)
                x += c * lx - s * ly
                y += s * lx + c * ly
            th += dth
            q1, q2, q3 = q1 + dq1, q2 + dq2, q3 + dq3
            w1, w2, w3 = w1e, w2e, w3e
        self._x, self._y, self._th = x, y, th
        self._w = [w1, w2, w3]
        self._q = [q1, q2, q3]
        r1, r2, r3 = g1 * w1, g2 * w2, g3 * w3
        bx, by = _SQ3 * (r3 - r2), (2.0 * r1 - r2 - r3) / 3.0
        c, s = math.cos(th), math.sin(th)
        self._vel = (c * bx - s * by, s * bx + c * by, k3 * (r1 + r2 + r3))
        self._clock.end_step()
