"""The offline simulator's realism switches (`SimOptions`) and the plant they choose.

`make_sim_plant` is where a run's plant comes from: the scenario's
``plant_kind`` if it names one, else ``SimOptions.plant_kind``, built by
`omni_polar_control.plants.factory.make_plant`. The Eq. 11 plant takes the
scenario's alpha, beta (or their schedule), f and the options' slip and
friction mode; the rigid-body and multibody plants take a `PlatformParams`
(``SimOptions.platform``, or one whose lifted wheel responds like the
scenario's alpha, beta) and have their own friction and slip.
"""

import enum
import math
from dataclasses import dataclass

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.eq11 import Eq11Config, Friction
from omni_polar_control.plants.factory import make_plant
from omni_polar_control.plants.motor import ParamSchedule
from omni_polar_control.plants.platform import PlatformParams

#: Plant states beyond these are taken as divergence and stop the run.
POSITION_BOUND_M = 1e6
OMEGA_BOUND = 1e7


class Disturbance(enum.Enum):
    """How the wheel disturbance ``f`` of Eq. 11 behaves."""

    NONE = 0
    CONSTANT = 1
    RANDOM = 2  # uniform in [-f, f], independent per wheel, redrawn every period


class FromScenario(enum.Enum):
    """Marker: take the value from the scenario."""

    VALUE = 0


FROM_SCENARIO = FromScenario.VALUE


@dataclass(frozen=True)
class SimOptions:
    """Realism switches of the simulator (defaults: the ideal plant of the scenario).

    Attributes
    ----------
    real_encoders : bool
        Quantize the wheel angles to counts; the measured pose is dead
        reckoning of the quantized angles (Eq. 2, exact on SE(2)) and the
        measured speeds are count differences over the period.
    encoder_ppr : int
        Encoder pulses per motor revolution (300; ×4 quadrature).
    gear_ratio : float
        Motor turns per wheel turn ``r_g`` (20).
    encoder_phase : float
        In [0, 1): where each wheel's angle starts within its first count, as a
        fraction of a count past the counter's edge. 0.5 (default) is the
        middle of a count, the expected value of a start nobody aligned: the
        readings are then unbiased. 0 starts exactly on an edge, the worst
        case: every reading lags by half a count on average while the wheel
        turns forward, and dead reckoning turns the whole path by that heading
        bias (on `payload`, 11 m from the pole, it doubles the true error).
    dac_bits : int or None
        Quantize the commanded voltage to this many bits over
        ``±dac_range_v`` (None = ideal).
    dac_range_v : float
        DAC full scale [V].
    plant_voltage_limit : float or None or FROM_SCENARIO
        Per-wheel clamp of the applied voltage [V] (None = unlimited).
    delay_steps : int
        Commands take effect this many periods late (1 = one-sample delay).
    delay_s : float
        And this much later still [s], any fraction of a period or more: a
        command computed from the reading at ``t`` takes effect at ``t +
        delay_steps / rate + delay_s``, the previous one holding until then
        (the graph's read→write latency, ``WheelState.answer_latency``, is about
        a millisecond with the sample-triggered nodes).
    latency_trace_s : tuple of float or None
        Instead of one delay, the measured latency [s] of each answer, used in
        order and cyclically (a bag's ``answer_latency`` values; ``inf`` or
        NaN: never answered), written by the hardware node's answer rule
        (`omni_polar_control.sim.replayed_timing`). With it, ``delay_steps``
        and ``delay_s`` stay 0.
    interval_trace_s : tuple of float or None
        With ``latency_trace_s``: the measured interval [s] from each reading
        to the next, in order and cyclically (a bag's ``wheel_states`` stamps
        differenced), instead of ``1 / rate_hz``: the law's ``dt`` follows it
        (capped at three periods, as in the controller node) and the voltage
        holds over a long one, as the DAC held it while the hardware stalled.
    disturbance : Disturbance
    disturbance_value : float or None
        ``f`` [rad/s²]; None = the scenario's.
    plant : MotorParams or None
        True α, β (None = the scenario's, including its schedule).
    slip_fraction : float
        In [0, 1): fraction of each wheel's rim speed lost to slip (Eq. 11 plant only).
    substep_s : float
        Largest integration substep of the Eq. 11 plant [s] (each period is split evenly).
    seed : int
        Seed of the random disturbance and of the plant.
    stop_on_divergence : bool
        End the run when the plant state leaves `POSITION_BOUND_M` /
        `OMEGA_BOUND` or becomes non-finite.
    start_ramp_s : float
        Start the reference from rest over this time [s]
        (`omni_polar_control.core.reference.start_ramp.StartRamp`); 0 = as the scenario
        defines it (the paper's runs).
    plant_kind : PlantKind
        The plant model of scenarios that do not name one (default EQ11).
    friction : Friction
        How the Eq. 11 plant's f acts: ``CONSTANT`` (Eq. 11 as printed, the
        default) or ``COULOMB`` (against the motion, with stiction).
    platform : PlatformParams or None
        The platform of the rigid-body and multibody plants; None = the
        default platform with motor constants whose lifted wheel responds
        like the scenario's alpha, beta (``PlatformParams.from_free_wheel``).
    """

    real_encoders: bool = False
    encoder_ppr: int = 300
    gear_ratio: float = 20.0
    encoder_phase: float = 0.5
    dac_bits: int | None = None
    dac_range_v: float = 24.0
    plant_voltage_limit: object = FROM_SCENARIO
    delay_steps: int = 0
    delay_s: float = 0.0
    latency_trace_s: tuple | None = None
    interval_trace_s: tuple | None = None
    disturbance: Disturbance = Disturbance.CONSTANT
    disturbance_value: float | None = None
    plant: object = None
    slip_fraction: float = 0.0
    substep_s: float = 0.01
    seed: int = 0
    stop_on_divergence: bool = True
    start_ramp_s: float = 0.0
    plant_kind: PlantKind = PlantKind.EQ11
    friction: Friction = Friction.CONSTANT
    platform: PlatformParams | None = None

    def delay_split(self, dt):
        """Return ``(whole periods, remaining seconds)`` of the total delay at period ``dt``."""
        total = self.delay_steps * dt + self.delay_s
        whole = int(math.floor(total / dt + 1e-9))
        rest = total - whole * dt
        return whole, (rest if rest > 1e-12 else 0.0)

    @property
    def counts_per_rev(self):
        """Encoder counts per wheel turn (``ppr × 4 × r_g``)."""
        return self.encoder_ppr * 4 * self.gear_ratio

    def validate(self):
        """Check the options; return ``self``. Raises `ParameterError`."""
        require_range("encoder_ppr", self.encoder_ppr, 1)
        require_range("gear_ratio", self.gear_ratio, 0.0, low_open=True)
        require_range("encoder_phase", self.encoder_phase, 0.0, 1.0, high_open=True)
        if self.dac_bits is not None and not (
            isinstance(self.dac_bits, int) and 1 <= self.dac_bits <= 32
        ):
            raise ParameterError("dac_bits", self.dac_bits, "must be an int in [1, 32] or None")
        require_range("dac_range_v", self.dac_range_v, 0.0, low_open=True)
        if self.plant_voltage_limit not in (None, FROM_SCENARIO):
            require_range("plant_voltage_limit", self.plant_voltage_limit, 0.0, low_open=True)
        if not (isinstance(self.delay_steps, int) and 0 <= self.delay_steps <= 100):
            raise ParameterError("delay_steps", self.delay_steps, "must be an int in [0, 100]")
        require_range("delay_s", self.delay_s, 0.0, 10.0)
        if self.latency_trace_s is not None:
            trace = self.latency_trace_s
            if not isinstance(trace, tuple) or not trace \
                    or not all(_latency_ok(v) for v in trace):
                raise ParameterError("latency_trace_s", _summary(trace, _latency_ok),
                                     "must be a non-empty tuple of latencies >= 0 [s] "
                                     "(inf or NaN: no answer)")
            if self.delay_steps or self.delay_s:
                raise ParameterError("latency_trace_s", "(a trace)",
                                     "replaces delay_steps and delay_s: leave those 0")
        if self.interval_trace_s is not None:
            trace = self.interval_trace_s
            if not isinstance(trace, tuple) or not trace or not all(v > 0.0 for v in trace):
                raise ParameterError("interval_trace_s", _summary(trace, lambda v: v > 0.0),
                                     "must be a non-empty tuple of intervals > 0 [s]")
            if self.latency_trace_s is None:
                raise ParameterError("interval_trace_s", "(a trace)",
                                     "needs latency_trace_s (the answers of those readings)")
        if not isinstance(self.disturbance, Disturbance):
            raise ParameterError("disturbance", self.disturbance, "must be a Disturbance")
        if self.disturbance_value is not None:
            require_range("disturbance_value", self.disturbance_value, 0.0)
        require_range("slip_fraction", self.slip_fraction, 0.0, 1.0, high_open=True)
        require_range("substep_s", self.substep_s, 0.0, low_open=True)
        require_range("start_ramp_s", self.start_ramp_s, 0.0)
        if not isinstance(self.plant_kind, PlantKind):
            raise ParameterError("plant_kind", self.plant_kind, "must be a PlantKind")
        if not isinstance(self.friction, Friction):
            raise ParameterError("friction", self.friction, "must be a Friction")
        if self.friction is Friction.COULOMB and self.disturbance is Disturbance.RANDOM:
            raise ParameterError("friction", self.friction,
                                 "must be CONSTANT with a RANDOM disturbance (f of either sign)")
        if self.platform is not None and not isinstance(self.platform, PlatformParams):
            raise ParameterError("platform", self.platform, "must be PlatformParams or None")
        return self


@dataclass
class SimPlant:
    """A run's plant and what the simulator logs about it.

    Attributes
    ----------
    kind : PlantKind
    plant : omni_polar_control.plants.base.Plant
    params_at : callable
        ``params_at(t)`` -> the true ``(alpha, beta)`` at ``t`` [s] (for the
        physical plants: their lifted wheel's, constant).
    f_constant : tuple of 3 float
        The f logged each period when not random (NaN for the physical plants).
    f_value : float
        The magnitude a random disturbance draws within.
    """

    kind: PlantKind
    plant: object
    params_at: object
    f_constant: tuple
    f_value: float


def _latency_ok(v):
    return v >= 0.0 or math.isnan(v)  # inf and NaN: no answer


def _summary(trace, ok):
    """Return a trace as an error message shows it: type, length, first values not ``ok``."""
    if not isinstance(trace, (tuple, list)) or not trace:
        return trace
    bad = [v for v in trace if not ok(v)][:3]
    return f"{type(trace).__name__} of {len(trace)} values" + (f", e.g. {bad}" if bad else "")


def make_sim_plant(scenario, opts, geometry, initial_pose):
    """Build the plant of a run of ``scenario`` with ``opts`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    opts : SimOptions
        Validated.
    geometry : Geometry
        The platform's L, R [m] (the controller's: the plant is the nominal robot).
    initial_pose : tuple of 3 float
        ``(x, y, theta)`` [m, m, rad].

    Returns
    -------
    SimPlant

    Raises
    ------
    ParameterError
        For options that the chosen plant cannot honour (slip fraction, Coulomb
        friction off the Eq. 11 plant) or a plant that cannot be imported.
    """
    kind = getattr(scenario, "plant_kind", None) or opts.plant_kind
    base = opts.plant if opts.plant is not None else scenario.plant
    if kind is PlantKind.EQ11:
        if opts.plant is not None:
            schedule = ParamSchedule(opts.plant)
        elif scenario.schedule is not None:
            schedule = scenario.schedule
        else:
            schedule = ParamSchedule(scenario.plant)
        f_val = scenario.disturbance if opts.disturbance_value is None else opts.disturbance_value
        f_c = 0.0 if opts.disturbance is Disturbance.NONE else float(f_val)
        slip = float(opts.slip_fraction)
        cfg = Eq11Config(geometry=geometry, motor=schedule, f=(f_c, f_c, f_c),
                         friction=opts.friction, slip=(slip, slip, slip),
                         substep_s=opts.substep_s)
        plant = make_plant(kind, initial_pose, opts.seed, eq11=cfg)
        return SimPlant(kind, plant, plant.params_at, (f_c, f_c, f_c), float(f_val))
    if opts.slip_fraction > 0.0:
        raise ParameterError("slip_fraction", opts.slip_fraction,
                             f"must be 0 with the {kind.value} plant (it slips by its own "
                             "contact model)")
    if opts.friction is not Friction.CONSTANT:
        raise ParameterError("friction", opts.friction,
                             f"is for the Eq. 11 plant; the {kind.value} plant has its own")
    platform = opts.platform
    if platform is None:
        platform = PlatformParams.from_free_wheel(base.alpha, base.beta, geometry=geometry,
                                                  gear_ratio=opts.gear_ratio)
    plant = make_plant(kind, initial_pose, opts.seed, platform=platform)
    ab = platform.free_wheel_alpha_beta()
    nan3 = (math.nan, math.nan, math.nan)
    return SimPlant(kind, plant, lambda _t: ab, nan3, 0.0)


def family_options(member, rate_hz, duration_s, **changes):
    """Return the `SimOptions` of a run on a plant family member (`plants.family.Member`).

    Quantized encoders (the defaults' 24000 counts per wheel turn), the
    member's platform, plant kind and plant seed, and its timing: the fixed
    one-sample delay (``delay_steps=1``) for a member without one, else its
    `Timing.traces` over ``duration_s`` at ``rate_hz`` [Hz]. ``changes``
    override any field.
    """
    kw = {"real_encoders": True, "platform": member.platform, "plant_kind": member.kind,
          "seed": member.plant_seed}
    if member.timing is None:
        kw["delay_steps"] = 1
    else:
        kw["latency_trace_s"], kw["interval_trace_s"] = member.timing.traces(rate_hz,
                                                                              duration_s)
    kw.update(changes)
    return SimOptions(**kw)
