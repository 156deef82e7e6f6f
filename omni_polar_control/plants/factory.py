"""Build a plant by `PlantKind`: the one seam where the simulator and the sim backend choose.

``EQ11`` is always there (`omni_polar_control.plants.eq11`). The other two
are imported only when asked for (the multibody one needs MuJoCo), with the
constructor ``(params: PlatformParams, initial_pose=(0, 0, 0), seed=0)``; a
platform with backlash or a DAC offset comes wrapped in
`omni_polar_control.plants.drivetrain.DriveTrain`.
"""

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.eq11 import Eq11Config, Eq11Plant
from omni_polar_control.plants.platform import PlatformParams

#: The choices of every ``plant`` option, in `PlantKind` order.
PLANT_CHOICES = tuple(k.value for k in PlantKind)


def parse_plant_kind(value, name="plant"):
    """Return the `PlantKind` for ``value`` (a kind or its name), or raise `ParameterError`."""
    if isinstance(value, PlantKind):
        return value
    try:
        return PlantKind(str(value).strip().lower())
    except ValueError:
        raise ParameterError(name, value, f"must be one of {', '.join(PLANT_CHOICES)}") from None


def make_plant(kind, initial_pose=(0.0, 0.0, 0.0), seed=0, *, eq11=None, platform=None):
    """Return a new plant of ``kind`` at rest at ``initial_pose``.

    Parameters
    ----------
    kind : PlantKind or str
        ``eq11``, ``rigid_body`` or ``mujoco``.
    initial_pose : tuple of 3 float
        ``(x, y, theta)`` [m, m, rad] in ``odom``.
    seed : int
        Seed of the plant's noise.
    eq11 : Eq11Config or None
        The Eq. 11 plant's parameters (None = defaults); ignored by the others.
    platform : PlatformParams or None
        The physical platform of ``rigid_body`` and ``mujoco`` (None = the
        defaults, whose lifted wheel is Eq. 11 with alpha = beta = 0.4); ignored
        by ``eq11``.

    Returns
    -------
    Plant

    Raises
    ------
    ParameterError
        For an unknown kind, or a plant whose module cannot be imported (named
        with the import error, e.g. MuJoCo not installed).
    """
    kind = parse_plant_kind(kind)
    if kind is PlantKind.EQ11:
        return Eq11Plant(eq11 if eq11 is not None else Eq11Config(), initial_pose, seed)
    params = platform if platform is not None else PlatformParams()
    # A plant may import its engine in the constructor (MuJoCo does): both are guarded.
    try:
        if kind is PlantKind.RIGID_BODY:
            from omni_polar_control.plants.rigid_body import RigidBodyPlant

            plant = RigidBodyPlant(params, initial_pose, seed)
        else:
            from omni_polar_control.plants.mujoco_plant import MujocoPlant

            plant = MujocoPlant(params, initial_pose, seed)
    except ImportError as exc:
        raise ParameterError("plant", kind.value,
                             f"is not available: an import failed ({exc})") from None
    if any(params.backlash) or any(params.dac_offset):
        from omni_polar_control.plants.drivetrain import DriveTrain

        return DriveTrain(plant)
    return plant
