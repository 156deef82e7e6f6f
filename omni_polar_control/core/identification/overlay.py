"""What `identify` may write: the rows of its two overlays, each checked as the nodes check it.

Two files, each consistent with what it names:

- the description overlay (``params.yaml``): ``robot.*`` rows under ``/**``,
  each checked against `robot_description.ROBOT` (the table every node
  declares), then as a set by building the platform the controller node
  builds from them (`PlatformParams.from_fields`) and the default law's
  configuration on it (`PlatformLawConfig`: its estimates' projection boxes,
  ``platform.*_bounds`` at their defaults, must contain the nominal body and
  friction, else ``controller: platform`` refuses to start);
- the simulator overlay (``params.sim.yaml``): ``hardware_node``'s
  ``sim.plant: eq11`` with that plant's rows (``sim.alpha``, ``sim.beta``,
  ``sim.f``, ``sim.coulomb_friction``). The hardware node's table lives above
  the core, so its checks come from the caller (`check_overlay`'s arguments).

A value that fails (not finite, out of its row's range, refused by the
set's check) is left out: `Overlay.left_out` names it with the reason. The
description has one value per row, so the drive rows are the wheels' means;
a wheel whose own value its row would refuse is listed in
`Overlay.flagged` (the mean may still pass). What the platform law (the
default) reads: its body, wheel inertia, motor constants and viscous
friction (`PLATFORM_LAW_ROWS`); it never reads ``robot.drive.*``.
"""

from dataclasses import dataclass, field

import numpy as np

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.identification.models import FrictionModel
from omni_polar_control.core.params.robot_description import (
    PLATFORM_FIELDS,
    ROBOT,
    platform_fields,
)
from omni_polar_control.core.platform.config import ESTIMATE_NAMES, PlatformLawConfig
from omni_polar_control.core.platform.description import PlatformParams

DESCRIPTION = {p.name: p for p in ROBOT}
# The robot.* rows the platform law reads (`core.platform.model.InputMap`, its damping).
PLATFORM_LAW_ROWS = ("robot.body_mass_kg", "robot.yaw_inertia_kg_m2", "robot.com_offset_m",
                     "robot.wheel_inertia_kg_m2", "robot.gear_ratio",
                     "robot.motor.torque_constant_nm_per_a",
                     "robot.motor.emf_constant_v_s_per_rad",
                     "robot.motor.armature_resistance_ohm",
                     "robot.friction.viscous_nm_s_per_rad")
# The platform law's estimate -> the description row its nominal value comes from.
_ESTIMATE_ROW = dict(zip(ESTIMATE_NAMES, ("robot.body_mass_kg", "robot.yaw_inertia_kg_m2",
                                          "robot.friction.viscous_nm_s_per_rad",
                                          "robot.friction.coulomb_nm")))
_ROW_OF = {"gear_ratio": "robot.gear_ratio",
           "torque_constant": "robot.motor.torque_constant_nm_per_a",
           "emf_constant": "robot.motor.emf_constant_v_s_per_rad",
           "armature_resistance": "robot.motor.armature_resistance_ohm",
           "wheel_inertia": "robot.wheel_inertia_kg_m2"}


def g6(x):
    """Return ``x`` as the YAML writes it (6 significant digits, always a '.')."""
    s = f"{float(x):.6g}"
    mant, e, exp = s.partition("e")
    if "." not in mant and mant.lstrip("-").isdigit():
        mant += ".0"
    return mant + e + exp


def written(x):
    """Return the float YAML reads back from ``g6(x)`` (what the node is given)."""
    return float(g6(x))


@dataclass
class Row:
    """One row of an overlay.

    Attributes
    ----------
    name : str
    value : bool, str, float or list of float
        As written (floats rounded to the YAML's digits).
    note : str
        The comment written beside it.
    per_wheel : tuple of float or None
        The wheels' values whose mean ``value`` is.
    """

    name: str
    value: object
    note: str = ""
    per_wheel: tuple | None = None


@dataclass
class Overlay:
    """One file's rows after the check.

    Attributes
    ----------
    section : str
        ``/**`` or ``hardware_node``.
    rows : list of Row
        What is written.
    left_out : list of (Row, str)
        Refused rows and why.
    flagged : list of str
        Per-wheel values the row would refuse, their mean written in ``rows``.
    """

    section: str
    rows: list
    left_out: list = field(default_factory=list)
    flagged: list = field(default_factory=list)

    def values(self):
        """Return ``{name: value}`` of the rows written."""
        return {r.name: r.value for r in self.rows}


def _mean_row(name, per_wheel, note):
    per = tuple(float(v) for v in per_wheel)
    return Row(name, written(np.mean(per)), note, tuple(written(v) for v in per))


def description_rows(result):
    """Return the ``robot.*`` `Row` list of ``result`` (before the check)."""
    rows = [_mean_row("robot.drive.alpha_nominal", result.alpha,
                      "mean of the wheels [rad/(s^2 V)]"),
            _mean_row("robot.drive.beta_nominal", result.beta, "mean of the wheels [1/s]")]
    b = result.body
    if b is None:
        return rows
    rows += [Row("robot.body_mass_kg", written(b.body_mass.value), "[kg]"),
             Row("robot.yaw_inertia_kg_m2", written(b.yaw_inertia.value), "[kg m^2]")]
    for name, mean, per in (("robot.friction.viscous_nm_s_per_rad", b.viscous_friction,
                             b.viscous_per_wheel),
                            ("robot.friction.coulomb_nm", b.coulomb_friction,
                             b.coulomb_per_wheel)):
        row = _mean_row(name, [e.value for e in per], "mean of the wheels") if per \
            else Row(name, written(mean.value))
        rows.append(row)
    spread = [s.value for s in b.spread]
    for key, value in b.assumed.items():
        row = Row(_ROW_OF[key], written(value), "assumed: stated, not identified")
        if key == "torque_constant":
            # The stated k_t is the wheels' mean; the fit's spread says each wheel's.
            row.per_wheel = tuple(written(value * s) for s in spread)
            row.note = "assumed (stated): the wheels' mean; per wheel k_t x spread"
        rows.append(row)
    return rows


def sim_friction(result):
    """Return ``(f per wheel [rad/s²], coulomb: bool)`` for the ``sim`` plant.

    Coulomb or constant as most wheels' Eq. 11 fits chose; with the drive
    parameters from the lumped model, its values: ``B_ii nu_i`` (the Coulomb
    voltage seen through the wheel's own input) or ``-c0_i``.
    """
    coulomb = sum(w.friction in (FrictionModel.COULOMB, FrictionModel.BOTH)
                  for w in result.wheels) >= 2
    if result.coupled:
        lf = result.lumped
        f = np.diag(lf.b) * lf.nu if coulomb else -lf.c0
        return [float(v) for v in f], coulomb
    f = []
    for w in result.wheels:
        part = w.fc if coulomb else w.f0
        f.append(float(part.value) if part is not None else 0.0)
    return f, coulomb


def sim_rows(result):
    """Return ``hardware_node``'s `Row` list: the Eq. 11 plant and its rows."""
    f, coulomb = sim_friction(result)
    return [Row("sim.plant", "eq11", "the plant these rows are for"),
            _mean_row("sim.alpha", result.alpha, "mean of the wheels [rad/(s^2 V)]"),
            _mean_row("sim.beta", result.beta, "mean of the wheels [1/s]"),
            Row("sim.f", [written(v) for v in f], "per wheel [rad/s^2]"),
            Row("sim.coulomb_friction", bool(coulomb))]


def check_robot_row(name, value):
    """Return why `ROBOT`'s row ``name`` refuses ``value`` (None: accepted)."""
    return DESCRIPTION[name].check(value)


def check_robot_set(values):
    """Return ``(row, reason)`` if the controller refuses ``values``, else None.

    Two builds, as ``controller_node`` makes them: the platform
    (`PlatformParams.from_fields`), then the platform law's configuration on
    it with the default ``platform.*`` rows (`PlatformLawConfig.validate`:
    each estimate's projection box must contain its nominal value, the row's).
    """
    try:
        model = PlatformParams.from_fields(**platform_fields(values))
    except ParameterError as e:
        return PLATFORM_FIELDS.get(e.name, e.name), f"{e.reason} (the platform the nodes build)"
    try:
        PlatformLawConfig(model=model).validate()
    except ParameterError as e:
        estimate = e.name.removeprefix("platform.").removesuffix(" bounds")
        row = _ESTIMATE_ROW.get(estimate, e.name)
        return row, (f"outside the default law's projection box platform.{estimate}: "
                     f"{e.reason} (controller: platform would refuse to start)")
    return None


def check_overlay(section, rows, row_check, set_check=None, fixed=("sim.plant",)):
    """Return the `Overlay` of ``rows``, each kept only if the checks accept it.

    Parameters
    ----------
    section : str
    rows : list of Row
    row_check : callable
        ``(name, value) -> reason or None``: the node table's row.
    set_check : callable or None
        ``({name: value}) -> (name, reason) or None``: the node's build of the
        rows kept; the row it names is left out and the rest checked again (a
        reason naming none of them leaves out every row but ``fixed``).
    fixed : tuple of str
        Rows that name what the others are for (kept whatever the others do).
    """
    out = Overlay(section, [])
    for row in rows:
        reason = row_check(row.name, row.value)
        if reason:
            out.left_out.append((row, reason))
            continue
        out.rows.append(row)
        for i, v in enumerate(row.per_wheel or ()):
            why = row_check(row.name, v)
            if why:
                out.flagged.append(f"wheel {i + 1}'s {row.name} alone would be refused: {why}")
    while set_check is not None and any(r.name not in fixed for r in out.rows):
        hit = set_check(out.values())
        if hit is None:
            break
        name, reason = hit
        named = [r for r in out.rows if r.name == name and r.name not in fixed]
        drop = named or [r for r in out.rows if r.name not in fixed]
        out.left_out += [(r, f"{name}: {reason}") for r in drop]
        out.rows = [r for r in out.rows if all(r is not d for d in drop)]
    return out


def description_overlay(result):
    """Return the checked description `Overlay` (``/**``) of ``result``."""
    return check_overlay("/**", description_rows(result), check_robot_row, check_robot_set)
