"""The one plant interface: what the offline simulator and the ``sim`` backend drive.

A plant holds the true state of the robot: three wheel angles and speeds (what
the encoders see) and the body's pose in ``odom`` (what a motion-capture
system would see; with slip the two disagree). The caller holds the voltages
constant over each `Plant.step` (zero-order hold, as the DAC does) and has
already limited them to what the drives can take.
"""

import abc
import enum
from typing import NamedTuple


class PlantKind(enum.Enum):
    """Which plant model."""

    EQ11 = "eq11"              # the paper's: three independent drives (Eq. 11)
    RIGID_BODY = "rigid_body"  # one rigid body on three motor-driven wheels, with slip
    MUJOCO = "mujoco"          # a multibody model: wheels with passive rollers, contact


class PlantState(NamedTuple):
    """One snapshot of a plant as plain floats (what a fast loop unpacks at once).

    Attributes
    ----------
    t : float
        Plant time [s].
    x, y, theta : float
        True body pose in ``odom`` [m, m, rad] (theta unwrapped).
    q1, q2, q3 : float
        Wheel angles [rad] (what the encoders count).
    w1, w2, w3 : float
        Wheel speeds [rad/s].
    """

    t: float
    x: float
    y: float
    theta: float
    q1: float
    q2: float
    q3: float
    w1: float
    w2: float
    w3: float


class StepClock:
    """A plant's time: ``t_base + k dt`` over a run of equal steps ``dt``.

    No drift over 10^5 additions, so a schedule's edge falls on the step a
    caller computes as ``k dt``; a step of another length starts a new run.
    """

    __slots__ = ("base", "k", "dt")

    def __init__(self, t=0.0):
        self.base, self.k, self.dt = float(t), 0, None

    @property
    def t(self):
        """The time [s]."""
        return self.base if self.dt is None else self.base + self.k * self.dt

    def start_step(self, dt):
        """Begin a step of ``dt`` [s] > 0; return ``(its start time [s], dt changed)``."""
        changed = dt != self.dt
        if changed:
            self.base, self.k, self.dt = self.t, 0, dt
        return self.base + self.k * dt, changed

    def end_step(self):
        """Count the step begun by `start_step` as done."""
        self.k += 1


class Plant(abc.ABC):
    """A three-wheel omnidirectional robot: voltages in, wheel angles and body pose out."""

    @abc.abstractmethod
    def reset(self, pose, t=0.0):
        """Put the body at rest at ``pose`` = ``(x, y, theta)`` [m, m, rad]; clock to ``t`` [s]."""

    @abc.abstractmethod
    def step(self, volts, dt):
        """Advance ``dt`` [s] with ``volts`` (shape (3,), [V]) held constant."""

    @property
    @abc.abstractmethod
    def t(self):
        """The plant's time [s]."""

    @abc.abstractmethod
    def wheel_angles(self):
        """Return the wheel angles [rad], shape (3,): what the encoders count."""

    @abc.abstractmethod
    def wheel_speeds(self):
        """Return the wheel speeds [rad/s], shape (3,)."""

    @abc.abstractmethod
    def pose(self):
        """Return the true body pose ``(x, y, theta)`` [m, m, rad] in ``odom``."""

    @abc.abstractmethod
    def body_velocity(self):
        """Return the true body velocity ``(x', y', theta')`` [m/s, m/s, rad/s] in ``odom``."""

    def state(self):
        """Return a `PlantState` (time, pose, wheel angles, wheel speeds) as floats.

        This default reads the abstract methods; a plant whose state already is
        floats returns them directly (the offline simulator calls this each period).
        """
        x, y, th = (float(v) for v in self.pose())
        q1, q2, q3 = (float(v) for v in self.wheel_angles())
        w1, w2, w3 = (float(v) for v in self.wheel_speeds())
        return PlantState(float(self.t), x, y, th, q1, q2, q3, w1, w2, w3)
