"""How fast a path may be followed: the platform controller's speed scale.

A path-following reference advances at ``s`` times its nominal rate, ``s``
being the scale the controller published in the period before. The voltage
of the law grows with the path's speed, so ``s margin U_max / max |U_i|``
(``U`` before the limit) is the scale that would bring the peak voltage to
the margin: `PathSpeed` asks for it, through the first-order lag of
``speed_scale_time_constant`` (an integrator whose equilibrium is the margin)
and with two safeguards:

- the scale falls at most ``max_decrease`` per second. Slowing the path down
  takes a deceleration, whose voltage the next period sees and slows the path
  further: the loop gain is about ``M_w |omega_d| / (g tau)`` per unit of
  ``s'/s`` (some 200 V at 0.3 m/s with the 0.1 s lag); on the multibody plant a
  wheel's friction reversal at the margin set it off, and the scale collapsed to
  0 within half a second, leaving the robot 3 cm behind. A bounded rate turns
  such a spike into a short saturation instead;
- it rises at most ``max_increase`` per second: a scale that jumps back
  as soon as the peak falls runs into the voltage limit again at the next
  bend, the more so on a robot whose friction the model underrates (its
  peak comes late); rising as slowly as it may fall, it settles below the
  limit instead of cycling into it;
- far from the reference point the path waits, ``s <= 1 / (1 + (gap/e0)²)``
  (``gap = |p - p_d|``): a robot left behind is waited for, not chased.

Outside path following the published value is, as for the other laws, the
fraction of the command that the limits left (``min(1, s_U, s_omega*)``).
"""

import math


class PathSpeed:
    """The published speed scale (see the module docstring).

    Parameters
    ----------
    margin_v : float
        [V] > 0: the peak voltage path following aims at.
    time_constant : float
        [s] >= 0: lag of the scale (0 = none).
    max_decrease : float
        [1/s] > 0: fastest fall of the scale.
    error_scale : float
        [m] > 0: ``e0`` of the wait-for-the-robot factor.
    max_increase : float
        [1/s] > 0: fastest rise of the scale (inf = only the lag's).
    """

    def __init__(self, margin_v, time_constant, max_decrease, error_scale,
                 max_increase=math.inf):
        self.configure(margin_v, time_constant, max_decrease, error_scale, max_increase)
        self.reset()

    def configure(self, margin_v, time_constant, max_decrease, error_scale,
                  max_increase=math.inf):
        """Apply new settings (the parameters of the class); keep the scale."""
        self.margin_v = float(margin_v)
        self.time_constant = float(time_constant)
        self.max_decrease = float(max_decrease)
        self.error_scale = float(error_scale)
        self.max_increase = float(max_increase)

    def reset(self):
        """Back to full speed (a path: from standstill, rising at ``max_increase``)."""
        self.value = 1.0
        self.fresh = True

    def update(self, path, peak, s_u, s_w, gap, dt):
        """Advance over ``dt`` [s] and return the scale to publish.

        Parameters
        ----------
        path : bool
            The reference is a path that slows down by this scale.
        peak : float
            ``max |U_i|`` [V] of the law before the voltage limit.
        s_u, s_w : float
            Factors of the voltage and ``omega*`` limits this period (1 = did not act).
        gap : float
            ``|p - p_d|`` [m].
        dt : float
        """
        if self.fresh:
            self.fresh = False
            if path and math.isfinite(self.max_increase):
                self.value = 0.0  # a path starts from rest: at full speed it asks 24 V at once
        s = self.value
        if path:
            # The peak scales with s: from rest (s = 0) it is judged as at 0.1 of the speed.
            target = min(1.0, max(s, 0.1) * self.margin_v / peak) if peak > 0.0 else 1.0
            if s_w < 1.0:
                target = min(target, s * s_w)
            ratio = gap / self.error_scale
            target = min(target, 1.0 / (1.0 + ratio * ratio))
        else:
            target = min(1.0, s_u, s_w)
        tau = self.time_constant
        k = min(1.0, dt / tau) if tau > 0.0 else 1.0
        step = max(k * (target - s), -self.max_decrease * dt)
        if path:  # outside path following the scale only reports the limits' factor
            step = min(step, self.max_increase * dt)
        self.value = min(1.0, max(0.0, s + step))
        return self.value


def position_gap(z, z_d):
    """Return ``|p - p_d|`` [m] between two polar poses ``[r, phi, ...]``."""
    r, phi, r_d, phi_d = float(z[0]), float(z[1]), float(z_d[0]), float(z_d[1])
    return math.sqrt(max(0.0, r * r + r_d * r_d - 2.0 * r * r_d * math.cos(phi - phi_d)))
