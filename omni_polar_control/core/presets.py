"""Controller configuration: gains, nominal parameters, limits and practical switches.

`ControllerConfig.preset` gives the two named starting points:

- ``Preset.PAPER``: exactly the printed laws with the paper's numbers
  (``K_p = 7.5 I``, ``k1 = k2 = 3``, ``lambda = 2``, ``alpha = beta = 0.4``),
  no limit, no guard, ``sgn`` without boundary layer.
- ``Preset.PRACTICAL``: the same ``K_p``, ``k1``, ``k2``, ``lambda_alpha``
  with every practical feature on (24 V limit, ``omega*`` limit, boundary
  layer, projection of the estimates, anti-windup, soft start, small-r
  guard) and the adaptation of issue 4 (``docs/adaptive.md``): normalised
  gradient (``mu = 3``), ``lambda_beta = 6``, a third estimate ``f_hat``
  (``lambda_f = 10``), estimates held while the position error exceeds
  5 cm, a smoothed path slowdown (0.1 s) with 20 % voltage headroom.

`robustness_check` evaluates Theorem 1's condition ``k2 >= k_max / alpha``.
"""

import enum
import math
import warnings
from dataclasses import dataclass, field, fields, replace

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import Geometry


class Preset(enum.Enum):
    """Named configurations."""

    PAPER = "paper"
    PRACTICAL = "practical"


class AdaptationRule(enum.Enum):
    """How the adaptive controller turns the law's rates into new estimates.

    ``GRADIENT`` is Eqs. 33, 34 integrated with explicit Euler. Modified laws
    (leakage, dead zone, normalisation) are added as members and implemented
    in `omni_polar_control.core.adaptation`.
    """

    GRADIENT = "gradient"
    #: Backward (implicit) Euler of the coupling between the estimates and
    #: ``eta``: ``delta = (I + dt^2 Lambda G^T G)^-1 Lambda dt G^T eta`` (see
    #: `omni_polar_control.core.adaptation.discrete_rule`).
    DISCRETE = "discrete"


class Leakage(enum.Enum):
    """Leakage of the estimates towards their nominal values (robust adaptive control).

    ``SIGMA``: ``theta' -= sigma (theta - theta_nominal)``; ``E_MODIFICATION``:
    ``theta' -= sigma |eta| (theta - theta_nominal)``.
    """

    NONE = "none"
    SIGMA = "sigma"
    E_MODIFICATION = "e_modification"


class EstimateWindup(enum.Enum):
    """What the estimates do while the voltage limit acts (with ``anti_windup``).

    ``FREEZE``: rates zeroed while saturated. ``SCALE``: rates multiplied by
    the fraction of ``U`` that was applied (``U_max / max |U_i|``).
    """

    FREEZE = "freeze"
    SCALE = "scale"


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
        Update of the estimates (see `omni_polar_control.core.adaptation`).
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
    voltage_limit : float or None
        ``|U_i| <= voltage_limit`` [V] by uniform scaling of ``U``; None or inf
        = unlimited.
    omega_star_limit : float or None
        ``|omega*_i| <= omega_star_limit`` [rad/s] by uniform scaling of the
        kinematic command; None or inf = unlimited.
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
        `omni_polar_control.core.limits`); 0 = the raw factor.
    soft_start_time_s : float
        [s] >= 0: the reference is blended from the pose measured at reset to
        the real reference over this time (0 = off).
    r_min : float
        [m] >= 0: small-r guard; ``T``, ``T^-1`` are evaluated at
        ``max(r, r_min)`` (0 = off).
    pi_kp, pi_ki, pi_kw, pi_kwi : float
        Cartesian PI baseline gains ``K_P`` [1/s], ``K_I`` [1/s^2],
        ``K_omega`` [V s/rad], ``K_omegaI`` [V/rad], each >= 0.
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
    voltage_limit: float | None = None
    omega_star_limit: float | None = None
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
                # Issue 4 (docs/adaptive.md has the measurements behind each value):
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
        return _limit_or_inf(self.voltage_limit)

    @property
    def omega_star_limit_value(self):
        """Return the ``omega*`` limit as a float [rad/s] (inf when unlimited)."""
        return _limit_or_inf(self.omega_star_limit)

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
        return self


@dataclass(frozen=True)
class RobustnessReport:
    """Theorem 1's condition ``k2 >= k_max / alpha`` over ``r >= r_min``.

    Attributes
    ----------
    f_bound : float
        ``|f_i| <= f_bound`` [rad/s^2], independent signs.
    r_min : float
        Smallest radius considered [m].
    alpha : float
        The ``alpha`` used [rad/(s^2 V)].
    k_max : float
        ``max ||T^-1 f||_inf`` over ``r >= r_min``, every ``delta`` and sign.
    k_required : float
        ``k_max / alpha``: the smallest ``k2`` that meets the condition.
    k2 : float
        The configured ``k2``.
    satisfied : bool
        ``k2 >= k_required``.
    worst_row : int
        Row of ``T^-1`` giving ``k_max`` (0 = r, 1 = phi, 2 = theta).
    r_holds_from : float
        Smallest ``r`` [m] from which the condition holds (inf if never).
    """

    f_bound: float
    r_min: float
    alpha: float
    k_max: float
    k_required: float
    k2: float
    satisfied: bool
    worst_row: int
    r_holds_from: float


def robustness_check(config, f_bound, r_min, *, alpha=None, warn=False):
    """Evaluate ``k2 >= k_max / alpha`` for ``|f_i| <= f_bound`` and ``r >= r_min``.

    ``||T^-1 f||_inf`` is largest with each ``f_i = +-f_bound`` matching the signs
    of a row: ``f_bound`` times the row's 1-norm. Over ``delta`` the sums of
    ``|s_i|`` and ``|c_i|`` (three sines / cosines 120 deg apart in modulus)
    reach 2 at most, so the rows give ``(4/3) f``, ``4 f / (3 r)`` and ``f / L``;
    the ``phi`` row is worst at ``r = r_min``.

    Parameters
    ----------
    config : ControllerConfig
    f_bound : float
        [rad/s^2] >= 0.
    r_min : float
        [m] > 0.
    alpha : float or None
        The true (or worst-case) ``alpha``; None = ``config.alpha_nominal``.
    warn : bool
        If True and the condition fails, issue a `RuntimeWarning`.

    Returns
    -------
    RobustnessReport
    """
    f = require_range("f_bound", f_bound, 0.0)
    r_min = require_range("r_min", r_min, 0.0, low_open=True)
    a = config.alpha_nominal if alpha is None else alpha
    a = require_range("alpha", a, 0.0, low_open=True)
    rows = (4.0 / 3.0 * f, 4.0 * f / (3.0 * r_min), f / config.geometry.L)
    worst = max(range(3), key=lambda i: rows[i])
    k_max = rows[worst]
    k_req = k_max / a
    k2 = float(config.k2)
    if max(rows[0], rows[2]) / a > k2:
        r_from = math.inf
    elif f == 0.0:
        r_from = 0.0
    else:
        r_from = 4.0 * f / (3.0 * a * k2) if k2 > 0 else math.inf
    report = RobustnessReport(f, r_min, a, k_max, k_req, k2, k2 >= k_req, worst, r_from)
    if warn and not report.satisfied:
        warnings.warn(
            f"k2 = {k2} < k_max/alpha = {k_req:.3g} for |f_i| <= {f} at r >= {r_min} m "
            f"(condition holds from r = {r_from:.3g} m)",
            RuntimeWarning,
            stacklevel=2,
        )
    return report
