"""`ControllerBase`: what every controller shares (reset, soft start, guards, the two halves).

The output rules it applies (uniform scaling, the soft start's quintic, the
finite checks) are documented and implemented in `limits`; a law subclasses
`ControllerBase` and implements ``_compute`` (or ``_compute_voltage`` and
``_complete``).
"""

import math

import numpy as np

from omni_polar_control.core.control.limits import all_finite, finite_or_zero, soft_start
from omni_polar_control.core.errors import require_range
from omni_polar_control.core.types import (
    ControlOutput,
    LimitFlags,
    ReferenceSample,
    fast_frozen,
    floats3_or_none,
    zero_output,
)


class ControllerBase:
    """What every controller shares: reset, soft start, input and output guards.

    Subclasses implement ``_reset_state()`` and ``_compute(z, omega, ref, dt)``
    returning ``(voltage, omega_star, eta, pose_error, flags, speed_scale, ok)``
    (arrays of shape (3,), ``flags`` an int of `LimitFlags` bits) where ``ok``
    is True only when every one of those numbers was checked finite. `step`
    never returns a non-finite number: a non-finite input, an arithmetic
    error, or a non-finite result gives 0 V (`types.zero_output` with the
    flags that acted, ``speed_scale = 0``, the estimates unchanged), and
    records the reason in ``last_fault`` and the count in ``fault_count``
    (the node reports it as ``ControllerState.STATUS_ERROR``).

    A law whose period has work the voltage does not need (the platform law:
    the integrators' advance, the flags of the output) implements its two
    halves instead, ``_compute_voltage`` and ``_complete``: `step_voltage`
    returns the voltage before that work, `finish_step` does it (the
    controller node writes the voltage in between). `step` is the two, so the
    offline simulator and the node run the same code.

    Parameters
    ----------
    config : ControllerConfig
        Validated on construction.
    """

    kind = None

    def __init__(self, config):
        self.config = config.validate()
        self._z0 = None
        self._t0 = 0.0
        self._soft_s = None  # this soft start's duration, fixed at the first step after reset
        self._speed_scale = 1.0
        self.last_fault = None
        self.fault_count = 0
        self.frozen = False
        self._pending = None   # between step_voltage and finish_step (what the output needs)
        self._computed = None  # the default _compute_voltage's whole result
        self._reset_state()

    def freeze(self):
        """Hold the adaptation and the integrators: the drives are off (a fault, a stop).

        `step` goes on computing outputs (nobody applies them); nothing that
        learns from the response to them advances until `resume`.
        """
        self.frozen = True
        self._on_freeze()

    def resume(self):
        """Let the adaptation and the integrators advance again (the drives are back)."""
        self.frozen = False
        self._on_resume()

    def _on_freeze(self):
        """React to `freeze` (subclasses with state; a no-op here)."""

    def _on_resume(self):
        """React to `resume` (subclasses with state; a no-op here)."""

    def _reset_state(self):
        """Reset integrators and estimates (subclasses)."""

    def estimates(self):
        """Return the named estimates published with each output."""
        return {}

    def reset(self, measurement, keep_estimates=False):
        """Start (again) from ``measurement``: the soft start begins at its pose and time.

        Parameters
        ----------
        measurement : Measurement
        keep_estimates : bool
            Keep what an adaptive law has learned of the drive (``alpha_hat``,
            ``beta_hat``, ``f_hat``): the motors did not change because the
            inputs paused or the reference restarted. Integrators of the
            other laws are reset either way (they would only wind up).
        """
        z = np.asarray(measurement.z, dtype=float)
        self._z0 = z.copy() if all_finite(z) else None
        self._t0 = float(measurement.t)
        self._soft_s = None
        self._speed_scale = 1.0
        self.last_fault = None
        if keep_estimates:
            self._reset_integrators()
        else:
            self._reset_state()

    def _reset_integrators(self):
        """Reset what must restart with the soft start but is not an estimate."""
        self._reset_state()

    def soft_start_duration(self, z0, reference):
        """Return the soft start's duration [s] from the pose ``z0`` to ``reference``.

        ``config.soft_start_time_s`` here; a law may stretch it for a long way
        to go. Asked once, at the first step after `reset`.
        """
        return self.config.soft_start_time_s

    def _fault(self, reason, pose_error=None, flags=None):
        self.last_fault = reason
        self.fault_count += 1
        pe = None if pose_error is None else finite_or_zero(pose_error)
        out = zero_output(pe, LimitFlags.NONE if flags is None else flags)
        return ControlOutput(out.voltage, out.omega_star, out.eta, out.pose_error,
                             self.estimates(), out.flags, 0.0)  # fmt: skip

    def step(self, measurement, reference, dt):
        """Compute one period's output.

        Parameters
        ----------
        measurement : Measurement
            Latest pose and wheel speeds.
        reference : ReferenceSample
            The reference at this instant.
        dt : float
            Period [s] >= 0 over which integrators and estimates advance.

        Returns
        -------
        ControlOutput
            Always finite (0 V and ``last_fault`` set when the law could not run).

        Raises
        ------
        ParameterError
            If ``dt`` is negative or not finite.
        """
        # Overflow on absurd inputs is expected: the result is then non-finite and turned
        # into 0 V, so numpy's warning would only be noise.
        with np.errstate(all="ignore"):
            self._begin(measurement, reference, dt)
            return self._finish()

    def step_voltage(self, measurement, reference, dt):
        """Do the part of `step` the voltage needs; return the voltage [V] (3 values).

        `finish_step` does the rest and returns the `ControlOutput` `step` would
        have (its ``voltage`` is this one), before the next call. A node writes
        the voltage in between: the rest (the integrators' advance, the flags and
        arrays of the output) is for the next period and the monitoring, not for
        the write. ``step`` is the two calls, so both ways run the same code.
        Up to the voltage, a law with its own ``_compute_voltage`` (the platform
        law) runs on Python floats: no numpy call, each of which costs more than
        the arithmetic when a sample starts with cold caches.
        """
        return self._begin(measurement, reference, dt)

    def finish_step(self):
        """Return the `ControlOutput` of the last `step_voltage` (see there)."""
        with np.errstate(all="ignore"):
            return self._finish()

    def _begin(self, measurement, reference, dt):
        """Do the voltage part of `step`: return the voltage, keep what `_finish` needs."""
        given = dt
        try:
            dt = float(dt)
        except (TypeError, ValueError):
            dt = math.nan
        if not 0.0 <= dt < math.inf:  # the checked path only when it will raise
            require_range("dt", given, 0.0)
        self.last_fault = None
        z, omega = floats3_or_none(measurement.z), floats3_or_none(measurement.omega)
        if self._z0 is None:
            self.reset(measurement)
        ref_arrays = (reference.z_d, reference.z_d_dot, reference.z_d_ddot)
        if not (z is not None and omega is not None and all_finite(z, omega, *ref_arrays)
                and math.isfinite(measurement.t) and self._z0 is not None):  # fmt: skip
            return self._hold(self._fault("non-finite or malformed measurement or reference"))
        if self._soft_s is None:
            with np.errstate(all="ignore"):  # once after a reset; inf for absurd inputs
                self._soft_s = float(self.soft_start_duration(self._z0, reference))
        ref, blending = soft_start(reference, self._z0, float(measurement.t) - self._t0,
                                   self._soft_s)
        try:
            voltage, ok = self._compute_voltage(z, omega, ref, dt)
        except (ArithmeticError, ValueError) as exc:  # overflow, 0-division, math domain
            return self._hold(self._fault(f"law raised {exc!r}", _gap(z, ref)))
        self._pending = (z, ref, blending, dt, ok)
        return voltage if ok else (0.0, 0.0, 0.0)

    def _hold(self, out):
        """Keep ``out`` (a fault's 0 V output) for `_finish`; return its voltage."""
        self._pending = out
        return (0.0, 0.0, 0.0)

    def _finish(self):
        """Do the rest of `step` after `_begin`: return the `ControlOutput`."""
        pending, self._pending = self._pending, None
        if pending is None:
            raise RuntimeError("finish_step without step_voltage before it")
        if isinstance(pending, ControlOutput):
            return pending
        z, ref, blending, dt, ok = pending
        try:
            voltage, omega_star, eta, pose_error, flags, speed_scale, done = self._complete(
                z, ref, dt)
        except (ArithmeticError, ValueError) as exc:
            return self._fault(f"law raised {exc!r}", _gap(z, ref))
        if not (ok and done):
            return self._fault("law produced non-finite values", pose_error,
                               LimitFlags(flags))  # fmt: skip
        if blending:
            flags |= LimitFlags.SOFT_START.value
        tau = getattr(self.config, "speed_scale_time_constant", 0.0)
        if tau > 0.0:
            k = min(1.0, dt / tau)
            self._speed_scale += k * (speed_scale - self._speed_scale)
            speed_scale = self._speed_scale
        return fast_frozen(ControlOutput, voltage=voltage, omega_star=omega_star, eta=eta,
                           pose_error=pose_error, estimates=self.estimates(),
                           flags=LimitFlags(flags), speed_scale=speed_scale)  # fmt: skip

    def _compute_voltage(self, z, omega, ref, dt):
        """Return ``(voltage, ok)`` of this period; `_complete` gives the rest.

        ``z`` and ``omega`` are lists of 3 floats, ``ref``'s vectors arrays or
        floats. Here the whole `_compute` on arrays (a law with work that the
        voltage does not need overrides both): ``voltage`` as `_compute`
        returns it, ``ok`` its finiteness check.
        """
        with np.errstate(all="ignore"):  # overflow on absurd inputs: non-finite, so 0 V
            self._computed = self._compute(np.array(z), np.array(omega), _arrays(ref), dt)
        return self._computed[0], self._computed[6]

    def _complete(self, z, ref, dt):
        """Return what `_compute` returns, after `_compute_voltage` (see there)."""
        out, self._computed = self._computed, None
        return out


def _gap(z, ref):
    """Return the pose error ``z - z_d`` as an array (for a fault's output)."""
    return np.asarray(z, dtype=float) - np.asarray(ref.z_d, dtype=float)


def _arrays(ref):
    """Return ``ref`` with its three vectors as float arrays (itself if they are)."""
    if all(isinstance(v, np.ndarray) for v in (ref.z_d, ref.z_d_dot, ref.z_d_ddot)):
        return ref
    return ReferenceSample(ref.t, np.asarray(ref.z_d, dtype=float),
                           np.asarray(ref.z_d_dot, dtype=float),
                           np.asarray(ref.z_d_ddot, dtype=float), ref.kind,
                           ref.path_parameter, ref.feasible)
