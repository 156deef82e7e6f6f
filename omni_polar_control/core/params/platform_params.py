"""The platform controller's node parameters (``controller_node``, ``controller: platform``).

One `Param` row per `PlatformLawConfig` setting, named ``platform.<field>``
(the four ``adapt`` switches as ``platform.adapt_<estimate>``). The nominal
physical platform is not here: it is the robot description (``robot.*``,
`omni_polar_control.core.params.robot_description`), read once. Every row
may be changed while running (the controller keeps its estimates, integral
and observer). The defaults are `PlatformLawConfig`'s, the one place they
are written.

``delay_periods`` is no row: the node's is the one its sync mode makes
(`delay_periods_for`). Sample-triggered, the hardware writes the answer within
the period of the reading it answers, so the law predicts over no whole
period; free-running, the command waits for the hardware's next cycle: one
(`PlatformLawConfig`'s default, the offline simulator's).
"""

from omni_polar_control.core.params.param_table import Param, fields_from
from omni_polar_control.core.platform.config import ESTIMATE_NAMES, PlatformLawConfig
from omni_polar_control.core.platform.model import PlatformModel
from omni_polar_control.core.sampling import SyncMode

_D = PlatformLawConfig()
_ADAPT = tuple(f"platform.adapt_{n.removesuffix('_hat')}" for n in ESTIMATE_NAMES)


def _row(field, description, unit, low, high, **kw):
    value = getattr(_D, field)
    if isinstance(value, tuple):
        value = [float(v) for v in value]
        kw.setdefault("length", len(value))
    return Param(f"platform.{field}", value, description, unit, low, high, **kw)


#: The rows, in the order of `PlatformLawConfig`'s fields.
PARAMS = (
    _row("kp", "diagonal of K_p on [r, phi, theta]", "1/s", 1e-3, 1e3),
    _row("ki", "diagonal of K_i on the integral of the pose error", "1/s^2", 0.0, 1e4),
    _row("k1", "backstepping damping on eta", "1/s", 0.0, 1e3),
    _row("k2", "gain of the robust term k2 tanh(eta / robust_width)", "1/s^2", 0.0, 1e3),
    _row("robust_width", "width of the robust term's tanh (units of eta)", "1/s", 1e-6, 1e3),
    _row("integral_dead_zone", "pose error (rim length) under which nothing integrates",
         "m", 0.0, 0.1),
    _row("hold_dead_zone", "holding a pose: tolerance within which the robot stands silent",
         "m", 0.0, 0.1),
    _row("integral_leak_s", "holding a pose: decay time of the integral inside the "
         "tolerance; 0 = none", "s", 0.0, 100.0),
    _row("integral_limit", "bound of each integral component (rim length times time)",
         "m s", 1e-6, 10.0),
    _row("observer_bandwidth", "poles of the wheel-angle observer", "rad/s", 0.1, 200.0),
    _row("feedforward_lead", "extra prediction into the zero-order hold", "periods", 0.0, 2.0),
    _row("friction_width", "Coulomb model tau_c tanh(omega / width) (observer, adaptation)",
         "rad/s", 1e-4, 10.0),
    _row("friction_compensation_width", "Coulomb compensation tau_c tanh(omega_d / width) "
         "on the reference's wheel speeds", "rad/s", 1e-4, 10.0),
    _row("adaptation_rate", "rate of the normalised gradient; 0 = nominal model", "1/s",
         0.0, 100.0),
    _row("adaptation_excitation", "regressor norm below which adaptation slows", "N m",
         1e-9, 10.0),
    _row("adaptation_min_speed", "no adaptation while a wheel turns slower", "rad/s",
         0.0, 100.0),
    _row("adaptation_dead_zone", "no adaptation while the torque prediction error is under",
         "N m", 0.0, 10.0),
    _row("leakage", "sigma-modification towards the nominal values", "1/s", 0.0, 100.0),
    _row("trust_band", "band about the nominal values (in nominal magnitudes) within "
         "which the estimates learn without leakage", "-", 0.0, 100.0),
    _row("trust_leakage", "leakage of an estimate's change beyond trust_band", "1/s",
         0.0, 100.0),
    *(Param(name, bool(on), f"adapt {est.removesuffix('_hat').replace('_', ' ')}", "-")
      for name, est, on in zip(_ADAPT, ESTIMATE_NAMES, _D.adapt)),
    _row("mass_bounds", "projection box of the body mass estimate", "kg", -1e3, 1e4),
    _row("yaw_inertia_bounds", "projection box of the yaw inertia estimate", "kg m^2",
         -1e2, 1e3),
    _row("viscous_bounds", "projection box of the viscous friction estimate", "N m s/rad",
         -10.0, 10.0),
    _row("coulomb_bounds", "projection box of the Coulomb friction estimate", "N m",
         0.0, 10.0),
    _row("soft_start_speed", "a soft start's blend moves no faster than this", "m/s",
         1e-3, 10.0),
    _row("soft_start_yaw_rate", "a soft start's blend turns no faster than this", "rad/s",
         1e-3, 100.0),
    _row("soft_start_max_s", "the longest soft start these rates stretch to", "s", 0.0, 60.0),
    _row("speed_scale_max_decrease", "fastest fall of path following's speed scale", "1/s",
         1e-3, 100.0),
    _row("speed_scale_max_increase", "fastest rise of path following's speed scale", "1/s",
         1e-3, 100.0),
    _row("path_error_scale", "path following waits as 1 / (1 + (|p - p_d| / this)^2)", "m",
         1e-5, 10.0),
)
NAMES = tuple(p.name for p in PARAMS)


def delay_periods_for(sync):
    """Return the whole periods from a reading to its answer acting under ``sync``.

    Sample-triggered (`SyncMode`), the hardware writes an answer on arrival,
    about a millisecond after its reading: within the reading's own period,
    so 0 (the hold's sub-period start is ``feedforward_lead``'s). Free-running,
    the hardware writes it at its next cycle: 1. Offline with a sub-period delay
    0 gives 6-7 % less error than 1 (`benchmarks/bench_delay_model.py`).
    """
    return 0 if SyncMode(sync) is SyncMode.SAMPLE_TRIGGERED else 1


def config_from_values(values, model=None, sync=SyncMode.FREE_RUNNING):
    """Return the `PlatformLawConfig` of node parameter ``values`` ({``platform.*``: value}).

    Parameters
    ----------
    values : dict
        ``platform.*`` values (a missing row: `PlatformLawConfig`'s default).
    model : PlatformModel or None
        The nominal platform (None = the defaults).
    sync : SyncMode
        The node's; it sets ``delay_periods`` (`delay_periods_for`).

    Raises
    ------
    ParameterError
        Naming the first bad field (`PlatformLawConfig.validate`).
    """
    kw = fields_from(PlatformLawConfig, values, prefix="platform.")
    kw["adapt"] = tuple(bool(values.get(n, on)) for n, on in zip(_ADAPT, _D.adapt))
    kw["delay_periods"] = delay_periods_for(sync)
    return PlatformLawConfig(model=model if model is not None else PlatformModel(),
                             **kw).validate()
