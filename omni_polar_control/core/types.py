"""Value types shared by the laws, the references, the simulator and the nodes.

All arrays are float64 of shape (3,), SI units. The numbers of the enums are
the ones of the message constants (``PolarReference.KIND_*``,
``ControllerState.FLAG_*``), so conversions are a cast.
"""

import enum
import math
from dataclasses import dataclass, field

import numpy as np


def fast_frozen(cls, **values):
    """Return an instance of the frozen dataclass ``cls`` without its generated ``__init__``.

    A frozen dataclass's ``__init__`` sets each field through
    ``object.__setattr__``, about 0.1 us a field: in a control step (two such
    objects, 25 fields) that costs more than the law's arithmetic. Give every
    field; nothing is validated (callers pass numbers they just computed),
    and the instance stays frozen.
    """
    obj = object.__new__(cls)
    obj.__dict__.update(values)
    return obj


def floats3(v):
    """Return a 3-sequence as a list of Python floats (numpy scalars are slow here).

    ``ndarray.tolist`` is the fast path; for the per-sample work on 3-vectors,
    where numpy's per-call cost is several times the arithmetic.
    """
    if isinstance(v, np.ndarray):
        return v.tolist()
    return [float(v[0]), float(v[1]), float(v[2])]


def floats3_or_none(v):
    """Return a 3-vector as a list of Python floats, or None if ``v`` is not one.

    Not one: another shape or length, or entries that are not numbers. The
    per-sample checks of `floats3`'s callers, without ``numpy.asarray`` (whose
    call, on a cold sample path, costs more than the arithmetic after it).
    """
    if isinstance(v, np.ndarray):
        return v.tolist() if v.shape == (3,) else None
    try:
        if len(v) != 3:
            return None
        return [float(v[0]), float(v[1]), float(v[2])]
    except (TypeError, ValueError):
        return None


class ReferenceKind(enum.IntEnum):
    """What a reference asks for."""

    TRACKING = 0
    PATH_FOLLOWING = 1
    REGULATION = 2


class LimitFlags(enum.IntFlag):
    """Which limit or guard acted in a control step."""

    NONE = 0
    VOLTAGE_SATURATED = 1
    OMEGA_STAR_LIMITED = 2
    SMALL_R_GUARD = 4
    ALPHA_PROJECTED = 8
    BETA_PROJECTED = 16
    SOFT_START = 32
    REFERENCE_INFEASIBLE = 64
    INPUT_STALE = 128


class HoldReason(enum.IntEnum):
    """Why the controller holds 0 V (``ControllerState.HOLD_*``; NONE while it drives)."""

    NONE = 0
    ESTOP = 1
    COMMAND_TIMEOUT = 2
    BACKEND_FAULT = 3
    INACTIVE = 4
    INPUT_STALE = 5
    LINK_LOST = 6


#: Holds after which the drives were off: the reference waits for them (trajectory node).
DRIVES_OFF = frozenset({HoldReason.ESTOP, HoldReason.COMMAND_TIMEOUT, HoldReason.BACKEND_FAULT,
                        HoldReason.INACTIVE, HoldReason.LINK_LOST})


@dataclass(frozen=True)
class Measurement:
    """What the controller knows of the robot at time ``t``.

    Attributes
    ----------
    t : float
        Time [s].
    z : numpy.ndarray, shape (3,), or 3 floats
        Polar pose ``[r, phi, theta]`` [m, rad, rad]; phi and theta unwrapped.
    omega : numpy.ndarray, shape (3,), or 3 floats
        Wheel speeds [rad/s] of wheels 1, 2, 3.
    """

    t: float
    z: np.ndarray
    omega: np.ndarray


@dataclass(frozen=True)
class ReferenceSample:
    """The desired polar pose and its first two time derivatives at ``t``.

    Attributes
    ----------
    t : float
        Time [s] on the reference's own time base.
    z_d, z_d_dot, z_d_ddot : numpy.ndarray, shape (3,), or 3 floats
        ``[r, phi, theta]`` [m, rad, rad] and their rates [/s, /s²]. The
        controller node carries its reference as floats; a law's ``_compute``
        always gets arrays (`control.base.ControllerBase`).
    kind : ReferenceKind
        Tracking, path following or regulation.
    path_parameter : float
        phi_d [rad] of the path-following parameter, NaN otherwise.
    feasible : bool
        False where the reference asks for more than the wheels can do.
    """

    t: float
    z_d: np.ndarray
    z_d_dot: np.ndarray
    z_d_ddot: np.ndarray
    kind: ReferenceKind = ReferenceKind.TRACKING
    path_parameter: float = math.nan
    feasible: bool = True


@dataclass(frozen=True)
class ControlOutput:
    """The result of one controller step.

    Attributes
    ----------
    voltage : numpy.ndarray, shape (3,)
        Wheel voltages to apply [V] (after every limit).
    omega_star : numpy.ndarray, shape (3,)
        Kinematic wheel-speed command [rad/s].
    eta : numpy.ndarray, shape (3,)
        Backstepping error ``T^-1 (omega - omega*)`` [m/s, rad/s, rad/s]
        (zeros for laws without it).
    pose_error : numpy.ndarray, shape (3,)
        ``Z_e = z - z_d`` [m, rad, rad].
    estimates : dict of str to float
        Named estimated parameters (``alpha_hat``, ``beta_hat``, ...).
    flags : LimitFlags
        Limits and guards that acted.
    speed_scale : float
        In [0, 1]: how fast a path-following reference may advance.
    """

    voltage: np.ndarray
    omega_star: np.ndarray
    eta: np.ndarray
    pose_error: np.ndarray
    estimates: dict = field(default_factory=dict)
    flags: LimitFlags = LimitFlags.NONE
    speed_scale: float = 1.0


def zero_output(pose_error=None, flags=LimitFlags.NONE):
    """Return a `ControlOutput` commanding 0 V (used whenever in doubt)."""
    z3 = np.zeros(3)
    pe = z3 if pose_error is None else np.asarray(pose_error, dtype=float)
    return ControlOutput(z3.copy(), z3.copy(), z3.copy(), pe, {}, flags, 0.0)


class ControllerKind(enum.Enum):
    """Which control law."""

    KINEMATIC = "kinematic"
    ROBUST = "robust"
    ADAPTIVE = "adaptive"
    CARTESIAN_PI = "cartesian_pi"
    PLATFORM = "platform"  # the rigid-body model-based law (core.platform.law)
