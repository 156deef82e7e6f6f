"""The ``sim`` backend: the Eq. 11 plant in real time behind the hardware interface.

Each `read_counts` advances the plant by the wall-clock time elapsed since
the previous one (capped at ``max_step_s``, so a stalled process does not
make the robot leap), with the voltages last written held constant (zero-
order hold, as the DAC does). Wheel speeds follow Eq. 11,
``omega_dot = alpha U - beta omega - f`` (`omni_polar_control.plants.motor`), with
α, β from a `ParamSchedule`; the pose integrates ``[x', y', theta'] =
P(theta)^-1 R omega_ground`` (Eq. 2, `omni_polar_control.core.kinematics`).
The counters are quantised like the real ones (counts/rev of the encoder
configuration, 32-bit wrap, per-wheel sign) and the voltages are those the
DAC codes represent, so the DAC resolution is in the loop too.

Friction: with ``coulomb_friction`` (the default) f acts against the
motion, ``f sign(omega)``, and a wheel at rest stays at rest while
``|alpha U| <= f``; without it f is the constant term of Eq. 11 exactly.
"""

import math
import time
from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.kinematics import Geometry, body_from_wheel_speeds
from omni_polar_control.plants.motor import MotorParams, ParamSchedule
from omni_polar_hw.backends.base import Backend, BackendError, BackendHealth, BackendStatus
from omni_polar_hw.encoders import EncoderConfig

_WRAP = 1 << 32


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
    seed : int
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
    seed: int = 0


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
        self.schedule = ParamSchedule(
            c.motor, [(t0, t1, MotorParams(a, b)) for t0, t1, a, b in c.schedule])
        self._f = np.asarray(c.f, dtype=float).reshape(3)
        self._slip = np.asarray(c.slip, dtype=float).reshape(3)
        self._signs = np.asarray(c.encoder.signs, dtype=np.int64)
        self._rng = np.random.default_rng(c.seed)
        self._open = False
        self.lagged_s = 0.0
        self.reset_state()

    def reset_state(self):
        """Put the robot back at the initial pose, at rest."""
        self.t = 0.0
        self.omega = np.zeros(3)
        self.angle = np.zeros(3)
        self.pose = np.asarray(self.config.initial_pose, dtype=float).copy()
        self.body_velocity = np.zeros(3)
        self.u = np.zeros(3)
        self._last = None

    def open(self):
        """Start the simulated clock."""
        self.reset_state()
        self._last = self.clock()
        self._open = True

    def advance(self, dt):
        """Integrate the plant over ``dt`` [s] with the held voltages."""
        c = self.config
        h_max = c.substep_s
        n = max(1, math.ceil(dt / h_max - 1e-9))
        h = dt / n
        for _ in range(n):
            alpha, beta = self.schedule.at(self.t)
            drive = alpha * self.u
            if c.accel_noise > 0:
                drive = drive + self._rng.normal(0.0, c.accel_noise, 3)
            if c.coulomb_friction:
                moving = self.omega != 0
                f = np.where(moving, self._f * np.sign(self.omega),
                             np.where(np.abs(drive) > self._f, self._f * np.sign(drive), drive))
            else:
                f = self._f
            a = drive - f
            w0 = self.omega
            if beta > 0:
                e = math.exp(-beta * h)
                ws = a / beta
                w1 = ws + (w0 - ws) * e
                dang = ws * h + (w0 - ws) * (1 - e) / beta
            else:
                w1 = w0 + a * h
                dang = w0 * h + 0.5 * a * h * h
            if c.coulomb_friction:
                # Friction cannot reverse a wheel: it stops at zero within the step.
                crossed = (w0 != 0) & (np.sign(w1) != np.sign(w0))
                w1 = np.where(crossed, 0.0, w1)
                dang = np.where(crossed, 0.5 * w0 * h, dang)
            self.omega = w1
            self.angle = self.angle + dang
            ground = (1.0 - self._slip) * dang / h
            # theta' does not depend on theta (third row of P^-1), so one evaluation
            # gives the mid-step heading and the second is a midpoint step.
            th_dot = body_from_wheel_speeds(self.pose[2], ground, c.geometry)[2]
            v = body_from_wheel_speeds(self.pose[2] + 0.5 * h * th_dot, ground, c.geometry)
            self.pose = self.pose + h * v
            self.body_velocity = v
            self.t += h

    def _sync(self):
        if not self._open:
            raise BackendError("sim backend not open")
        now = self.clock()
        dt = now - self._last
        self._last = now
        if dt > self.config.max_step_s:
            self.lagged_s += dt - self.config.max_step_s
            dt = self.config.max_step_s
        if dt > 0:
            self.advance(dt)

    def read_counts(self):
        """Advance to now and return the quantised counters (uint32, chip signs)."""
        self._sync()
        rpc = self.config.encoder.rad_per_count
        counts = np.floor(self.angle / rpc + self.config.encoder_phase).astype(np.int64) \
            * self._signs
        k = self.config.count_noise
        if k:
            counts = counts + self._rng.integers(-k, k + 1, 3)
        return tuple(int(v) % _WRAP for v in counts)

    def write_outputs(self, command):
        """Hold the model voltages the codes represent until the next write."""
        if not self._open:
            raise BackendError("sim backend not open")
        self._sync()
        self.u = self.stage.decode(command)

    def true_pose(self):
        """Return the true ``(x, y, theta)`` [m, m, rad] (theta unwrapped)."""
        return tuple(float(v) for v in self.pose)

    def health(self):
        """Report OK while open, and the time lost to stalls."""
        st = BackendStatus.OK if self._open else BackendStatus.CLOSED
        return BackendHealth(st, f"sim t = {self.t:.3f} s", 0,
                             {"sim_time_s": f"{self.t:.3f}", "lagged_s": f"{self.lagged_s:.3f}"})

    def close(self):
        """Stop the simulated clock."""
        self._open = False
