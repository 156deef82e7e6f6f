"""The platform controller's integral of the pose error, and its hold tolerance.

The integral ``I`` of ``Z_e = [e_r, e_phi, e_theta]`` enters the kinematic
command as ``v = -K_p Z_e - K_i I + z_d'``: it removes what the model leaves
(friction it mispredicts, a floor that is not flat) from the pose. Sizes are
compared as rim lengths, ``(e_r, r e_phi, L e_theta)`` [m], so one dead zone
means the same on every component.

- **Dead zone.** A component under ``integral_dead_zone`` does not integrate:
  quantisation (a count is 13 µm at the rim) is no pose error.
- **Anti-windup.** Nothing integrates in a period where the voltage or
  ``omega*`` limit acted, and each component is bounded by ``integral_limit``.
- **Holding a pose** (the reference's rates are 0). A wheel held by stiction a
  few counts off would wind the integral up to the breakaway voltage and jump,
  and hunt; or hold that voltage for ever. So the tolerance grows to
  ``hold_dead_zone`` (over `HOLD_RAMP_S`, so the error at the end of a move
  does not vanish from the law in one period); inside it the law feeds back no
  pose error (`soft_threshold`) and the integral decays with
  ``integral_leak_s``: the robot stands silent where stiction stopped it.
  Outside it the whole error integrates (not only the excess), so a robot that
  stiction stopped just past the tolerance gets to the breakaway voltage again
  in a fraction of a second instead of holding just under it; and it counts
  as inside again only under `HOLD_REENTRY` of the tolerance, so it is pushed
  clear of the boundary rather than left on it.

Everything here is per component on plain Python floats (the integral is a
tuple of 3): it runs once a period on 3-vectors, where numpy's per-call cost
is several times the arithmetic.
"""

import math

#: [s] over which the hold tolerance grows once the reference stands still.
HOLD_RAMP_S = 0.5
#: Share of the hold tolerance under which a component counts as inside again.
HOLD_REENTRY = 0.7


def soft_threshold(x, width):
    """Return ``sign(x) max(|x| - width, 0)`` of one float (``width`` >= 0)."""
    if x > width:
        return x - width
    if x < -width:
        return x + width
    return 0.0 if x == x else x  # nan stays nan


class PoseIntegral:
    """The integral and the hold tolerance (see the module docstring).

    Parameters
    ----------
    dead_zone, hold_dead_zone, limit : float
        [m], [m], [m·s] as rim lengths.
    leak_s : float
        [s] >= 0 (0 = no leak).
    wheel_base, r_min : float
        ``L`` and the small-r guard [m].
    """

    def __init__(self, dead_zone, hold_dead_zone, limit, leak_s, wheel_base, r_min):
        self.configure(dead_zone, hold_dead_zone, limit, leak_s, wheel_base, r_min)
        self.reset()

    def configure(self, dead_zone, hold_dead_zone, limit, leak_s, wheel_base, r_min):
        """Apply new settings (the parameters of the class); keep the integral."""
        self.dead_zone = float(dead_zone)
        self.hold_dead_zone = float(hold_dead_zone)
        self.limit = float(limit)
        self.leak_s = float(leak_s)
        self.wheel_base = float(wheel_base)
        self.r_min = float(r_min)

    def reset(self):
        """Zero the integral (``value``: 3 floats [m·s, rad·s, rad·s]); not holding."""
        self.value = (0.0, 0.0, 0.0)
        self._inside = (False, False, False)
        self.rest_time = 0.0
        self.hold = 0.0

    def rim(self, r):
        """Return the factors ``(1, r, L)`` that turn ``Z_e`` into rim lengths (r >= r_min)."""
        return 1.0, max(float(r), self.r_min, 1e-3), self.wheel_base

    def start_period(self, at_rest, dt):
        """Note whether the reference stands still; return the hold tolerance [m] now."""
        self.rest_time = self.rest_time + dt if at_rest else 0.0
        self.hold = self.hold_dead_zone * min(1.0, self.rest_time / HOLD_RAMP_S)
        return self.hold

    def feedback_error(self, e, r):
        """Return the pose error the law feeds back: ``e`` (3 floats) less the hold tolerance."""
        if self.hold <= 0.0:
            return e
        hold = self.hold
        k0, k1, k2 = self.rim(r)
        return (soft_threshold(e[0], hold / k0), soft_threshold(e[1], hold / k1),
                soft_threshold(e[2], hold / k2))

    def advance(self, e, r, dt):
        """Integrate ``e`` (the raw pose error, 3 floats) over ``dt`` [s] when no limit acted."""
        rim = self.rim(r)
        if self.hold > 0.0:
            # Outside the tolerance the whole error integrates: a robot stopped just past
            # it (stiction) must reach the breakaway voltage again soon, not at the rate of
            # the excess. Inside, the integral decays.
            # With hysteresis (in below HOLD_REENTRY of it, out above it): an error that
            # sits at the tolerance, jittering by the prediction's noise, would neither
            # decay nor grow the integral.
            tol = [self.hold / k for k in rim]
            inside = tuple(abs(x) <= t if was else abs(x) < HOLD_REENTRY * t
                           for x, t, was in zip(e, tol, self._inside))
            self._inside = inside
            decay = math.exp(-dt / self.leak_s) if self.leak_s > 0.0 else 1.0
            value = [(v * decay if self.leak_s > 0.0 else v) if ins else v + dt * x
                     for v, x, ins in zip(self.value, e, inside)]
        else:
            self._inside = (False, False, False)
            value = [v + dt * soft_threshold(x, self.dead_zone / k)
                     for v, x, k in zip(self.value, e, rim)]
        limit = self.limit
        self.value = tuple(_clip(v, -(limit / k), limit / k) for v, k in zip(value, rim))


def _clip(x, low, high):
    """Return ``x`` clipped to ``[low, high]`` (nan stays nan, as `numpy.clip`)."""
    return low if x < low else (high if x > high else x)
