"""Settings of the platform controller (`omni_polar_control.core.platform.law`).

`PlatformLawConfig` is one field of `ControllerConfig` (``platform``): the
gains of the polar backstepping law, the nominal physical platform it
starts from, the wheel-speed observer, the delay it predicts over, and the
adaptation of the physical parameters. The defaults are the ones measured in
``docs/theory.md`` ("Platform controller"); every preset uses them.
"""

import math
from dataclasses import dataclass, field

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.platform.model import PlatformModel

#: Names of the adapted physical parameters, in the order of their vector.
ESTIMATE_NAMES = ("mass_hat", "yaw_inertia_hat", "viscous_hat", "coulomb_hat")


def _pair(name, value):
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(name, value, "must be (low, high)") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(name, value, "must be finite with low < high")
    return lo, hi


@dataclass(frozen=True)
class PlatformLawConfig:
    """Everything the platform controller adds to `ControllerConfig`.

    Attributes
    ----------
    model : PlatformModel
        The nominal platform (the robot description's numbers): the estimates
        start from its mass, yaw inertia and friction.
    kp : tuple of 3 float
        Diagonal of ``K_p`` on ``[r, phi, theta]`` [1/s], each > 0.
    ki : tuple of 3 float
        Diagonal of ``K_i`` on the integral of the pose error [1/s²], each >= 0.
    k1 : float
        Backstepping damping on ``eta`` [1/s], >= 0.
    k2 : float
        Gain of the smooth robust term ``k2 tanh(eta / robust_width)`` [1/s²·(unit of
        eta)], >= 0.
    robust_width : float
        Width of the robust term's ``tanh`` [unit of eta = 1/s], > 0.
    integral_dead_zone : float
        [m] >= 0: components of the pose error under this (as rim lengths: ``e_r``,
        ``r e_phi``, ``L e_theta``) do not integrate, so a robot held by
        stiction within a count or two does not wind its integrator up.
    hold_dead_zone : float
        [m] >= 0: holding a pose (the reference's rates are 0), the tolerance
        (as a rim length per component) within which the law feeds back no
        pose error and the integral does not grow: the robot stands silent
        where stiction stops it within this, instead of hunting a count or two.
    integral_leak_s : float
        [s] >= 0: holding a pose, components inside ``hold_dead_zone`` decay
        with this time constant (0 = never).
    integral_limit : float
        [m·s] > 0: bound on each integral component (as a rim length times s).
    observer_bandwidth : float
        [rad/s] > 0: the three poles of each wheel's angle observer.
    delay_periods : int
        Periods between a reading and the start of the voltage computed from
        it (0 to 5): the state and the reference are predicted that far ahead.
    feedforward_lead : float
        [periods] >= 0: the reference is taken this much further ahead (the
        zero-order hold acts, on average, half a period after it starts).
    friction_width : float
        [rad/s] > 0: the observer and the adaptation model Coulomb friction as
        ``tau_c tanh(omega / width)``.
    friction_compensation_width : float
        [rad/s] > 0: the law compensates it as ``tau_c tanh(omega_d / width)`` on
        the reference's wheel speeds ``omega_d``; wider than the model's, so that
        a wheel's reversal spreads its step of ``2 tau_c / g`` over a few periods
        (at the voltage margin, a step in one period can set off the path's
        slowdown loop, `omni_polar_control.core.platform.speed`).
    adaptation_rate : float
        [1/s] >= 0: rate of the normalised gradient on the torque prediction
        error; 0 = no adaptation (the nominal model throughout).
    adaptation_excitation : float
        [N·m] > 0: regressor norm (in torque per unit of relative parameter)
        below which the update slows down in proportion to the norm squared.
    adaptation_min_speed : float
        [rad/s] >= 0: no update while some wheel turns slower than this.
    adaptation_dead_zone : float
        [N·m] >= 0: no update while the prediction error is under this.
    leakage : float
        [1/s] >= 0: sigma-modification towards the nominal values.
    trust_band : float
        >= 0: half-width of the band about the nominal values, in units of each
        estimate's nominal magnitude, within which the estimates learn without
        bias (`ParameterEstimator`); beyond it ``trust_leakage`` pulls them back.
    trust_leakage : float
        [1/s] >= 0: the leakage of the part of an estimate's change beyond
        ``trust_band`` (switching sigma-modification; 0 = none).
    adapt : tuple of 4 bool
        Which of `ESTIMATE_NAMES` adapt.
    mass_bounds, yaw_inertia_bounds, viscous_bounds, coulomb_bounds : tuple of 2 float
        Projection boxes [kg], [kg·m²], [N·m·s/rad], [N·m]; the viscous
        estimate may go below 0 (it corrects the assumed back-EMF damping too).
    soft_start_speed, soft_start_yaw_rate : float
        [m/s], [rad/s] > 0: a soft start (``ControllerConfig.soft_start_time_s
        > 0``) lasts long enough that its blend moves no faster than these
        (`PlatformController.soft_start_duration`): the practical preset's
        2 s ask more torque than 24 V give when the robot also turns a
        quarter turn on the way.
    soft_start_max_s : float
        [s] >= 0: the longest such stretched soft start.
    speed_scale_max_decrease : float
        [1/s] > 0: path following's speed scale falls at most this fast (a
        sudden slowdown asks a deceleration that would slow the path further).
    speed_scale_max_increase : float
        [1/s] > 0: path following's speed scale rises at most this fast (a
        scale that springs back runs into the voltage limit at the next bend).
    path_error_scale : float
        [m] > 0: path following also slows to ``1 / (1 + (|p - p_d| / e0)²)``
        of its speed: a robot left behind (a saturated transient, a slip) is
        waited for instead of chased.

    Path following's voltage headroom is ``ControllerConfig.speed_voltage_margin``,
    one value for every law.
    """

    model: PlatformModel = field(default_factory=PlatformModel)
    kp: tuple = (8.0, 8.0, 8.0)
    ki: tuple = (12.0, 12.0, 12.0)
    k1: float = 8.0
    k2: float = 0.2
    robust_width: float = 0.05
    integral_dead_zone: float = 2e-5
    hold_dead_zone: float = 1e-4
    integral_leak_s: float = 1.0
    integral_limit: float = 0.01
    observer_bandwidth: float = 20.0
    delay_periods: int = 1
    feedforward_lead: float = 0.5
    friction_width: float = 0.05
    friction_compensation_width: float = 0.2
    adaptation_rate: float = 0.5
    adaptation_excitation: float = 2e-3
    adaptation_min_speed: float = 0.3
    adaptation_dead_zone: float = 2e-3
    leakage: float = 0.0
    trust_band: float = 1.0
    trust_leakage: float = 1.0
    adapt: tuple = (True, True, True, True)
    mass_bounds: tuple = (-15.0, 80.0)
    yaw_inertia_bounds: tuple = (-1.5, 6.0)
    viscous_bounds: tuple = (-0.015, 0.05)
    coulomb_bounds: tuple = (0.0, 0.1)
    soft_start_speed: float = 0.15
    soft_start_yaw_rate: float = 0.75
    soft_start_max_s: float = 8.0
    speed_scale_max_decrease: float = 0.3
    speed_scale_max_increase: float = 0.3
    path_error_scale: float = 0.01

    def bounds(self):
        """Return the projection boxes: 4 ``(low, high)`` in `ESTIMATE_NAMES` order."""
        return tuple(_pair(n, getattr(self, n)) for n in
                     ("mass_bounds", "yaw_inertia_bounds", "viscous_bounds", "coulomb_bounds"))

    def nominal(self):
        """Return the nominal values of the estimates, in `ESTIMATE_NAMES` order."""
        m = self.model
        return (m.body_mass, m.yaw_inertia, m.viscous_friction, m.coulomb_friction)

    def validate(self):
        """Check every field; return ``self``. Raises `ParameterError` naming the field."""
        if not isinstance(self.model, PlatformModel):
            raise ParameterError("platform.model", self.model, "must be a PlatformModel")
        for name, low_open in (("kp", True), ("ki", False)):
            values = getattr(self, name)
            if len(values) != 3:
                raise ParameterError(f"platform.{name}", values, "must have 3 values")
            for i, k in enumerate(values):
                require_range(f"platform.{name}[{i}]", k, 0.0, low_open=low_open)
        for name in ("k1", "k2", "integral_dead_zone", "hold_dead_zone", "feedforward_lead",
                     "adaptation_rate", "adaptation_dead_zone", "adaptation_min_speed", "leakage",
                     "trust_band", "trust_leakage",
                     "integral_leak_s", "soft_start_max_s"):
            require_range(f"platform.{name}", getattr(self, name), 0.0)
        for name in ("robust_width", "integral_limit", "path_error_scale", "observer_bandwidth",
                     "friction_width", "friction_compensation_width",
                     "speed_scale_max_decrease", "speed_scale_max_increase",
                     "adaptation_excitation", "soft_start_speed",
                     "soft_start_yaw_rate"):
            require_range(f"platform.{name}", getattr(self, name), 0.0, low_open=True)
        if not (isinstance(self.delay_periods, int) and 0 <= self.delay_periods <= 5):
            raise ParameterError("platform.delay_periods", self.delay_periods,
                                 "must be an int in [0, 5]")
        if len(self.adapt) != 4 or not all(isinstance(a, bool) for a in self.adapt):
            raise ParameterError("platform.adapt", self.adapt, "must be 4 bools")
        for name, (lo, hi), value in zip(ESTIMATE_NAMES, self.bounds(), self.nominal()):
            if not lo <= value <= hi:
                raise ParameterError(f"platform.{name} bounds", (lo, hi),
                                     f"must contain the nominal value {value:g}")
        return self
