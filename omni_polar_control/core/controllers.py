"""The controllers the simulator and ``controller_node`` run: `make_controller`.

Each controller has ``reset(measurement)`` and ``step(measurement, reference,
dt) -> ControlOutput``. The shared machinery (soft start, input/output guards)
is in `omni_polar_control.core.control.base`, the limit rules and ``speed_scale``
in `omni_polar_control.core.control.limits`; the
configuration and presets in `omni_polar_control.core.presets`; the estimate
update in `omni_polar_control.core.paper.adaptation`.

Per step of a polar controller:

1. soft start of the reference (``SOFT_START`` while blending);
2. the law (`omni_polar_control.core.paper.law_engine.evaluate`) with the small-r guard
   (``T``, ``T^-1`` and their rates at ``max(r, r_min)``, ``SMALL_R_GUARD``
   when ``r < r_min``; so ``phi'`` is estimated as if ``r = r_min`` and the
   ``1/r`` terms stay bounded by ``1/r_min``)
   and the uniform ``omega*`` limit (``OMEGA_STAR_LIMITED``);
3. ``REFERENCE_INFEASIBLE`` when the reference says so, or, outside path
   following, when its feed-forward alone ``max |T z_d'| / R`` exceeds the
   ``omega*`` limit or the steady speed ``U_max alpha/beta`` the nominal drive
   reaches: the command is limited, the reference is kept;
4. the uniform voltage limit (``VOLTAGE_SATURATED``);
5. ``speed_scale = min(1, omega* scale, U scale)``;
6. the adaptive controller then advances ``alpha_hat``, ``beta_hat`` (and
   ``f_hat`` when ``lambda_f > 0``; `adaptation.adaptation_update`); the
   published estimates are the ones for the next period.
"""

import math

from omni_polar_control.core.control.base import ControllerBase
from omni_polar_control.core.control.baseline import CartesianPIController
from omni_polar_control.core.control.limits import uniform_factor
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.paper.adaptation import Estimates, adaptation_update
from omni_polar_control.core.paper.adaptation_options import AdaptationRule  # noqa: F401
from omni_polar_control.core.paper.law_engine import evaluate
from omni_polar_control.core.paper.robustness import RobustnessReport, robustness_check  # noqa: F401
from omni_polar_control.core.platform.law import PlatformController
from omni_polar_control.core.presets import ControllerConfig, Preset  # noqa: F401
from omni_polar_control.core.types import ControllerKind, LimitFlags, ReferenceKind

# Re-exported (F401 above): this module is the contract's home for these names.
__all__ = [
    "AdaptationRule",
    "ControllerConfig",
    "ControllerKind",
    "Preset",
    "RobustnessReport",
    "make_controller",
    "robustness_check",
]


class PolarController(ControllerBase):
    """The kinematic (Eq. 14), robust (Eq. 20) or adaptive robust (Eq. 26) controller.

    Parameters
    ----------
    kind : ControllerKind
        ``KINEMATIC``, ``ROBUST`` or ``ADAPTIVE``.
    config : ControllerConfig
    """

    def __init__(self, kind, config):
        if kind not in (ControllerKind.KINEMATIC, ControllerKind.ROBUST, ControllerKind.ADAPTIVE):
            raise ValueError(f"PolarController: unsupported kind {kind!r}")
        self.kind = kind
        super().__init__(config)

    def _reset_state(self):
        self.alpha_hat = float(self.config.alpha_hat0)
        self.beta_hat = float(self.config.beta_hat0)
        self.f_hat = float(self.config.f_hat_initial)

    def _reset_integrators(self):
        """Nothing to reset: the polar laws have no integrators, only estimates."""

    def estimates(self):
        """Return ``alpha_hat``, ``beta_hat`` (and ``f_hat`` if estimated) of the adaptive law."""
        if self.kind is ControllerKind.ADAPTIVE:
            out = {"alpha_hat": self.alpha_hat, "beta_hat": self.beta_hat}
            if self.config.lambda_f > 0.0:
                out["f_hat"] = self.f_hat
            return out
        return {}

    def _compute(self, z, omega, ref, dt):
        cfg = self.config
        adaptive = self.kind is ControllerKind.ADAPTIVE
        if adaptive:
            a, b, fh = self.alpha_hat, self.beta_hat, self.f_hat
        else:
            a, b, fh = cfg.alpha_nominal, cfg.beta_nominal, 0.0
        w_lim = cfg.omega_star_limit_value
        u_lim = cfg.voltage_limit_value
        res = evaluate(
            z, omega, ref.z_d, ref.z_d_dot, ref.z_d_ddot, a, b,
            L=cfg.geometry.L, R=cfg.geometry.R, kp=cfg.kp, k1=cfg.k1, k2=cfg.k2,
            lambda_alpha=cfg.lambda_alpha if adaptive else 0.0,
            lambda_beta=cfg.lambda_beta if adaptive else 0.0,
            boundary_layer=cfg.boundary_layer, r_min=cfg.r_min,
            omega_star_limit=w_lim, kinematic_only=self.kind is ControllerKind.KINEMATIC,
            f_hat=fh,
        )  # fmt: skip
        # Flags gather as a plain int: IntFlag arithmetic costs more than the law here.
        flags = 0
        if z[0] < cfg.r_min:
            flags |= LimitFlags.SMALL_R_GUARD.value
        if res.omega_star_scale < 1.0:
            flags |= LimitFlags.OMEGA_STAR_LIMITED.value
        # Steady wheel speed the nominal drive reaches at the limit (unbounded if beta = 0).
        steady_max = u_lim * cfg.alpha_nominal / cfg.beta_nominal if cfg.beta_nominal else math.inf
        if not ref.feasible or (
            ref.kind is not ReferenceKind.PATH_FOLLOWING
            and res.omega_feedforward_max > min(w_lim, steady_max)
        ):
            flags |= LimitFlags.REFERENCE_INFEASIBLE.value
        s_u, peak = uniform_factor(res.voltage.tolist(), u_lim)
        u = res.voltage
        if s_u < 1.0:
            u = res.voltage * s_u
            flags |= LimitFlags.VOLTAGE_SATURATED.value
        # With a margin < 1 the path slows before U reaches the limit (headroom for feedback).
        s_speed = s_u
        if cfg.speed_voltage_margin < 1.0:
            margin_v = cfg.speed_voltage_margin * u_lim
            s_speed = margin_v / peak if peak > margin_v else 1.0
        speed_scale = min(1.0, res.omega_star_scale, s_speed)
        ok = res.finite
        if adaptive and ok and not self.frozen:  # frozen: the drives are off
            est, pflags = adaptation_update(cfg, Estimates(a, b, fh), res, dt, s_u)
            if math.isfinite(est.alpha + est.beta + est.f):
                self.alpha_hat, self.beta_hat, self.f_hat = est.alpha, est.beta, est.f
                flags |= int(pflags)
            else:
                ok = False
        # res.finite covers u (U scaled by a factor in (0, 1]), omega*, eta and Z_e.
        return u, res.omega_star, res.eta, res.pose_error, flags, speed_scale, ok


def make_controller(kind, config):
    """Return a fresh controller of ``kind`` configured by ``config``.

    Parameters
    ----------
    kind : ControllerKind
    config : ControllerConfig
        Validated here (raises `ParameterError` naming the bad field).

    Returns
    -------
    object
        With ``reset(measurement)`` and ``step(measurement, reference, dt)``
        returning `ControlOutput`, plus ``last_fault`` / ``fault_count``.
    """
    if kind is ControllerKind.CARTESIAN_PI:
        return CartesianPIController(config)
    if kind is ControllerKind.PLATFORM:
        return PlatformController(config)
    if not isinstance(kind, ControllerKind):
        raise ParameterError("kind", kind, "must be a ControllerKind")
    return PolarController(kind, config)
