"""Gearhead backlash and DAC offset, around any platform plant.

`DriveTrain` wraps a rigid-body or multibody plant. Each drive applies
``U_i + dac_offset[i]`` (the DAC's error). Each gearhead has a play ``b_i``
(``PlatformParams.backlash``, [rad] at the wheel) between the motor, where
the encoder sits, and the wheel: the gap ``g_i`` = motor angle - wheel angle
lies in ``[-b_i / 2, b_i / 2]``, and the encoder reads ``q_i + g_i``.

While the motor's torque (the sign of its current, ``U_i - N k_e,i omega_i``)
presses the teeth on the side the gap is at, the wheel is driven as without
play. When it turns the other way, the motor crosses the play first: the wheel
gets no motor current meanwhile (the inner plant is given the back-EMF voltage
``N k_e,i omega_i``: only the viscous and Coulomb friction act on it), and
the rotor, `ROTOR_SHARE` of the wheel's inertia ``J_i``, crosses under the
drive's torque ``g_i (U_i - N k_e,i omega_i)`` (``g_i`` = the drive's gain per
volt), from its speed relative to the wheel. The teeth meet at the crossing's
end (a plastic impact: the relative speed is lost) and drive again from
there, within the same step. The whole ``J_i`` stays on the inner plant's
wheel: the rotor's share rides along with the wheel while the teeth are apart,
a small error against the play's effect, the wheel's lost drive.

Zero play and zero offset pass every call through unchanged (`make_plant`
wraps a plant only if either is non-zero).
"""

import math

import numpy as np

from omni_polar_control.plants.base import Plant, PlantState

ROTOR_SHARE = 0.9  # of the wheel-side inertia J: a gear-20 rotor dominates it


class DriveTrain(Plant):
    """A platform plant behind gearheads with play and drives with offsets.

    Parameters
    ----------
    inner : Plant
        The rigid-body or multibody plant (its ``params`` a `PlatformParams`).
    """

    def __init__(self, inner):
        p = inner.params
        self.inner, self.params, self.kind = inner, p, getattr(inner, "kind", None)
        self._offset = tuple(float(v) for v in p.dac_offset)
        self._half = tuple(0.5 * float(b) for b in p.backlash)
        n, r_a = p.gear_ratio, p.armature_resistance
        self._nke = tuple(n * p.emf_constant * f for f in p.emf_factors)
        self._gain = tuple(n * p.torque_constant * p.wheel_factor("gain", i) / r_a
                           for i in range(3))
        self._rotor = tuple(ROTOR_SHARE * p.wheel_inertia * f for f in p.inertia_factors)
        self._reset_gaps()

    def _reset_gaps(self):
        # The teeth start pressed forward: a robot at rest after driving forward.
        self._gap = list(self._half)
        self._gap_speed = [0.0, 0.0, 0.0]

    def reset(self, pose, t=0.0):
        """Reset the inner plant to ``pose`` at ``t`` [s]; the gaps to their forward side."""
        self.inner.reset(pose, t)
        self._reset_gaps()

    @property
    def t(self):
        """The plant's time [s]."""
        return self.inner.t

    def gaps(self):
        """Return the gaps ``g_i`` = motor angle - wheel angle [rad], shape (3,)."""
        return np.array(self._gap)

    def wheel_angles(self):
        """Return the angles the encoders read (the motors', at the wheel) [rad], shape (3,)."""
        return self.inner.wheel_angles() + np.array(self._gap)

    def wheel_speeds(self):
        """Return the motors' speeds at the wheel [rad/s], shape (3,)."""
        return self.inner.wheel_speeds() + np.array(self._gap_speed)

    def pose(self):
        """Return the true pose ``(x, y, theta)`` [m, m, rad], shape (3,)."""
        return self.inner.pose()

    def body_velocity(self):
        """Return ``(x', y', theta')`` [m/s, m/s, rad/s] in ``odom``, shape (3,)."""
        return self.inner.body_velocity()

    def state(self):
        """Return the `PlantState`, the wheel angles and speeds the motors'."""
        s = self.inner.state()
        g, v = self._gap, self._gap_speed
        return PlantState(s.t, s.x, s.y, s.theta, s.q1 + g[0], s.q2 + g[1], s.q3 + g[2],
                          s.w1 + v[0], s.w2 + v[1], s.w3 + v[2])

    def step(self, volts, dt):
        """Advance ``dt`` [s] with ``volts`` (3 [V]) held: offsets added, the play crossed."""
        u = [float(v) + o for v, o in zip(volts, self._offset)]
        if not any(self._half):
            self.inner.step(u, dt)
            return
        omega = self.inner.wheel_speeds()
        free = [self._nke[i] * float(omega[i]) for i in range(3)]
        # Per wheel: how long the motor drives nothing in this step (0 = engaged all along).
        idle = [self._cross(i, u[i] - free[i], dt) for i in range(3)]
        t = 0.0
        for cut in sorted(set(x for x in idle if 0.0 < x < dt)) + [dt]:
            seg = [free[i] if idle[i] > t else u[i] for i in range(3)]
            self.inner.step(seg, cut - t)
            t = cut

    def _cross(self, i, excess, dt):
        """Move gap ``i`` over ``dt`` under the motor's ``excess`` voltage; return the idle time.

        ``excess`` = ``U_i - N k_e,i omega_i``: its sign is the side the motor
        presses; the idle time is how long the teeth are apart in this step.
        """
        half = self._half[i]
        if half == 0.0 or excess == 0.0:
            return 0.0
        side = math.copysign(half, excess)
        g, v = self._gap[i], self._gap_speed[i]
        if g == side:
            return 0.0
        a = self._gain[i] * excess / self._rotor[i]      # [rad/s²] relative to the wheel
        dist = side - g                                   # same sign as a
        # Time to cover dist from speed v at acceleration a: the root of a t²/2 + v t = dist.
        disc = v * v + 2.0 * a * dist
        t_hit = (-v + math.copysign(math.sqrt(max(disc, 0.0)), a)) / a if disc >= 0.0 \
            else math.inf
        if 0.0 <= t_hit < dt:
            self._gap[i], self._gap_speed[i] = side, 0.0  # the teeth meet: plastic impact
            return t_hit
        g_new = g + v * dt + 0.5 * a * dt * dt
        self._gap[i] = min(half, max(-half, g_new))
        self._gap_speed[i] = 0.0 if abs(self._gap[i]) == half else v + a * dt
        return dt
