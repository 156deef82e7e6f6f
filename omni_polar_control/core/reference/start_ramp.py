"""A smooth start for any reference: its own time accelerates from rest.

The controller's soft start (`omni_polar_control.core.control.limits.soft_start`) blends
positions from the robot's pose to the reference. On a reference that is
already moving that blend asks for up to ~1.8x the reference's speed half
way through (``d/dt [w(s) (z_ref - z0)]`` adds ``w' (z_ref - z0)`` to
``w z_ref'``), and the drive saturates. `StartRamp` removes the cause: the
wrapped reference is sampled at a warped time ``tau(t)`` whose rate rises
from 0 to 1 over ``duration`` with the same quintic as the soft start::

    tau' = w(s),  s = t / T,  w = 10 s^3 - 15 s^4 + 6 s^5
    tau  = T (2.5 s^4 - 3 s^5 + s^6)     (tau = t - T/2 once s >= 1)
    z_d(t) = z_ref(tau),  z_d' = z_ref'(tau) tau',  z_d'' = z_ref''(tau) tau'^2 + z_ref'(tau) tau''

so the reference starts at rest and never moves faster than it would
unwrapped. The price is a fixed lag of ``T/2`` of the reference's time
after the ramp: a timed trajectory runs ``T/2`` late, which is what
starting from rest means.

A path-following reference moves by ``advance(dt, speed_scale)`` rather
than by time: the ramp multiplies its speed scale by ``w`` instead (its
``z_d''`` then lacks the ``tau''`` term, as it lacks the speed scale's rate).

`StartRamp.resume` ramps again from where the reference stands (after a
pause, when the robot holds ``z_d`` at rest): the warped time restarts at
the held one, ``tau = tau_0 + tau_ramp(t - t_0)``, costing another ``T/2``.
"""

from omni_polar_control.core.control.limits import quintic_weight
from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.types import ReferenceKind, ReferenceSample


def ramp_time(t, duration):
    """Return ``(tau, tau', tau'')`` of the warped time at ``t`` [s] (see the module notes).

    Parameters
    ----------
    t : float
        Time since the start [s]; ``t <= 0`` gives ``(0, 0, 0)``.
    duration : float
        Ramp time ``T`` [s] > 0.
    """
    if t <= 0.0:
        return 0.0, 0.0, 0.0
    if t >= duration:
        return t - 0.5 * duration, 1.0, 0.0
    s = t / duration
    s4 = s * s * s * s
    w, dw, _ = quintic_weight(s)
    return duration * s4 * (2.5 - 3.0 * s + s * s), w, dw / duration


class StartRamp:
    """Wrap ``reference`` so that it starts from rest over ``duration`` seconds.

    Parameters
    ----------
    reference : TrackingReference, PathFollowingReference or RegulationReference
        Anything with ``sample(t)`` and ``advance(dt, speed_scale)``.
    duration : float
        Ramp time [s] > 0.

    Raises
    ------
    ParameterError
        If ``duration`` is not a positive finite number, or ``reference``
        has no ``sample``.
    """

    def __init__(self, reference, duration):
        if not callable(getattr(reference, "sample", None)):
            raise ParameterError("reference", reference, "must have sample(t)")
        self.reference = reference
        self.duration = require_range("duration", duration, 0.0, low_open=True)
        self.kind = reference.kind
        self.curve = getattr(reference, "curve", None)
        self.reset()

    def reset(self, *args, **kwargs):
        """Restart the ramp (and the wrapped reference, with the same arguments)."""
        if hasattr(self.reference, "reset"):
            self.reference.reset(*args, **kwargs)
        self._elapsed = 0.0
        self._t0 = self._tau0 = 0.0
        if self.kind is ReferenceKind.PATH_FOLLOWING:
            self.reference.advance(0.0, 0.0)  # its first sample already at rest

    def resume(self, t):
        """Ramp again from rest at time ``t`` [s], from the reference as it stands there.

        For tracking, the warped time at ``t`` becomes the new start; a path
        keeps its parameter and its speed scale rises again from 0.
        """
        self._tau0 = self._warped(float(t))[0]
        self._t0 = float(t)
        self._elapsed = 0.0
        if self.kind is ReferenceKind.PATH_FOLLOWING:
            self.reference.advance(0.0, 0.0)

    def _warped(self, t):
        tau, d1, d2 = ramp_time(t - self._t0, self.duration)
        return self._tau0 + tau, d1, d2

    def advance(self, dt, speed_scale=1.0):
        """Advance by ``dt`` [s]; a path-following reference at ``speed_scale`` times the ramp."""
        dt = require_range("dt", dt, 0.0)
        if self.kind is ReferenceKind.PATH_FOLLOWING:
            # The ramp's rate at the middle of the step: second-order accurate.
            _, w_mid, _ = ramp_time(self._elapsed + 0.5 * dt, self.duration)
            self.reference.advance(dt, speed_scale * w_mid)
        else:
            self.reference.advance(dt, speed_scale)
        self._elapsed += dt

    def sample(self, t):
        """Return the `ReferenceSample` at ``t`` [s] (stamped ``t``, values of the warped time)."""
        if self.kind is ReferenceKind.PATH_FOLLOWING:
            return self.reference.sample(t)
        tau, d1, d2 = self._warped(float(t))
        s = self.reference.sample(tau)
        return ReferenceSample(float(t), s.z_d, s.z_d_dot * d1,
                               s.z_d_ddot * (d1 * d1) + s.z_d_dot * d2,
                               s.kind, s.path_parameter, s.feasible)  # fmt: skip
