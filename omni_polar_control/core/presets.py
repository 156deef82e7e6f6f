"""Controller configuration: gains, nominal parameters, limits and practical switches.

`ControllerConfig.preset` gives the two named starting points:

- ``Preset.PAPER``: exactly the printed laws with the paper's numbers
  (``K_p = 7.5 I``, ``k1 = k2 = 3``, ``lambda = 2``, ``alpha = beta = 0.4``),
  no limit, no guard, ``sgn`` without boundary layer.
- ``Preset.PRACTICAL``: the same ``K_p``, ``k1``, ``k2``, ``lambda_alpha``
  with every practical feature on (24 V limit, ``omega*`` limit, boundary
  layer, projection of the estimates, anti-windup, soft start, small-r
  guard) and the sampled-adaptation remedies (``docs/adaptive.md``): normalised
  gradient (``mu = 3``), ``lambda_beta = 6``, a third estimate ``f_hat``
  (``lambda_f = 10``), estimates held while the position error exceeds
  5 cm, a smoothed path slowdown (0.1 s) with 20 % voltage headroom.

The options of the estimate update are in
`omni_polar_control.core.paper.adaptation_options`; Theorem 1's condition
``k2 >= k_max / alpha`` is checked by `omni_polar_control.core.paper.robustness`.
"""

import enum
import math
from dataclasses import dataclass, field, fields, replace

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.paper.adaptation_options import (
    AdaptationRule,
    EstimateWindup,
    Leakage,
)
from omni_polar_control.core.platform.config import PlatformLawConfig


class Preset(enum.Enum):
    """Named configurations."""

    PAPER = "paper"
    PRACTICAL = "practical"


def _limit_or_inf(value):
    return math.inf if value is None else float(value)


@dataclass(frozen=True)
class ControllerConfig:
    """Everything a controller needs besides the measurement and the reference.

    Attributes
    ----------
    geometry : Geometry
        ``L``, ``R`` [m].
    kp : tuple of 3 float
        Diagonal of ``K_p`` [1/s], each > 0.
    k1, k2 : float
        Backstepping gains, >= 0.
    lambda_alpha, lambda_beta : float
        Adaptation gains, >= 0.
    alpha_nominal, beta_nominal : float
        The drive parameters the kinematic and robust laws assume
        [rad/(s^2 V)] (> 0), [1/s] (>= 0).
    alpha_hat_initial, beta_hat_initial : float or None
        Initial estimates of the adaptive law; None means the nominal value.
    adaptation_rule : AdaptationRule
        Update of the estimates (see `omni_polar_control.core.paper.adaptation`).
    lambda_f : float
        Gain of the third estimate ``f_hat`` (the constant part of ``f``, the
        same on every wheel) [rad/s^3 ...], >= 0; 0 = not estimated (the paper).
    f_hat_initial, f_min, f_max : float
        Its initial value and projection bounds [rad/s^2].
    leakage : Leakage
    leakage_gain : float
        ``sigma`` >= 0 [1/s] (``SIGMA``) or [1/s per unit of |eta|] (``E_MODIFICATION``).
    dead_zone : float
        >= 0: no adaptation while ``max |eta_i| <= dead_zone``, rates scaled
        by ``1 - dead_zone / max |eta_i|`` outside (0 = off).
    normalisation : float
        ``mu`` >= 0: rates divided by ``1 + mu sum |g_i|^2`` over the
        regressors of the active estimates (0 = off).
    estimate_windup : EstimateWindup
        Form of ``anti_windup`` for the estimates.
    adaptation_error_limit : float or None
        [m] > 0: the estimates are also held while the position error
        ``|p - p_d|`` exceeds this (the error a saturated transient leaves
        behind is no parameter error either); None or inf = off.
    voltage_limit : float
        ``|U_i| <= voltage_limit`` [V] by uniform scaling of ``U``; inf (the
        one encoding, as in the node's row) = unlimited.
    omega_star_limit : float
        ``|omega*_i| <= omega_star_limit`` [rad/s] by uniform scaling of the
        kinematic command; inf = unlimited.
    boundary_layer : float
        ``eps`` [units of eta] of ``sat(eta/eps)``; 0 = ``sgn``.
    projection : bool
        Keep ``alpha_hat`` in ``[alpha_min, alpha_max]`` and ``beta_hat`` in
        ``[beta_min, beta_max]``.
    alpha_min, alpha_max, beta_min, beta_max : float
        Projection bounds; ``0 < alpha_min <= alpha_max``, ``beta_min <= beta_max``.
    anti_windup : bool
        Freeze the adaptation (and the PI integrators) while ``U`` is saturated.
    speed_voltage_margin : float
        In ``(0, 1]``: the path-following slowdown keeps ``max |U_i|`` under
        ``speed_voltage_margin * voltage_limit``: ``speed_scale`` uses
        ``min(1, margin U_max / max |U_i|)`` in place of the saturation factor,
        so the path slows *before* the limit acts and feedback keeps headroom
        (1 = slow down only once saturated).
    speed_scale_time_constant : float
        [s] >= 0: first-order lag on the published ``speed_scale`` (see
        `omni_polar_control.core.control.limits`); 0 = the raw factor.
    soft_start_time_s : float
        [s] >= 0: the reference is blended from the pose measured at reset to
        the real reference over this time (0 = off).
    r_min : float
        [m] >= 0: small-r guard; ``T``, ``T^-1`` are evaluated at
        ``max(r, r_min)`` (0 = off).
    pi_kp, pi_ki, pi_kw, pi_kwi : float
        Cartesian PI baseline gains ``K_P`` [1/s], ``K_I`` [1/s^2],
        ``K_omega`` [V s/rad], ``K_omegaI`` [V/rad], each >= 0.
    platform : PlatformLawConfig or None
        The platform controller's own settings (``ControllerKind.PLATFORM``:
        nominal physical platform, gains, observer, delay, adaptation); None =
        the defaults of `PlatformLawConfig`.
    preset_name : Preset or None
        The preset this configuration came from (for reports only).
    """

    geometry: Geometry = field(default_factory=Geometry)
    kp: tuple = (7.5, 7.5, 7.5)
    k1: float = 3.0
    k2: float = 3.0
    lambda_alpha: float = 2.0
    lambda_beta: float = 2.0
    alpha_nominal: float = 0.4
    beta_nominal: float = 0.4
    alpha_hat_initial: float | None = None
    beta_hat_initial: float | None = None
    adaptation_rule: AdaptationRule = AdaptationRule.GRADIENT
    lambda_f: float = 0.0
    f_hat_initial: float = 0.0
    f_min: float = -3.0
    f_max: float = 3.0
    leakage: Leakage = Leakage.NONE
    leakage_gain: float = 0.0
    dead_zone: float = 0.0
    normalisation: float = 0.0
    estimate_windup: EstimateWindup = EstimateWindup.FREEZE
    adaptation_error_limit: float | None = None
    voltage_limit: float = math.inf
    omega_star_limit: float = math.inf
    boundary_layer: float = 0.0
    projection: bool = False
    alpha_min: float = 0.05
    alpha_max: float = 4.0
    beta_min: float = 0.0
    beta_max: float = 4.0
    anti_windup: bool = False
    speed_voltage_margin: float = 1.0
    speed_scale_time_constant: float = 0.0
    soft_start_time_s: float = 0.0
    r_min: float = 0.0
    pi_kp: float = 7.5
    pi_ki: float = 2.0
    pi_kw: float = 25.0
    pi_kwi: float = 10.0
    platform: PlatformLawConfig | None = None
    preset_name: Preset | None = None

    @classmethod
    def preset(cls, which, **overrides):
        """Return the configuration of ``which`` with ``overrides`` applied, validated.

        Parameters
        ----------
        which : Preset
            ``Preset.PAPER`` or ``Preset.PRACTICAL``.
        **overrides
            Any field of `ControllerConfig`.

        Raises
        ------
        ParameterError
            For an unknown preset or field, or an invalid value.
        """
        if not isinstance(which, Preset):
            raise ParameterError("preset", which, "must be a Preset")
        base = cls(preset_name=which)
        if which is Preset.PRACTICAL:
            base = replace(
                base,
                voltage_limit=24.0,
                # 24 V drives alpha = beta = 0.4 to 24 rad/s at most; keep ~20 % for feedback.
                omega_star_limit=20.0,
                boundary_layer=0.05,
                projection=True,
                alpha_min=0.05,
                alpha_max=4.0,
                beta_min=0.0,
                beta_max=4.0,
                anti_windup=True,
                soft_start_time_s=2.0,
                r_min=0.05,
                # Remedies for sampling (docs/adaptive.md has the measurements behind each value):
                # normalised gradient, a third estimate f_hat, estimates held while the
                # position error exceeds 5 cm, and a smoothed path slowdown that keeps
                # 20 % voltage headroom.
                normalisation=3.0,
                lambda_beta=6.0,
                lambda_f=10.0,
                adaptation_error_limit=0.05,
                speed_scale_time_constant=0.1,
                speed_voltage_margin=0.8,
            )
        names = {f.name for f in fields(cls)}
        for key in overrides:
            if key not in names:
                raise ParameterError(key, overrides[key], "is not a ControllerConfig field")
        cfg = replace(base, **overrides)
        cfg.validate()
        return cfg

    @property
    def voltage_limit_value(self):
        """Return the voltage limit as a float [V] (inf when unlimited)."""
        return float(self.voltage_limit)

    @property
    def omega_star_limit_value(self):
        """Return the ``omega*`` limit as a float [rad/s] (inf when unlimited)."""
        return float(self.omega_star_limit)

    @property
    def adaptation_error_limit_value(self):
        """Return the adaptation's position-error gate as a float [m] (inf when off)."""
        return _limit_or_inf(self.adaptation_error_limit)

    @property
    def alpha_hat0(self):
        """Return the initial ``alpha_hat`` (the nominal value when unset)."""
        return self.alpha_nominal if self.alpha_hat_initial is None else self.alpha_hat_initial

    @property
    def beta_hat0(self):
        """Return the initial ``beta_hat`` (the nominal value when unset)."""
        return self.beta_nominal if self.beta_hat_initial is None else self.beta_hat_initial

    def validate(self):
        """Check every field; return ``self``.

        Raises
        ------
        ParameterError
            Naming the first bad field and its value.
        """
        if not isinstance(self.geometry, Geometry):
            raise ParameterError("geometry", self.geometry, "must be a Geometry")
        try:
            kp = tuple(self.kp)
        except TypeError:
            raise ParameterError("kp", self.kp, "must be a sequence of 3 numbers") from None
        if len(kp) != 3:
            raise ParameterError("kp", self.kp, "must have 3 values")
        for i, k in enumerate(kp):
            require_range(f"kp[{i}]", k, 0.0, low_open=True)
        for name in ("k1", "k2", "lambda_alpha", "lambda_beta", "lambda_f", "leakage_gain",
                     "dead_zone", "normalisation", "speed_scale_time_constant", "beta_nominal",
                     "boundary_layer", "soft_start_time_s", "r_min",
                     "pi_kp", "pi_ki", "pi_kw", "pi_kwi"):  # fmt: skip
            require_range(name, getattr(self, name), 0.0)
        require_range("alpha_nominal", self.alpha_nominal, 0.0, low_open=True)
        require_range("speed_voltage_margin", self.speed_voltage_margin, 0.0, 1.0, low_open=True)
        for name in ("voltage_limit", "omega_star_limit", "adaptation_error_limit"):
            value = getattr(self, name)
            if value is None and name != "adaptation_error_limit":
                raise ParameterError(name, value, "must be a number (inf = unlimited)")
            if value is None:
                continue
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ParameterError(name, value, "must be a number or None") from None
            if not x > 0.0:  # also refuses NaN; +inf means unlimited
                raise ParameterError(name, value, "must be > 0 (None or inf = unlimited)")
        if not isinstance(self.adaptation_rule, AdaptationRule):
            raise ParameterError("adaptation_rule", self.adaptation_rule,
                                 "must be an AdaptationRule")  # fmt: skip
        for name, kind in (("leakage", Leakage), ("estimate_windup", EstimateWindup)):
            if not isinstance(getattr(self, name), kind):
                raise ParameterError(name, getattr(self, name), f"must be a {kind.__name__}")
        require_finite("f_min", self.f_min)
        require_range("f_max", self.f_max, self.f_min)
        f0 = require_finite("f_hat_initial", self.f_hat_initial)
        if self.projection:
            require_range("f_hat_initial", f0, self.f_min, self.f_max)
        for name in ("projection", "anti_windup"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(name, getattr(self, name), "must be a bool")
        require_range("alpha_min", self.alpha_min, 0.0, low_open=True)
        require_range("alpha_max", self.alpha_max, self.alpha_min)
        require_finite("beta_min", self.beta_min)
        require_range("beta_max", self.beta_max, self.beta_min)
        a0 = require_finite("alpha_hat_initial", self.alpha_hat0)
        b0 = require_finite("beta_hat_initial", self.beta_hat0)
        if a0 == 0.0:
            raise ParameterError("alpha_hat_initial", a0, "must be nonzero")
        if self.projection:
            require_range("alpha_hat_initial", a0, self.alpha_min, self.alpha_max)
            require_range("beta_hat_initial", b0, self.beta_min, self.beta_max)
        if self.platform is not None:
            if not isinstance(self.platform, PlatformLawConfig):
                raise ParameterError("platform", self.platform,
                                     "must be a PlatformLawConfig or None")
            self.platform.validate()
        return self
