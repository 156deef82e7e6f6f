"""controller_node's parameter schema and the one mapping to its configuration, free of ROS.

The rows are the only source of the node's defaults and ranges: the fixed
rows (`FIXED`), the law's gains (`gain_table`, defaults from the preset), the
platform law's ``platform.*`` rows and the excitation's ``excite.*``. Each
gain row names the laws that read it (``Param.when`` on the ``controller``
row); the node declares only those of its law (`table_for`) and refuses a
value given for any other (`refuse_unread`), naming the law. `build` turns
``{name: value}`` into the `ControllerNodeConfig` the node runs, so the
mapping and the rule "every declared row has an effect" are tested without
ROS.

"Unlimited" is ``inf`` (`UNLIMITED`) in the rows and in `ControllerConfig`
alike. The platform law's prediction delay is the sync mode's
(`platform_params.delay_periods_for`), not a parameter.
"""

import dataclasses
from dataclasses import dataclass

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.identification import excitation
from omni_polar_control.core.params import platform_params, robot_description
from omni_polar_control.core.params.param_table import (
    UNLIMITED,
    Param,
    fields_from,
    refuse_unread,
    select,
)
from omni_polar_control.core.platform.model import PlatformModel
from omni_polar_control.core.sampling import SYNC_CHOICES, SyncMode
from omni_polar_control.nodes import realtime

__all__ = ["EXCITE", "FIXED", "UNLIMITED", "ControllerNodeConfig", "build", "refuse",
           "table_for"]

EXCITE = excitation.ExcitationController.kind_name
PAPER = (ControllerKind.KINEMATIC, ControllerKind.ROBUST, ControllerKind.ADAPTIVE)
LAWS = tuple(k.value for k in ControllerKind) + (EXCITE,)


def _read_by(*kinds):
    """``Param.when`` of a row the laws ``kinds`` read (ControllerKind or `EXCITE`)."""
    return (("controller", tuple(getattr(k, "value", k) for k in kinds)),)


#: ``pose_source`` -> the topic of the pose the law steps on (the odometry node's).
POSE_TOPICS = {"odom": "polar_pose", "fused": "fused/polar_pose"}
POSE_SOURCES = tuple(POSE_TOPICS)

FIXED = (
    Param("controller", ControllerKind.PLATFORM.value,
          "control law; excite: the identification signal on a weak hold (excite.*, "
          "core.identification.excitation)", "-", read_only=True, choices=LAWS),
    Param("preset", Preset.PRACTICAL.value, "paper (as printed) or practical (limits, guards)",
          "-", read_only=True, choices=tuple(p.value for p in Preset),
          when=_read_by(*ControllerKind)),
    Param("rate_hz", 100.0, "control rate; sample_triggered: the rate the hardware's stamps "
          "must show (a check)", "Hz", 1.0, 1000.0, True),
    Param("sync", SyncMode.SAMPLE_TRIGGERED.value, "sample_triggered: step on each hardware "
          "sample; free_running: on a timer at rate_hz", "-", read_only=True,
          choices=SYNC_CHOICES),
    Param("input_timeout_s", 0.1, "inputs that arrived longer ago than this give 0 V", "s",
          0.001, 10.0),
    Param("stamp_tolerance_s", 0.75, "inputs stamped further than this from their arrival "
          "give 0 V; wider than clock offsets between hosts (0.5 s)", "s", 0.001, 60.0),
    Param("deaf_stop_s", 2.5, "after this process was stopped (no watchdog tick for "
          "input_timeout_s), an input that flowed before and stays silent 0.4 s while its "
          "publisher is matched: the process stops itself this long (0 V meanwhile) and "
          "hears again (core.control.deafness; 0: never)", "s", 0.0, 10.0),
    Param("stamp_offset_s", 0.0, "for tests only: shifts this node's outgoing header stamps "
          "(commands, state), as a clock that far ahead would", "s", -10.0, 10.0),
    Param("frame_id", "odom", "frame the pose and reference must be in", "-", read_only=True),
    Param("base_frame", "base_link", "frame of the wheel voltage commands", "-", read_only=True),
    Param("pose_source", "odom", "pose the law steps on: odom (the wheel odometry's "
          "polar_pose) or fused (motion capture fused by the odometry node, "
          "fused/polar_pose: none until aligned, so 0 V until then)", "-", read_only=True,
          choices=POSE_SOURCES),
) + robot_description.ROBOT + realtime.REALTIME

#: Gain row -> the `ControllerConfig` field it sets (same name otherwise).
FIELD_OF = {"voltage_limit": "voltage_limit_v"}
_EXCITE_ROWS = tuple(dataclasses.replace(p, when=_read_by(EXCITE)) for p in excitation.PARAMS)
_PLATFORM_ROWS = tuple(dataclasses.replace(p, when=_read_by(ControllerKind.PLATFORM))
                       for p in platform_params.PARAMS)


def gain_table(cfg):
    """Return the law rows, defaults from the preset ``cfg`` (a `ControllerConfig`)."""
    paper, rob = PAPER, (ControllerKind.ROBUST, ControllerKind.ADAPTIVE)
    polar = PAPER + (ControllerKind.PLATFORM,)
    every = tuple(ControllerKind)
    return (
        Param("kp", [float(k) for k in cfg.kp], "diagonal of K_p (Eq. 14)", "1/s", 1e-3, 1e3,
              length=3, when=_read_by(*paper)),
        Param("k1", float(cfg.k1), "backstepping gain k1 (Eq. 20)", "1/s", 0.0, 1e3,
              when=_read_by(*rob)),
        Param("k2", float(cfg.k2), "robust gain k2 on sgn(eta) (Eq. 20)", "m/s^2", 0.0, 1e3,
              when=_read_by(*rob)),
        Param("lambda_alpha", float(cfg.lambda_alpha), "adaptation gain (Eq. 33)", "-", 0.0,
              1e3, when=_read_by(ControllerKind.ADAPTIVE)),
        Param("lambda_beta", float(cfg.lambda_beta), "adaptation gain (Eq. 34)", "-", 0.0, 1e3,
              when=_read_by(ControllerKind.ADAPTIVE)),
        Param("alpha_nominal", float(cfg.alpha_nominal), "drive input gain alpha (Eq. 11)",
              "rad/(s^2 V)", 1e-3, 100.0, when=_read_by(*paper)),
        Param("beta_nominal", float(cfg.beta_nominal), "drive damping beta (Eq. 11)", "1/s",
              0.0, 100.0, when=_read_by(*paper)),
        Param("boundary_layer", float(cfg.boundary_layer), "eps of sat(eta/eps); 0 = sgn",
              "m/s", 0.0, 10.0, when=_read_by(*rob)),
        Param("voltage_limit_v", float(cfg.voltage_limit), "|U| limit", "V", 0.01, 48.0,
              unlimited=True, when=_read_by(*every)),
        Param("omega_star_limit", float(cfg.omega_star_limit), "|omega*| limit", "rad/s",
              0.01, 1e3, unlimited=True, when=_read_by(*every)),
        Param("speed_voltage_margin", float(cfg.speed_voltage_margin),
              "path following keeps max |U| at this share of the limit", "-", 0.01, 1.0,
              when=_read_by(*polar)),
        Param("soft_start_time_s", float(cfg.soft_start_time_s),
              "blend from the measured pose to the reference over this time", "s", 0.0, 60.0,
              when=_read_by(*every)),
        Param("r_min", float(cfg.r_min), "small-r guard: T evaluated at max(r, r_min)", "m",
              0.0, 10.0, when=_read_by(*polar)),
    )


def preset_config(values):
    """Return the preset's `ControllerConfig` with the description's geometry and drives.

    ``alpha_nominal`` / ``beta_nominal`` start at ``robot.drive.*``.
    """
    preset = Preset(values.get("preset", Preset.PRACTICAL.value))
    return ControllerConfig.preset(
        preset, geometry=robot_description.geometry(values),
        alpha_nominal=float(values.get("robot.drive.alpha_nominal",
                                       robot_description.DEFAULTS["robot.drive.alpha_nominal"])),
        beta_nominal=float(values.get("robot.drive.beta_nominal",
                                      robot_description.DEFAULTS["robot.drive.beta_nominal"])))


def full_table(values):
    """Return every row the node has under any law (gain defaults from ``values``' preset)."""
    return FIXED + gain_table(preset_config(values)) + _PLATFORM_ROWS + _EXCITE_ROWS


def table_for(values):
    """Return the rows the law of ``values`` (its ``controller``, ``preset``) reads."""
    return select(full_table(values), selection(values))


def fixed_rows(values):
    """Return the rows of `FIXED` the law of ``values`` reads (``controller`` first)."""
    return select(FIXED, selection(values))


def law_rows(values):
    """Return the law's own rows (gains, ``platform.*``, ``excite.*``) it reads.

    Their defaults follow the preset and the description in ``values``.
    """
    return select(full_table(values)[len(FIXED):], selection(values))


def selection(values):
    """Return the selector values of ``values``: ``{"controller": law}``."""
    return {"controller": values.get("controller", FIXED[0].default)}


def refuse(values, given):
    """Raise `ParameterError` if ``given`` ({name: value}) sets a row the law does not read."""
    law = selection(values)["controller"]
    refuse_unread(full_table(values), selection(values), given,
                  lambda row: f"controller {law} (only {', '.join(row.when[0][1])} read it)")


@dataclass(frozen=True)
class ControllerNodeConfig:
    """Everything controller_node runs with, built from its parameter values by `build`.

    Attributes
    ----------
    law : str
        The ``controller`` row: a `ControllerKind` value or `EXCITE`.
    kind : ControllerKind or None
        None for the excitation.
    preset : Preset
    sync : SyncMode
    rate_hz, input_timeout_s, stamp_tolerance_s, stamp_offset_s, deaf_stop_s : float
        [Hz], [s], [s], [s], [s].
    frame_id, base_frame : str
    pose_source : str
        ``odom`` or ``fused`` (`POSE_TOPICS`).
    control : ControllerConfig
        The law's (its ``platform`` set for ``ControllerKind.PLATFORM``).
    excite : excitation.ExcitationConfig or None
        The excitation's, for `EXCITE`.
    """

    law: str
    kind: ControllerKind | None
    preset: Preset
    sync: SyncMode
    rate_hz: float
    input_timeout_s: float
    stamp_tolerance_s: float
    stamp_offset_s: float
    frame_id: str
    base_frame: str
    control: ControllerConfig
    excite: object = None
    pose_source: str = "odom"
    deaf_stop_s: float = 0.0


def law_config(base, kind, values, sync, model=None):
    """Return ``base`` (a `ControllerConfig`) with the gain rows of ``values`` applied.

    Only the fields the rows set change (a row not in ``values``: the
    field stays); ``platform.*`` rows make the `PlatformLawConfig` for
    ``ControllerKind.PLATFORM``. Raises `ParameterError` naming a bad field.
    """
    cfg = dataclasses.replace(base, **fields_from(ControllerConfig, values, names=FIELD_OF))
    if kind is ControllerKind.PLATFORM:
        pc = platform_params.config_from_values(values, model, sync)
        cfg = dataclasses.replace(cfg, platform=pc)
    return cfg.validate()


def build(values):
    """Return the `ControllerNodeConfig` of ``values`` ({name: value}; missing: defaults).

    Raises
    ------
    ParameterError
        For a row the law does not read, or a bad value (naming it).
    """
    for p in FIXED:
        reason = p.check(values[p.name]) if p.name in values else None
        if reason:
            reason = reason.removeprefix(p.name + " ").rsplit(", got ", 1)[0]
            raise ParameterError(p.name, values[p.name], reason)
    refuse(values, values)
    rows = table_for(values)
    v = {**{p.name: p.default for p in rows}, **values}
    law = v["controller"]
    kind = None if law == EXCITE else ControllerKind(law)
    sync = SyncMode.parse(v["sync"])
    model = None
    if kind is ControllerKind.PLATFORM:
        model = PlatformModel.from_fields(**robot_description.platform_fields(v))
    control = law_config(preset_config(v), kind, v, sync, model)
    ex = excitation.config_from_values(v) if kind is None else None
    return ControllerNodeConfig(
        law=law, kind=kind, preset=Preset(v.get("preset", FIXED[1].default)), sync=sync,
        rate_hz=float(v["rate_hz"]),
        input_timeout_s=float(v["input_timeout_s"]),
        stamp_tolerance_s=float(v["stamp_tolerance_s"]),
        stamp_offset_s=float(v["stamp_offset_s"]), frame_id=v["frame_id"],
        base_frame=v["base_frame"], control=control, excite=ex,
        pose_source=v["pose_source"], deaf_stop_s=float(v["deaf_stop_s"]))
