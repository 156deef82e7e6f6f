"""The ``sim`` backend: a plant in real time behind the hardware interface.

Each `read_counts` advances the plant by the wall-clock time elapsed since
the previous one (capped at ``max_step_s``, so a stalled process does not
make the robot leap), with the voltages last written held constant (zero-
order hold, as the DAC does). A gap longer than ``drive_watchdog_s`` is the
node's process stopped, not a stall: the drives' own watchdog (as the serial
board's) cuts them to 0 V at that age, and the robot coasts through the rest
of the gap (up to `MAX_COAST_S`). Frozen instead, it resumed at full speed
against a held reference and the law braked at 24 V. The physics is the plant's: by default
`omni_polar_control.plants.eq11.Eq11Plant`, the same class the offline
simulator drives (Eq. 11 drives, α, β from a schedule, Eq. 2 pose, slip,
acceleration noise), or any `PlantKind` through
`omni_polar_control.plants.factory.make_plant`. What is hardware stays
here: the counters are quantised like the real ones (counts/rev of the
encoder configuration, 32-bit wrap, per-wheel sign) and the voltages are
those the DAC codes represent, so the DAC resolution is in the loop too.

Friction (Eq. 11 plant): with ``coulomb_friction`` (the default) f acts
against the motion, ``f sign(omega)``, and a wheel at rest stays at rest
while ``|alpha U| <= f``; without it f is the constant term of Eq. 11 exactly.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.eq11 import Eq11Config, Friction
from omni_polar_control.plants.factory import make_plant
from omni_polar_control.plants.family import FAMILY_SEED, Member
from omni_polar_control.plants.motor import MotorParams, ParamSchedule
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_hw.backends.base import Backend, BackendError, BackendHealth, BackendStatus
from omni_polar_hw.encoders import EncoderConfig

_WRAP = 1 << 32
MAX_COAST_S = 10.0  # [s] of a gap coasted at most (the robot is at rest long before)
#: A read at most this long [s] after the instant an idle call took the plant to (the
#: timer's wake-up) takes its counts from there to first order: angle + speed * lead.
#: Its error, acceleration * lead**2 / 2, is 2.5e-5 rad at 50 rad/s² and 1 ms, a tenth
#: of a count of the default encoder (2.6e-4 rad); the timer wakes ~0.1 ms late, a
#: thousandth. A later read integrates the rest, as without.
LOOK_AHEAD_TOLERANCE_S = 0.001
#: An idle call takes the plant ahead to the next read only if that is this close [s].
LOOK_AHEAD_MAX_S = 0.005


@dataclass(frozen=True)
class SimConfig:
    """The simulated robot.

    Attributes
    ----------
    motor : MotorParams
        Nominal α [rad/(s² V)], β [1/s].
    schedule : tuple of (t0, t1, alpha, beta)
        Intervals [s] where other α, β hold (the paper's 30-35 s jump).
    f : tuple of 3 float
        Disturbance / friction [rad/s²] per wheel.
    coulomb_friction : bool
        See the module docstring.
    geometry : Geometry
    encoder : EncoderConfig
        Counts per wheel turn and signs, as on the real robot.
    initial_pose : tuple of 3 float
        ``(x, y, theta)`` [m, m, rad] at open.
    slip : tuple of 3 float
        Fraction in [0, 1) of each wheel's rim speed lost at the ground
        (the encoders still see the full wheel speed).
    accel_noise : float
        Standard deviation [rad/s²] of white noise on each wheel's acceleration.
    count_noise : int
        Uniform jitter [counts] added to each reading (0: none).
    encoder_phase : float
        In [0, 1): where each wheel starts within its first count, as a
        fraction of a count past the counter's edge (0.5: mid-count, unbiased
        readings; 0: on an edge, every reading half a count low on average).
        See `omni_polar_control.sim.simulate.SimOptions.encoder_phase`.
    max_step_s, substep_s : float
        Cap on one advance and the integration substep [s].
    drive_watchdog_s : float
        A gap between advances longer than this [s] cuts the voltages to 0 V
        for the rest of it (the module docstring); 0: never.
    seed : int
    plant_kind : PlantKind
        The plant model (default EQ11: the fields above; the others take ``platform``).
    platform : PlatformParams or None
        The rigid-body or multibody plant's platform (None = its defaults).
    family_seed, family_draw : int
        The plant family draw chosen (``family_draw`` -1: none).
    member : omni_polar_control.plants.family.Member or None
        That draw (its kind and platform are ``plant_kind`` and ``platform``; the
        plant is seeded with its ``plant_seed``, not ``seed``). None: no draw.
    """

    motor: MotorParams = field(default_factory=MotorParams)
    schedule: tuple = ()
    f: tuple = (0.3, 0.3, 0.3)
    coulomb_friction: bool = True
    geometry: Geometry = field(default_factory=Geometry)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    initial_pose: tuple = (0.0, 0.0, 0.0)
    slip: tuple = (0.0, 0.0, 0.0)
    accel_noise: float = 0.0
    count_noise: int = 0
    encoder_phase: float = 0.5
    max_step_s: float = 0.05
    substep_s: float = 0.001
    drive_watchdog_s: float = 0.25
    seed: int = 0
    plant_kind: PlantKind = PlantKind.EQ11
    platform: PlatformParams | None = None
    family_seed: int = FAMILY_SEED
    family_draw: int = -1
    member: Member | None = None

    def eq11_config(self):
        """Return the `Eq11Config` these fields describe."""
        schedule = ParamSchedule(
            self.motor, [(t0, t1, MotorParams(a, b)) for t0, t1, a, b in self.schedule])
        return Eq11Config(geometry=self.geometry, motor=schedule, f=tuple(self.f),
                          friction=Friction.COULOMB if self.coulomb_friction
                          else Friction.CONSTANT,
                          slip=tuple(self.slip), accel_noise=self.accel_noise,
                          substep_s=self.substep_s)


class SimBackend(Backend):
    """Simulated counters and outputs (see module docstring).

    Parameters
    ----------
    config : SimConfig
    stage : omni_polar_hw.outputs.OutputStage
        Decodes the DAC codes back into model volts.
    clock : callable
        Monotonic time [s]; tests pass a fake one.
    """

    name = "sim"

    def __init__(self, config, stage, clock=time.monotonic):
        self.config = config
        self.stage = stage
        self.clock = clock
        c = config
        self._sign_list = [int(v) for v in c.encoder.signs]
        # Counter jitter has its own stream: the plant's noise is seeded with `seed`.
        self._rng = np.random.default_rng([c.seed, 1])
        self._open = False
        self.lagged_s = 0.0
        self.plant = None  # built at the first open: a plant that cannot be built fails there
        self.u = np.zeros(3)
        self._last = None
        self._written = []  # (instant, DacCommand) written since the plant's time
        self._ahead = False  # an idle call took the plant to the next read's instant
        self._lead = 0.0     # the last read's instant minus the plant's time then [s]
        self.late_writes = 0  # writes dated before the plant's time (see `idle`)

    def _make_plant(self):
        c = self.config
        try:
            if c.member is not None:
                return c.member.make_plant(c.initial_pose)
            return make_plant(c.plant_kind, c.initial_pose, c.seed,
                              eq11=c.eq11_config() if c.plant_kind is PlantKind.EQ11 else None,
                              platform=c.platform)
        except OmniPolarError as e:
            raise BackendError(f"sim plant {c.plant_kind.value}: {e}") from e

    def reset_state(self):
        """Put the robot back at the initial pose, at rest, clock at 0."""
        if self.plant is None:
            self.plant = self._make_plant()
        self.plant.reset(self.config.initial_pose, 0.0)
        self.u = np.zeros(3)
        self._last = None
        self._written = []
        self._ahead = False
        self._lead = 0.0

    # The plant's state, as the node and tests read it.
    @property
    def t(self):
        """Simulated time since open [s] (0 before the first open)."""
        return 0.0 if self.plant is None else self.plant.t

    @property
    def omega(self):
        """Wheel speeds [rad/s], shape (3,)."""
        return self.plant.wheel_speeds()

    @property
    def angle(self):
        """Wheel angles [rad] since open, shape (3,) (what the counters count)."""
        return self.plant.wheel_angles()

    @property
    def pose(self):
        """True ``(x, y, theta)`` [m, m, rad], shape (3,)."""
        return self.plant.pose()

    @property
    def body_velocity(self):
        """True ``(x', y', theta')`` [m/s, m/s, rad/s] in ``odom``, shape (3,)."""
        return self.plant.body_velocity()

    def open(self):
        """Start the simulated clock."""
        self.reset_state()
        self._last = self.clock()
        self._open = True

    def advance(self, dt):
        """Advance the plant by ``dt`` [s] with the held voltages."""
        self.plant.step(self.u, dt)

    def _sync(self, now=None):
        """Bring the plant to now: each voltage written since acts from its own instant."""
        if not self._open:
            raise BackendError("sim backend not open")
        self._apply_written()
        self._advance_to(self.clock() if now is None else now)

    def _apply_written(self):
        for t_w, command in self._written:
            if t_w < self._last:  # the plant was taken ahead past it (see `idle`)
                self.late_writes += 1
            self._advance_to(t_w)
            self.u = self.stage.decode(command)
        self._written.clear()

    def _advance_to(self, t):
        dt = t - self._last
        if dt <= 0.0:
            return  # already there (or ahead): the plant's time never goes back
        self._last = t
        c = self.config
        if dt > c.max_step_s:
            self.advance(c.max_step_s)
            coast = 0.0
            if c.drive_watchdog_s > 0.0 and dt > c.drive_watchdog_s:
                coast = min(dt - c.drive_watchdog_s, MAX_COAST_S)
                self.u = np.zeros(3)  # the watchdog's 0 V, until the next write
                self.plant.step(self.u, coast)
            self.lagged_s += dt - c.max_step_s - coast  # the time the plant did not live
            return
        self.advance(dt)

    apply_fraction = 0.0  # the written voltage acts from the instant write_outputs reads the clock

    def idle(self, next_read=None):
        """Advance the plant with the held voltages, off the sample's path.

        The same integration as the read's, split at another instant: the voltage
        is held between writes either way, and the voltages written since the last
        advance act from their own instants.

        Parameters
        ----------
        next_read : float, optional
            Monotonic instant [s] of the next read, when nothing but a stop can be
            written before it (the hardware node: the newest reading answered). The
            plant is then taken on to that instant (at most `LOOK_AHEAD_MAX_S` ahead),
            and a read up to `LOOK_AHEAD_TOLERANCE_S` after it takes its counts from
            there (see `read_counts`): no integration is left on the sample's path. A
            write that comes in between all the same (an e-stop, a deactivation's 0 V)
            acts from the instant the plant was taken to, at most ``next_read - now``
            late, and is counted (``late_writes`` in `health`). Without it: to now.
        """
        if not self._open:
            return
        self._sync()
        if next_read is not None and 0.0 < next_read - self._last <= LOOK_AHEAD_MAX_S:
            self._advance_to(next_read)
            self._ahead = True

    def read_counts(self):
        """Advance to now and return the quantised counters (uint32, chip signs).

        After an idle call that took the plant to this read's expected instant, the
        counts are of the plant's angles carried to now by its wheel speeds, to first
        order (a read later than `LOOK_AHEAD_TOLERANCE_S` integrates the rest first).
        """
        if not self._open:
            raise BackendError("sim backend not open")
        now = self.clock()
        if self._ahead:
            self._apply_written()
            if now - self._last > LOOK_AHEAD_TOLERANCE_S:
                self._advance_to(now)
        else:
            self._sync(now)
        self._ahead = False
        lead = self._lead = now - self._last  # 0 unless the plant was taken ahead
        st = self.plant.state()
        c = self.config
        rpc, phase = c.encoder.rad_per_count, c.encoder_phase
        # Plain floats on the sample's path (numpy's calls on 3 values cost more); the
        # counts are floor(angle / rpc + phase), signed, then wrapped.
        s1, s2, s3 = self._sign_list
        counts = [math.floor((st.q1 + st.w1 * lead) / rpc + phase) * s1,
                  math.floor((st.q2 + st.w2 * lead) / rpc + phase) * s2,
                  math.floor((st.q3 + st.w3 * lead) / rpc + phase) * s3]
        k = c.count_noise
        if k:
            counts = [v + int(n) for v, n in zip(counts, self._rng.integers(-k, k + 1, 3))]
        return counts[0] % _WRAP, counts[1] % _WRAP, counts[2] % _WRAP

    def write_outputs(self, command):
        """Hold the model voltages the codes represent until the next write.

        The plant is not advanced here but at the next read or idle call, with the
        voltage before this write up to its instant: the same integration, off the
        write's path (the answer's latency).
        """
        if not self._open:
            raise BackendError("sim backend not open")
        self._written.append((self.clock(), command))  # decoded when it is applied

    def true_pose(self):
        """Return the true ``(x, y, theta)`` [m, m, rad] (theta unwrapped) of the last read.

        Carried from the plant's time to the read's instant by the body velocity, as
        the counts are (`read_counts`).
        """
        lead = self._lead
        if lead == 0.0:
            return tuple(float(v) for v in self.pose)
        return tuple(float(p + v * lead) for p, v in zip(self.pose, self.body_velocity))

    def health(self):
        """Report OK while open, and the time lost to stalls."""
        st = BackendStatus.OK if self._open else BackendStatus.CLOSED
        return BackendHealth(st, f"sim t = {self.t:.3f} s", 0,
                             {"sim_time_s": f"{self.t:.3f}", "lagged_s": f"{self.lagged_s:.3f}",
                              "late_writes": str(self.late_writes)})

    def close(self):
        """Stop the simulated clock."""
        self._open = False
