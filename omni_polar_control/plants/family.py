"""A family of plants around the robot description: seeded random robots unlike the nominal one.

``PlantFamily(seed).draw(i)`` is member ``i`` of the family ``seed``: a
`Member` (the plant kind, its `PlatformParams`, its timing and the factors
drawn), the same every time. ``PlantFamily().nominal()`` is the description's
own robot, today's plant bit for bit (factors of exactly 1, offsets of 0, the
fixed one-sample delay); ``PlantFamily().member(coulomb=4.0, roller="gapped")``
is the nominal robot with the factors named, for tests that want one cause.
The controller is never told the draw: it keeps the nominal description.

Draw ``i`` is a ``rigid_body`` plant for even ``i`` and a ``mujoco`` one for
odd ``i`` (`Member.kind`). The ranges (`RANGES`), uniform unless said:

- body: mass 8-25 kg; the centre of mass anywhere in the disc of radius
  3 cm about the centre (uniform over the disc); yaw inertia x0.6-1.6 of the
  nominal shape at the drawn mass (``PlatformParams.with_mass``);
- drives, each wheel on its own: wheel and rotor inertia x0.5-2, motor gain
  (torque constant) x0.75-1.25, back-EMF x0.75-1.25, viscous friction
  x0.5-2, Coulomb friction x0.5-4 (the high end is 3-6 V of a drive's
  voltage), gearhead backlash 0-0.5° at the wheel, DAC offset ±0.2 V
  (`omni_polar_control.plants.drivetrain`);
- wheels and floor: roller count 8-24, even (the rows alternate), each even
  count equally likely; roller shape lens or gapped, each with probability
  1/2 (`omni_polar_control.plants.mujoco_model`; the rigid-body plant has no
  rollers); floor friction coefficient 0.3-0.9 (both plants);
- timing: the read→write delay 0-1 period, each answer's latency that delay
  ± a jitter drawn in 0-0.3 period (clipped at 0), and stalls of 5-15 ms
  (a reading that late) at random instants, `STALL_RATE_HZ` on average
  (`Timing.traces`, for ``SimOptions.latency_trace_s`` / ``interval_trace_s``).
"""

import math
from dataclasses import dataclass, field, replace

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.platform.description import RollerShape
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.platform import PlatformParams

#: name -> (low, high) of the uniform draws (``rollers``: even counts; ``roller``: a choice).
RANGES = {
    "mass": (8.0, 25.0), "com_radius": (0.0, 0.03), "yaw_inertia": (0.6, 1.6),
    "inertia": (0.5, 2.0), "gain": (0.75, 1.25), "emf": (0.75, 1.25),
    "viscous": (0.5, 2.0), "coulomb": (0.5, 4.0), "backlash_deg": (0.0, 0.5),
    "dac_offset": (-0.2, 0.2), "rollers": (8, 24), "mu": (0.3, 0.9),
    "delay": (0.0, 1.0), "jitter": (0.0, 0.3),
}
#: The per-wheel factors (3 each): the member's name -> the `PlatformParams` field.
WHEEL_FACTORS = {"inertia": "inertia_factors", "gain": "gain_factors", "emf": "emf_factors",
                 "viscous": "viscous_factors", "coulomb": "coulomb_factors"}
STALL_RATE_HZ = 0.2          # stalls per second of run, on average
STALL_S = (0.005, 0.015)     # [s] how much later than due a stalled reading comes
KINDS = (PlantKind.RIGID_BODY, PlantKind.MUJOCO)
FAMILY_SEED = 2029           # the family benchmark's seed (bench_family.py, docs/results.md)


@dataclass(frozen=True)
class Timing:
    """A member's read→write timing (None on a `Member`: the fixed one-sample delay).

    Attributes
    ----------
    delay : float
        The read→write delay, as a share of the period, in [0, 1].
    jitter : float
        Each answer's latency is ``delay`` ± up to this share of a period, >= 0.
    seed : tuple of int
        Seed of the traces' generator.
    stall_rate_hz : float
        Stalls per second, on average (a Poisson process over the readings).
    """

    delay: float
    jitter: float
    seed: tuple
    stall_rate_hz: float = STALL_RATE_HZ

    def traces(self, rate_hz, duration_s):
        """Return ``(latencies [s], intervals [s])``, tuples of one value per reading.

        For ``SimOptions.latency_trace_s`` and ``interval_trace_s``: reading
        ``k``'s answer comes ``latencies[k]`` after it; the next reading
        ``intervals[k]`` after it: one period, or 5-15 ms more at a stall.
        """
        dt = 1.0 / float(rate_hz)
        n = int(math.ceil(duration_s * rate_hz)) + 2
        rng = np.random.default_rng(self.seed)
        lat = np.clip(self.delay + rng.uniform(-self.jitter, self.jitter, n), 0.0, None) * dt
        stall = rng.random(n) < self.stall_rate_hz * dt
        late = np.where(stall, rng.uniform(*STALL_S, n), 0.0)
        return tuple(float(v) for v in lat), tuple(float(v) for v in dt + late)


@dataclass(frozen=True)
class Member:
    """One plant of the family: what builds it and what was drawn.

    Attributes
    ----------
    kind : PlantKind
        ``RIGID_BODY`` or ``MUJOCO``.
    platform : PlatformParams
        The true robot (the controller is not told it).
    timing : Timing or None
        None = the fixed one-sample delay.
    factors : dict
        The member's factors by `RANGES` name (and ``roller``), nominal where
        not drawn or chosen.
    seed, draw : int or None
        Where it came from (None: chosen or nominal).
    plant_seed : int
        The plant's own seed (the multibody wheels' starting phase).
    """

    kind: PlantKind
    platform: PlatformParams
    timing: Timing | None
    factors: dict = field(compare=False)
    seed: int | None = None
    draw: int | None = None
    plant_seed: int = 0

    def make_plant(self, initial_pose=(0.0, 0.0, 0.0)):
        """Return the member's plant at rest at ``initial_pose`` ``(x, y, theta)``."""
        from omni_polar_control.plants.factory import make_plant

        return make_plant(self.kind, initial_pose, self.plant_seed, platform=self.platform)


class PlantFamily:
    """Seeded random plants around a nominal platform (see the module docstring).

    Parameters
    ----------
    seed : int
        The family: draw ``i`` of seed ``s`` is the same plant every time.
    base : PlatformParams or None
        The nominal platform (None: the robot description's, `PlatformParams`).
    """

    def __init__(self, seed=0, base=None):
        self.seed = int(seed)
        self.base = base if base is not None else PlatformParams()
        if not isinstance(self.base, PlatformParams):
            raise ParameterError("base", base, "must be a PlatformParams")

    def nominal_factors(self):
        """Return the factors of the nominal member (the base platform as it is)."""
        b = self.base
        return {"mass": b.body_mass, "com_offset": tuple(b.com_offset), "yaw_inertia": 1.0,
                **{k: (1.0, 1.0, 1.0) for k in WHEEL_FACTORS},
                "backlash_deg": (0.0, 0.0, 0.0), "dac_offset": (0.0, 0.0, 0.0),
                "rollers": int(b.rollers_per_wheel), "roller": b.roller_shape.value,
                "mu": b.friction_coefficient, "delay": None, "jitter": 0.0}

    def nominal(self, kind=PlantKind.RIGID_BODY):
        """Return the nominal member: the base platform, the one-sample delay, plant seed 0."""
        return self.member(kind)

    def member(self, kind=PlantKind.RIGID_BODY, **chosen):
        """Return the nominal member with the ``chosen`` factors (names of `nominal_factors`).

        A per-wheel factor (`WHEEL_FACTORS`, ``backlash_deg``, ``dac_offset``)
        takes one number for all three wheels or three; ``delay`` a share of
        the period (None: the fixed one-sample delay), ``roller`` ``"lens"`` or
        ``"gapped"``. E.g. ``member(coulomb=4.0, roller="gapped")``.

        Raises
        ------
        ParameterError
            For an unknown factor name, naming it.
        """
        factors = self.nominal_factors()
        for name, value in chosen.items():
            if name not in factors:
                raise ParameterError(name, value, "is not a factor of the family: one of "
                                     + ", ".join(factors))
            if name in WHEEL_FACTORS or name in ("backlash_deg", "dac_offset"):
                value = _three(name, value)
            factors[name] = value
        return self._build(PlantKind(kind), factors, None, None, 0)

    def draw(self, i):
        """Return draw ``i`` (int >= 0) of this family: a `Member`, the same every time."""
        if not (isinstance(i, (int, np.integer)) and i >= 0):
            raise ParameterError("i", i, "must be an int >= 0")
        i = int(i)
        rng = np.random.default_rng([self.seed, i])
        u = rng.uniform
        r = RANGES
        # Area-uniform over the disc: the radius goes as the square root.
        rad, ang = r["com_radius"][1] * math.sqrt(u()), u(0.0, 2.0 * math.pi)
        lo, hi = r["rollers"]
        factors = {
            "mass": u(*r["mass"]), "com_offset": (rad * math.cos(ang), rad * math.sin(ang)),
            "yaw_inertia": u(*r["yaw_inertia"]),
            **{k: tuple(float(x) for x in u(*r[k], size=3)) for k in WHEEL_FACTORS},
            "backlash_deg": tuple(float(x) for x in u(*r["backlash_deg"], size=3)),
            "dac_offset": tuple(float(x) for x in u(*r["dac_offset"], size=3)),
            "rollers": int(rng.integers(lo // 2, hi // 2 + 1)) * 2,
            "roller": ("lens", "gapped")[int(rng.integers(2))],
            "mu": u(*r["mu"]), "delay": u(*r["delay"]), "jitter": u(*r["jitter"]),
        }
        return self._build(KINDS[i % len(KINDS)], factors, self.seed, i, i)

    def _build(self, kind, f, seed, draw, plant_seed):
        """Turn factors into a `Member` (the nominal ones leave the base as it is)."""
        b = self.base
        p = b if f["mass"] == b.body_mass else b.with_mass(f["mass"])
        changes = {k: tuple(float(x) for x in f[k]) for k in WHEEL_FACTORS
                   if tuple(f[k]) != (1.0, 1.0, 1.0)}
        changes = {WHEEL_FACTORS[k]: v for k, v in changes.items()}
        if f["yaw_inertia"] != 1.0:
            changes["yaw_inertia"] = p.yaw_inertia * f["yaw_inertia"]
        if tuple(f["com_offset"]) != tuple(b.com_offset):
            changes["com_offset"] = tuple(float(x) for x in f["com_offset"])
        if any(f["backlash_deg"]):
            changes["backlash"] = tuple(math.radians(x) for x in f["backlash_deg"])
        if any(f["dac_offset"]):
            changes["dac_offset"] = tuple(float(x) for x in f["dac_offset"])
        if int(f["rollers"]) != b.rollers_per_wheel:
            changes["rollers_per_wheel"] = int(f["rollers"])
        if RollerShape(f["roller"]) is not b.roller_shape:
            changes["roller_shape"] = RollerShape(f["roller"])
        if f["mu"] != b.friction_coefficient:
            changes["friction_coefficient"] = float(f["mu"])
        if changes:
            p = replace(p, **changes)
        timing = None
        if f["delay"] is not None:
            timing = Timing(float(f["delay"]), float(f["jitter"]),
                            (self.seed, -1 if draw is None else draw, 1))
        return Member(kind, p, timing, dict(f), seed, draw, plant_seed)


def _three(name, value):
    """Return one number or three as a tuple of 3 floats, or raise `ParameterError`."""
    if np.ndim(value) == 0:
        return (float(value),) * 3
    out = tuple(float(x) for x in value)
    if len(out) != 3:
        raise ParameterError(name, value, "must be one number or three (one per wheel)")
    return out
