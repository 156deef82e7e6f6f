"""The robot description: one parameter table that every node declares.

Every node declares all of `ROBOT` (a few unused read-only rows are
cheaper than two nodes that disagree) and reads what it needs through
`geometry`, `counts_per_wheel_rev` and `platform_fields`; a value measured on
the robot goes into ``config/platform.yaml``'s ``/**:`` section, so every node
of the graph receives the same one.

The geometry defaults are `Geometry`'s (the paper's robot), the physical
platform rows' (mass, inertias, motor constants, friction, floor contact)
are `omni_polar_control.core.platform.description.PlatformParams`'s, read
from there: assumed until the robot is identified, with motor constants
that make a lifted wheel respond like Eq. 11 with the nominal ``alpha`` and
``beta`` below. All rows are read-only: the robot does not
change while the nodes run.
"""

import math

from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.params.param_table import Param
from omni_polar_control.core.platform.description import PlatformParams

__all__ = ["DEFAULTS", "PLATFORM_FIELDS", "ROBOT", "count_resolution", "counts_per_wheel_rev",
           "geometry", "platform_fields"]


# The defaults are written once: the geometry's in `Geometry`, the platform's in
# `PlatformParams` (no config file restates them).
_G = Geometry()
_P = PlatformParams()


def _row(name, default, description, unit, low=None, high=None, **kw):
    return Param(f"robot.{name}", default, description, unit, low, high, read_only=True, **kw)


ROBOT = (
    # Geometry (the paper's robot).
    _row("wheel_distance_l", _G.L, "centre-to-wheel distance L", "m", 0.01, 5.0),
    _row("wheel_radius_r", _G.R, "wheel radius R", "m", 0.001, 1.0),
    # Encoders: counts per wheel turn = pulses_per_rev x quadrature x gear_ratio.
    _row("encoder.pulses_per_rev", 300, "encoder lines per motor turn", "-", 1, 1000000),
    _row("encoder.quadrature", 4, "counts per line (4 = 4X decoding)", "-", 1, 4),
    _row("gear_ratio", _P.gear_ratio,
         "motor turns per wheel turn N (gearhead; the encoders sit on "
         "the motor shafts)", "-", 0.001, 10000.0),
    # Drives, Eq. 11: omega' = -beta omega + alpha U - f.
    _row("drive.alpha_nominal", 0.4, "nominal input gain alpha (Eq. 11)", "rad/(s^2 V)",
         1e-3, 100.0),
    _row("drive.beta_nominal", 0.4, "nominal damping beta (Eq. 11)", "1/s", 0.0, 100.0),
    # Physical platform (assumed until identified).
    _row("body_mass_kg", _P.body_mass,
         "mass of the body (all but the wheels' spin)", "kg", 0.01, 1000.0),
    _row("yaw_inertia_kg_m2", _P.yaw_inertia, "body inertia about the vertical axis", "kg m^2",
         1e-4, 1000.0),
    _row("com_offset_m", list(_P.com_offset), "centre of mass (x, y) in base_link", "m", -1.0, 1.0,
         length=2),
    _row("wheel_inertia_kg_m2", _P.wheel_inertia,
         "wheel plus reflected rotor inertia J about the axle",
         "kg m^2", 1e-6, 100.0),
    _row("motor.torque_constant_nm_per_a", _P.torque_constant,
         "motor torque constant k_t (motor side)",
         "N m/A", 1e-6, 100.0),
    _row("motor.emf_constant_v_s_per_rad", _P.emf_constant,
         "motor back-EMF constant k_e (motor side)",
         "V s/rad", 1e-6, 100.0),
    _row("motor.armature_resistance_ohm", _P.armature_resistance, "armature resistance R_a", "Ohm",
         1e-4, 1e5),
    _row("motor.armature_inductance_h", _P.armature_inductance,
         "armature inductance L_a; 0 = neglected", "H",
         0.0, 10.0),
    _row("motor.supply_voltage_v", _P.supply_voltage,
         "drive supply (stall torque is quoted at it)", "V",
         0.1, 1000.0),
    _row("friction.viscous_nm_s_per_rad", _P.viscous_friction,
         "viscous friction b at the wheel axle",
         "N m s/rad", 0.0, 100.0),
    _row("friction.coulomb_nm", _P.coulomb_friction,
         "Coulomb friction tau_c at the wheel axle", "N m",
         0.0, 100.0),
    _row("friction.floor_mu", _P.friction_coefficient,
         "wheel-floor friction coefficient mu", "-", 1e-3, 100.0),
    _row("wheel.roller_length_m", _P.roller_length,
         "length of one passive roller (covers the rim: "
         "pitch 2 pi R / 20 = 16 mm)", "m", 1e-4, 1.0),
    _row("wheel.rollers", _P.rollers_per_wheel, "passive rollers per wheel", "-", 2, 1000),
)
DEFAULTS = {p.name: p.default for p in ROBOT}

# `PlatformParams` field -> robot description row (geometry: see `geometry`).
PLATFORM_FIELDS = {
    "body_mass": "robot.body_mass_kg",
    "yaw_inertia": "robot.yaw_inertia_kg_m2",
    "com_offset": "robot.com_offset_m",
    "gear_ratio": "robot.gear_ratio",
    "wheel_inertia": "robot.wheel_inertia_kg_m2",
    "torque_constant": "robot.motor.torque_constant_nm_per_a",
    "emf_constant": "robot.motor.emf_constant_v_s_per_rad",
    "armature_resistance": "robot.motor.armature_resistance_ohm",
    "armature_inductance": "robot.motor.armature_inductance_h",
    "supply_voltage": "robot.motor.supply_voltage_v",
    "viscous_friction": "robot.friction.viscous_nm_s_per_rad",
    "coulomb_friction": "robot.friction.coulomb_nm",
    "friction_coefficient": "robot.friction.floor_mu",
    "roller_length": "robot.wheel.roller_length_m",
    "rollers_per_wheel": "robot.wheel.rollers",
}


def _get(values, name):
    return values.get(name, DEFAULTS[name])


def geometry(values):
    """Return the `Geometry` (L, R [m]) of the description ``values`` ({name: value})."""
    return Geometry(L=float(_get(values, "robot.wheel_distance_l")),
                    R=float(_get(values, "robot.wheel_radius_r")))


def counts_per_wheel_rev(values):
    """Return encoder counts per wheel turn [1/rev]: lines x quadrature x gear ratio."""
    return (int(_get(values, "robot.encoder.pulses_per_rev"))
            * int(_get(values, "robot.encoder.quadrature"))
            * float(_get(values, "robot.gear_ratio")))


def count_resolution(values):
    """Return the wheel angle of one encoder count [rad]."""
    return 2.0 * math.pi / counts_per_wheel_rev(values)


def platform_fields(values):
    """Return the `PlatformParams` keyword arguments (all but geometry) of ``values``.

    ``PlatformParams(geometry=geometry(v), **platform_fields(v))`` is the
    platform the description states
    (`omni_polar_control.core.platform.description.PlatformParams`).
    """
    out = {field: _get(values, name) for field, name in PLATFORM_FIELDS.items()}
    out["com_offset"] = tuple(float(x) for x in out["com_offset"])
    out["rollers_per_wheel"] = int(out["rollers_per_wheel"])
    return {k: v if k in ("com_offset", "rollers_per_wheel") else float(v)
            for k, v in out.items()}
