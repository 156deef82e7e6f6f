"""The robot description: one parameter table that every node declares.

``config/platform.yaml`` states these values once, in a ``/**:`` section,
so every node of the graph receives the same geometry, encoder resolution
and drive parameters; each node declares all of `ROBOT` (a few unused
read-only rows are cheaper than two nodes that disagree) and reads what it
needs through `geometry`, `counts_per_wheel_rev` and `platform_fields`.

The physical platform rows (mass, inertias, motor constants, friction,
floor contact) are assumed until the robot is identified; their defaults
equal those of `omni_polar_control.core.platform.description.PlatformParams`, whose
motor constants make a lifted wheel respond like Eq. 11 with the nominal
``alpha`` and ``beta`` below. All rows are read-only: the robot does not
change while the nodes run.
"""

import math

from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.params.param_table import Param

__all__ = ["DEFAULTS", "PLATFORM_FIELDS", "ROBOT", "count_resolution", "counts_per_wheel_rev",
           "geometry", "platform_fields"]


def _row(name, default, description, unit, low=None, high=None, **kw):
    return Param(f"robot.{name}", default, description, unit, low, high, read_only=True, **kw)


ROBOT = (
    # Geometry (the paper's robot).
    _row("wheel_distance_l", 0.23, "centre-to-wheel distance L", "m", 0.01, 5.0),
    _row("wheel_radius_r", 0.0508, "wheel radius R", "m", 0.001, 1.0),
    # Encoders: counts per wheel turn = pulses_per_rev x quadrature x gear_ratio.
    _row("encoder.pulses_per_rev", 300, "encoder lines per motor turn", "-", 1, 1000000),
    _row("encoder.quadrature", 4, "counts per line (4 = 4X decoding)", "-", 1, 4),
    _row("gear_ratio", 20.0, "motor turns per wheel turn N (gearhead; the encoders sit on "
         "the motor shafts)", "-", 0.001, 10000.0),
    # Drives, Eq. 11: omega' = -beta omega + alpha U - f.
    _row("drive.alpha_nominal", 0.4, "nominal input gain alpha (Eq. 11)", "rad/(s^2 V)",
         1e-3, 100.0),
    _row("drive.beta_nominal", 0.4, "nominal damping beta (Eq. 11)", "1/s", 0.0, 100.0),
    # Physical platform (assumed until identified).
    _row("body_mass_kg", 12.0, "mass of the body (all but the wheels' spin)", "kg", 0.01, 1000.0),
    _row("yaw_inertia_kg_m2", 0.47, "body inertia about the vertical axis", "kg m^2",
         1e-4, 1000.0),
    _row("com_offset_m", [0.0, 0.0], "centre of mass (x, y) in base_link", "m", -1.0, 1.0,
         length=2),
    _row("wheel_inertia_kg_m2", 0.04, "wheel plus reflected rotor inertia J about the axle",
         "kg m^2", 1e-6, 100.0),
    _row("motor.torque_constant_nm_per_a", 0.035, "motor torque constant k_t (motor side)",
         "N m/A", 1e-6, 100.0),
    _row("motor.emf_constant_v_s_per_rad", 0.035, "motor back-EMF constant k_e (motor side)",
         "V s/rad", 1e-6, 100.0),
    _row("motor.armature_resistance_ohm", 43.75, "armature resistance R_a", "Ohm",
         1e-4, 1e5),
    _row("motor.armature_inductance_h", 0.0, "armature inductance L_a; 0 = neglected", "H",
         0.0, 10.0),
    _row("motor.supply_voltage_v", 24.0, "drive supply (stall torque is quoted at it)", "V",
         0.1, 1000.0),
    _row("friction.viscous_nm_s_per_rad", 0.0048, "viscous friction b at the wheel axle",
         "N m s/rad", 0.0, 100.0),
    _row("friction.coulomb_nm", 0.0192, "Coulomb friction tau_c at the wheel axle", "N m",
         0.0, 100.0),
    _row("friction.floor_mu", 0.6, "wheel-floor friction coefficient mu", "-", 1e-3, 100.0),
    _row("wheel.roller_length_m", 0.017, "length of one passive roller (covers the rim: "
         "pitch 2 pi R / 20 = 16 mm)", "m", 1e-4, 1.0),
    _row("wheel.rollers", 20, "passive rollers per wheel", "-", 2, 1000),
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
