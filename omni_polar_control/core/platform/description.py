"""Physical parameters of the platform: body, wheels, gearmotors, contact.

`PlatformParams` describes the robot; it is not a plant. The plants
(`omni_polar_control.plants`) simulate it, the platform controller
(`omni_polar_control.core.platform.model`) takes its nominal platform from it,
and the robot description (``robot.*``, `omni_polar_control.core.params.robot_description`)
fills it in.

The numbers below are assumed (marked so in ``config/platform.yaml``) until a
robot is identified: a 12 kg body, a disc of radius 0.28 m (``I_z = m r² / 2
≈ 0.47 kg·m²``), gear 20, wheel + reflected rotor inertia 0.04 kg·m², and
drives that, with the wheel lifted, respond like the paper's Eq. 11 with
``alpha = beta = 0.4``.

From a lifted wheel to motor constants (wheel side, armature inductance
neglected): ``J w' = N k_t (U - N k_e w) / R_a - b w - tau_c``, so
``alpha = N k_t / (R_a J)`` and ``beta = (N² k_t k_e / R_a + b) / J``.
Taking ``k_t = k_e = k`` (SI) and the viscous part ``b = s beta J``
(``s = 0.3``), the back-EMF part ``(1 - s) beta J = N k (alpha J)`` gives
``N k = (1 - s) beta / alpha`` and ``R_a = N k / (alpha J)``.
`PlatformParams.from_free_wheel` does that; `free_wheel_alpha_beta` inverts it.

The per-wheel factors, the backlash, the DAC offset and the roller shape
(`VARIANT_FIELDS`) are not in the robot description: they describe how one
robot differs from it (the plant family, `omni_polar_control.plants.family`).
Their defaults are the description's robot, bit for bit (factors of exactly 1,
offsets of exactly 0).
"""

import enum
import math
from dataclasses import dataclass, field, fields, replace

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import Geometry

GRAVITY = 9.81  # [m/s²]
ONES = (1.0, 1.0, 1.0)
ZEROS = (0.0, 0.0, 0.0)
#: Per-wheel factors on the nominal drive constants (each a tuple of 3 factors > 0).
FACTOR_FIELDS = ("inertia_factors", "gain_factors", "emf_factors", "viscous_factors",
                 "coulomb_factors")
#: The fields the robot description does not carry (a family member's departures).
VARIANT_FIELDS = (*FACTOR_FIELDS, "backlash", "dac_offset", "roller_shape")
MAX_BACKLASH = 0.05  # [rad] at the wheel (about 3°): beyond it a gearhead is broken


class RollerShape(enum.Enum):
    """The passive rollers' shape (the multibody model's bumps)."""

    LENS = "lens"      # the rim's own arc, the rows covering the rim: rolls smoothly
    GAPPED = "gapped"  # the same arc, shorter than the pitch: the wheel bumps at each gap


@dataclass(frozen=True)
class PlatformParams:
    """The robot as one rigid body on three gearmotor-driven omni wheels.

    Attributes
    ----------
    geometry : Geometry
        Centre-to-wheel distance L [m] and wheel radius R [m].
    body_mass : float
        Mass of everything but the wheels' spin [kg], > 0. Default 12.
    yaw_inertia : float
        Body inertia about the vertical axis through the centre of mass [kg·m²], > 0.
    com_offset : tuple of 2 float
        Centre of mass in ``base_link`` [m] (loads the wheels unevenly).
    gear_ratio : float
        Motor turns per wheel turn N, > 0.
    wheel_inertia : float
        Wheel plus reflected rotor inertia J about the wheel axle [kg·m²], > 0.
    torque_constant, emf_constant : float
        Motor k_t [N·m/A] and k_e [V·s/rad] (motor side), > 0.
    armature_resistance : float
        R_a [Ω], > 0.
    armature_inductance : float
        L_a [H], >= 0; 0 = current follows the voltage at once.
    viscous_friction : float
        b [N·m·s/rad] at the wheel axle, >= 0.
    coulomb_friction : float
        tau_c [N·m] at the wheel axle, >= 0 (acts against the motion; stiction below it).
    wheel_spread : tuple of 3 float
        Per-wheel factor on the torque constant and the friction (1 = nominal), > 0.
    friction_coefficient : float
        mu between wheel and floor, > 0; ``inf`` = never slips.
    roller_length : float
        Length of one passive roller [m] (the multibody model's bumps);
        default 17 mm: 20 of them cover the rim (pitch ``2 pi R / 20`` = 16 mm).
    rollers_per_wheel : int
    supply_voltage : float
        The drives' limit [V] (stall torque is quoted at it).
    inertia_factors, gain_factors, emf_factors, viscous_factors, coulomb_factors : tuple
        Per-wheel factors (3 each, > 0; 1 = nominal) on ``wheel_inertia``,
        ``torque_constant``, ``emf_constant``, ``viscous_friction`` and
        ``coulomb_friction``, on top of ``wheel_spread``.
    backlash : tuple of 3 float
        Each gearhead's play at the wheel [rad], in [0, `MAX_BACKLASH`]; the
        encoder is on the motor (`omni_polar_control.plants.drivetrain`).
    dac_offset : tuple of 3 float
        Each drive's voltage error [V]: it applies ``U + dac_offset``.
    roller_shape : RollerShape
        Of the multibody model's rollers (``LENS`` default; a string is taken too).
    """

    geometry: Geometry = field(default_factory=Geometry)
    body_mass: float = 12.0
    yaw_inertia: float = 0.47
    com_offset: tuple = (0.0, 0.0)
    gear_ratio: float = 20.0
    wheel_inertia: float = 0.04
    torque_constant: float = 0.035
    emf_constant: float = 0.035
    armature_resistance: float = 43.75
    armature_inductance: float = 0.0
    viscous_friction: float = 0.0048
    coulomb_friction: float = 0.0192
    wheel_spread: tuple = (1.0, 1.0, 1.0)
    friction_coefficient: float = 0.6
    roller_length: float = 0.017
    rollers_per_wheel: int = 20
    supply_voltage: float = 24.0
    inertia_factors: tuple = ONES
    gain_factors: tuple = ONES
    emf_factors: tuple = ONES
    viscous_factors: tuple = ONES
    coulomb_factors: tuple = ONES
    backlash: tuple = ZEROS
    dac_offset: tuple = ZEROS
    roller_shape: RollerShape = RollerShape.LENS

    def __post_init__(self):
        for name in ("body_mass", "yaw_inertia", "gear_ratio", "wheel_inertia",
                     "torque_constant", "emf_constant", "armature_resistance",
                     "roller_length", "supply_voltage"):
            require_range(name, getattr(self, name), 0.0, low_open=True)
        _require_mu(self.friction_coefficient)
        for name in ("armature_inductance", "viscous_friction", "coulomb_friction"):
            require_range(name, getattr(self, name), 0.0)
        if len(self.wheel_spread) != 3 or not all(s > 0 for s in self.wheel_spread):
            raise ParameterError("wheel_spread", self.wheel_spread, "must be 3 factors > 0")
        if len(self.com_offset) != 2:
            raise ParameterError("com_offset", self.com_offset, "must be (x, y) [m]")
        for i, v in enumerate(self.com_offset):
            require_finite(f"com_offset[{i}]", v)
        if int(self.rollers_per_wheel) < 2:
            raise ParameterError("rollers_per_wheel", self.rollers_per_wheel, "must be >= 2")
        self._check_variants()

    def _check_variants(self):
        """Check the `VARIANT_FIELDS`; a roller shape given by name becomes the enum."""
        for name in FACTOR_FIELDS:
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(s) and s > 0 for s in v):
                raise ParameterError(name, v, "must be 3 finite factors > 0")
        if len(self.backlash) != 3 or not all(0.0 <= b <= MAX_BACKLASH for b in self.backlash):
            raise ParameterError("backlash", self.backlash,
                                 f"must be 3 plays in [0, {MAX_BACKLASH}] rad")
        if len(self.dac_offset) != 3 or not all(math.isfinite(v) for v in self.dac_offset):
            raise ParameterError("dac_offset", self.dac_offset, "must be 3 finite voltages [V]")
        if not isinstance(self.roller_shape, RollerShape):
            try:
                object.__setattr__(self, "roller_shape", RollerShape(str(self.roller_shape)))
            except ValueError:
                raise ParameterError("roller_shape", self.roller_shape, "must be one of "
                                     + ", ".join(k.value for k in RollerShape)) from None

    def wheel_factor(self, name, i):
        """Return wheel ``i``'s factor ``name`` (a `FACTOR_FIELDS` entry) times its spread.

        ``coulomb`` and ``viscous`` and ``gain`` carry ``wheel_spread``, as
        before the factors; ``inertia`` and ``emf`` do not.
        """
        f = getattr(self, f"{name}_factors")[i]
        return f * self.wheel_spread[i] if name in ("gain", "viscous", "coulomb") else f

    @classmethod
    def from_fields(cls, **values):
        """Return the platform of the keyword arguments that name its fields (others ignored).

        ``PlatformParams.from_fields(**robot_description.platform_fields(v))``
        is the description's platform (on the default geometry: the
        controller takes its geometry from its own configuration).
        """
        names = {f.name for f in fields(cls)}
        kw = {k: v for k, v in values.items() if k in names}
        for name in ("com_offset", "wheel_spread", "backlash", "dac_offset", *FACTOR_FIELDS):
            if name in kw:
                kw[name] = tuple(float(x) for x in kw[name])
        return cls(**kw)

    @property
    def drive_gain(self):
        """Return ``g = N k_t / R_a`` [N·m/V]: wheel torque per volt at standstill."""
        return self.gear_ratio * self.torque_constant / self.armature_resistance

    @property
    def emf_damping(self):
        """Return ``N² k_t k_e / R_a`` [N·m·s/rad]: the back-EMF's share of the damping."""
        n = self.gear_ratio
        return n * n * self.torque_constant * self.emf_constant / self.armature_resistance

    @classmethod
    def from_free_wheel(cls, alpha=0.4, beta=0.4, wheel_inertia=0.04, gear_ratio=20.0,
                        viscous_share=0.3, coulomb_share=0.05, **kw):
        """Build the motor constants from a lifted wheel's Eq. 11 response.

        Parameters
        ----------
        alpha : float
            Lifted wheel's input gain [rad/(s² V)], > 0.
        beta : float
            Lifted wheel's damping [1/s], > 0.
        wheel_inertia : float
            J [kg·m²].
        gear_ratio : float
            N.
        viscous_share : float
            Part of beta that is viscous friction, in [0, 1).
        coulomb_share : float
            Coulomb torque as a fraction of the stall torque at ``supply_voltage``.
        **kw
            Any other field.
        """
        require_range("alpha", alpha, 0.0, low_open=True)
        require_range("beta", beta, 0.0, low_open=True)
        require_range("viscous_share", viscous_share, 0.0, 1.0, high_open=True)
        n_k = (1.0 - viscous_share) * beta / alpha
        k = n_k / gear_ratio
        r_a = n_k / (alpha * wheel_inertia)
        supply = kw.get("supply_voltage", 24.0)
        stall = n_k * supply / r_a
        return cls(gear_ratio=gear_ratio, wheel_inertia=wheel_inertia, torque_constant=k,
                   emf_constant=k, armature_resistance=r_a,
                   viscous_friction=viscous_share * beta * wheel_inertia,
                   coulomb_friction=coulomb_share * stall, **kw)

    def free_wheel_alpha_beta(self):
        """Return the lifted wheel's Eq. 11 ``(alpha [rad/(s² V)], beta [1/s])``."""
        n, j, r_a = self.gear_ratio, self.wheel_inertia, self.armature_resistance
        alpha = n * self.torque_constant / (r_a * j)
        beta = (n * n * self.torque_constant * self.emf_constant / r_a + self.viscous_friction) / j
        return alpha, beta

    def normal_loads(self):
        """Return the static normal loads of wheels 1..3 [N], shape (3,) tuple.

        Wheel i touches the floor at ``L (cos a_i, sin a_i)``, ``a_i = 2 pi i / 3``
        (the convention of ``kinematics.P``). The loads carry the weight
        ``m g`` and its moment about the centre, ``m g com_offset``; with the
        wheels 120° apart ``sum_i e_i e_i^T = (3/2) I`` gives
        ``N_i = (m g / 3) (1 + 2 e_i . com_offset / L)``.

        Raises
        ------
        ParameterError
            Naming ``com_offset`` if a load is not positive (the centre of mass
            is not inside the wheels' triangle: the robot would tip over).
        """
        weight = self.body_mass * GRAVITY
        big_l = self.geometry.L
        loads = []
        for i in range(3):
            a = 2.0 * math.pi * i / 3.0
            lever = math.cos(a) * self.com_offset[0] + math.sin(a) * self.com_offset[1]
            loads.append(weight / 3.0 * (1.0 + 2.0 * lever / big_l))
        if min(loads) <= 0.0:
            raise ParameterError("com_offset", self.com_offset,
                                 "must lie inside the triangle of the wheels' contacts")
        return tuple(loads)

    def stall_torque(self):
        """Return the wheel-side stall torque [N·m] at ``supply_voltage``."""
        return self.drive_gain * self.supply_voltage

    def with_mass(self, body_mass):
        """Return a copy with another body mass; the yaw inertia scales with it (same shape)."""
        return replace(self, body_mass=body_mass,
                       yaw_inertia=self.yaw_inertia * body_mass / self.body_mass)


def _require_mu(mu):
    """Check the floor's friction coefficient: > 0, ``inf`` allowed (never slips)."""
    try:
        x = float(mu)
    except (TypeError, ValueError):
        raise ParameterError("friction_coefficient", mu, "must be a number") from None
    if not x > 0.0:  # NaN fails this too
        raise ParameterError("friction_coefficient", mu, "must be > 0 (inf = never slips)")
