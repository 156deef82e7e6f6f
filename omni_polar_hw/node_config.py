"""What the hardware node builds from its parameters, free of ROS.

`PARAMETERS` is the one table (`omni_polar_hw.node_params`, re-exported
here), rows of the shared `omni_polar_control.core.params.param_table.Param`.
The node declares the rows its backend and plant read, with the
ParameterDescriptor made from each, and checks run-time changes with them; `build` turns
a ``{name: value}`` dict into the configured objects (and raises
`ParameterError` naming the parameter), so the mapping is tested without
ROS. Register offsets are plain integers (ROS parameters have no hex).

The robot description (`omni_polar_control.core.params.robot_description.ROBOT`:
geometry, encoder resolution, drives) is part of the table, as in every
node. `build` refuses a value for a row the backend or plant does not read
(`omni_polar_hw.node_params.refuse`). The sim backend's plant truth (``sim.alpha``, ``sim.beta``,
``sim.wheel_radius``, ``sim.wheel_base``) defaults to -1, meaning "the robot
description's value"; set it to make the plant differ from what the
controller and the odometry believe.
"""

from dataclasses import dataclass, field

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.params.robot_description import PLATFORM_FIELDS, platform_fields
from omni_polar_control.core.sampling import SyncMode
from omni_polar_control.nodes.realtime import NAMES as REALTIME_NAMES
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.factory import parse_plant_kind
from omni_polar_control.plants.family import PlantFamily
from omni_polar_control.plants.motor import MotorParams
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.sim.mocap import MocapOptions
from omni_polar_hw.backends.hctl2032 import Hctl2032Wiring
from omni_polar_hw.backends.pio import PioConfig
from omni_polar_hw.backends.pio_da import PioDaWiring
from omni_polar_hw.backends.serial_bridge import SerialConfig
from omni_polar_hw.backends.sim import SimConfig
from omni_polar_hw.encoders import EncoderConfig
from omni_polar_hw.node_params import (  # noqa: F401 - the table's home for the node
    DEFAULTS,
    PARAMETERS,
    PLANT_TRUTH,
    SAME,
    SELECTORS,
    BackendKind,
    declared,
    refuse,
    selection,
)
from omni_polar_hw.outputs import ChannelMap, OutputMode, OutputStage
from omni_polar_hw.reconnect import ReconnectConfig
from omni_polar_hw.safety import SafetyConfig


def _signs(name, v):
    v = [int(x) for x in v]
    if len(v) != 3 or any(s not in (1, -1) for s in v):
        raise ParameterError(name, v, "must be three entries of +1 or -1")
    return tuple(v)


def _vec3(name, v):
    v = [float(x) for x in v]
    if len(v) != 3:
        raise ParameterError(name, v, "must have 3 entries")
    return tuple(v)


def parse_schedule(text):
    """Parse ``'t0 t1 alpha beta; ...'`` into a tuple of 4-tuples."""
    out = []
    for i, part in enumerate(p for p in str(text).split(";") if p.strip()):
        try:
            vals = tuple(float(x) for x in part.split())
        except ValueError:
            vals = ()
        if len(vals) != 4:
            raise ParameterError(f"sim.schedule[{i}]", part, "must be 't0 t1 alpha beta'")
        out.append(vals)
    return tuple(out)


def family_member(base, seed, draw):
    """Return draw ``draw`` of the plant family ``seed`` around ``base``, or None for draw -1.

    ``base`` is the robot description's `PlatformParams` (the family benchmark's
    nominal robot: the same draw is the same plant there and here).
    """
    if int(draw) < 0:
        return None
    return PlantFamily(int(seed), base=base).draw(int(draw))


def _sim_config(v, enc):
    """Build the sim backend's `SimConfig` from the (resolved) values ``v``.

    The Eq. 11 plant's parameters are checked here, so a bad one fails the
    configuration naming its ``sim.*`` parameter (not the backend's open).
    The rigid-body and multibody plants get the robot description's platform
    with the plant-truth geometry ``sim.wheel_base``, ``sim.wheel_radius``;
    ``sim.family_draw`` >= 0 replaces that plant by the family's draw
    (`family_member`): its kind and platform.
    """
    kind = parse_plant_kind(v["sim.plant"], "sim.plant")
    geometry = Geometry(L=float(v["sim.wheel_base"]), R=float(v["sim.wheel_radius"]))
    platform = member = None
    if kind is not PlantKind.EQ11:
        try:
            platform = PlatformParams(geometry=geometry, **platform_fields(v))
        except ParameterError as e:
            raise ParameterError(PLATFORM_FIELDS.get(e.name, e.name), e.value, e.reason) from None
        member = family_member(platform, v["sim.family_seed"], v["sim.family_draw"])
    if member is not None:  # the draw replaces sim.plant's plant
        kind, platform = member.kind, member.platform
    sim = SimConfig(
        motor=MotorParams(float(v["sim.alpha"]), float(v["sim.beta"])),
        schedule=parse_schedule(v["sim.schedule"]), f=_vec3("sim.f", v["sim.f"]),
        coulomb_friction=bool(v["sim.coulomb_friction"]),
        geometry=geometry,
        encoder=enc, initial_pose=_vec3("sim.initial_pose", v["sim.initial_pose"]),
        slip=_vec3("sim.slip", v["sim.slip"]), accel_noise=float(v["sim.accel_noise"]),
        count_noise=int(v["sim.count_noise"]), seed=int(v["sim.seed"]),
        drive_watchdog_s=float(v["sim.drive_watchdog_s"]),
        encoder_phase=float(v["sim.encoder_phase"]), plant_kind=kind, platform=platform,
        family_seed=int(v["sim.family_seed"]), family_draw=int(v["sim.family_draw"]),
        member=member,
    )
    if kind is PlantKind.EQ11:
        try:
            sim.eq11_config()
        except ParameterError as e:  # alpha/beta here can only be a schedule entry's
            name = "schedule" if e.name in ("alpha", "beta") or e.name.startswith("intervals") \
                else e.name
            raise ParameterError(f"sim.{name}", e.value, e.reason) from None
    return sim


@dataclass(frozen=True)
class NodeConfig:
    """Everything the node builds from its parameters."""

    backend: BackendKind
    rate_hz: float
    safety: SafetyConfig
    encoder: EncoderConfig
    stage: OutputStage
    pio: PioConfig
    serial: SerialConfig
    sim: SimConfig
    sync: SyncMode = SyncMode.SAMPLE_TRIGGERED
    realtime: dict = field(default_factory=dict)
    mocap: MocapOptions | None = None  # the sim backend's emulated motion capture
    mocap_enabled: bool = False
    mocap_frame: str = "world"
    reconnect: ReconnectConfig = field(default_factory=lambda: ReconnectConfig(enabled=False))


def _mocap_options(v):
    """Return the `MocapOptions` of the ``sim.mocap.*`` values."""
    start, length = (float(x) for x in v["sim.mocap.dropout_s"])
    at = float(v["sim.mocap.outlier_at_s"])
    return MocapOptions(
        rate_hz=float(v["sim.mocap.rate_hz"]), latency_s=float(v["sim.mocap.latency_s"]),
        position_noise_m=float(v["sim.mocap.noise_m"]),
        heading_noise_rad=float(v["sim.mocap.noise_rad"]),
        dropouts=((start, start + length),) if length > 0.0 else (),
        dropout_probability=float(v["sim.mocap.dropout_rate"]),
        outlier_probability=float(v["sim.mocap.outlier_rate"]),
        outlier_times=(at,) if at > 0.0 else (), outlier_m=float(v["sim.mocap.outlier_m"]),
        world_from_odom=_vec3("sim.mocap.world_offset", v["sim.mocap.world_offset"]),
        marker_offset=_vec3("sim.mocap.marker_offset", v["sim.mocap.marker_offset"]),
        marker_height_m=float(v["sim.mocap.marker_height_m"]),
        seed=int(v["sim.seed"]) + 1)  # its own stream: the plant's noise is not changed


def build(values):
    """Build a `NodeConfig` from ``{parameter name: value}`` (missing: defaults).

    Raises `ParameterError` for a bad value or one the backend or plant does
    not read (`refuse`).
    """
    BackendKind.parse(values.get("backend", DEFAULTS["backend"]))
    parse_plant_kind(values.get("sim.plant", DEFAULTS["sim.plant"]), "sim.plant")
    refuse(values, values)
    v = dict(DEFAULTS)
    v.update(values)
    for p in PARAMETERS:
        x = v[p.name]
        if isinstance(p.default, float):  # accept 100 for 100.0 (YAML / -p typing)
            try:
                x = v[p.name] = float(x)
            except (TypeError, ValueError):
                raise ParameterError(p.name, x, "must be a number") from None
        xs = x if isinstance(x, (list, tuple)) else [x]
        if p.low is not None and not all(p.low <= e <= p.high for e in xs):
            raise ParameterError(p.name, x, f"must be in [{p.low}, {p.high}]")
    mode = OutputMode.parse(v["output.mode"])
    maps = [
        ChannelMap(mode=mode, model_limit=v["output.model_limit_v"],
                   card_full_scale=v["output.card_full_scale_v"],
                   card_min=v["output.card_min_v"], card_max=v["output.card_max_v"],
                   bits=int(v["output.bits"]), sign=s,
                   direction_high_is_negative=bool(v["output.direction_high_is_negative"]))
        for s in _signs("output.signs", v["output.signs"])
    ]
    for name, (robot, low) in PLANT_TRUTH.items():
        if v[name] == SAME:
            v[name] = float(v[robot])
        elif v[name] < low:
            raise ParameterError(name, v[name], f"must be -1 (= {robot}) or >= {low}")
    enc = EncoderConfig(
        pulses_per_rev=int(v["robot.encoder.pulses_per_rev"]),
        quadrature=int(v["robot.encoder.quadrature"]), gear_ratio=float(v["robot.gear_ratio"]),
        signs=_signs("encoder.signs", v["encoder.signs"]),
        max_wheel_speed=float(v["encoder.max_wheel_speed"]),
        filter_tau=float(v["encoder.filter_tau_s"]),
    )
    w = [int(x) for x in v["pio.dio.wheels"]]
    if len(w) != 6:
        raise ParameterError("pio.dio.wheels", w, "must be 6 entries (chip, axis) x 3")
    pio = PioConfig(
        device=v["pio.device"], dio_base=int(v["pio.dio_base"]), da_base=int(v["pio.da_base"]),
        dio_pci_slot=v["pio.dio_pci_slot"], da_pci_slot=v["pio.da_pci_slot"],
        settle_s=float(v["pio.settle_s"]),
        counters=Hctl2032Wiring(
            data_port=int(v["pio.dio.data_port"]), control_port=int(v["pio.dio.control_port"]),
            aux_port=int(v["pio.dio.aux_port"]), config_port=int(v["pio.dio.config_port"]),
            wheels=((w[0], w[1]), (w[2], w[3]), (w[4], w[5]))),
        dac=PioDaWiring(
            dal=int(v["pio.da.dal"]), dah=int(v["pio.da.dah"]),
            strobe_base=int(v["pio.da.strobe_base"]), dout_low=int(v["pio.da.dout_low"]),
            channels=tuple(int(x) for x in v["pio.da.channels"]),
            direction_bits=tuple(int(x) for x in v["pio.da.direction_bits"]),
            bits=int(v["output.bits"])),
    )
    ser = SerialConfig(port=v["serial.port"], baudrate=int(v["serial.baudrate"]),
                       timeout_s=float(v["serial.timeout_s"]), retries=int(v["serial.retries"]),
                       watchdog_ms=int(v["serial.watchdog_ms"]))
    sim = _sim_config(v, enc)
    safety = SafetyConfig(
        command_timeout_s=float(v["command_timeout_s"]),
        stamp_tolerance_s=float(v["stamp_tolerance_s"]),
        slew_rate=float(v["slew_rate_v_per_s"]),
        frozen_voltage=float(v["frozen_voltage_v"]), frozen_cycles=int(v["frozen_cycles"]))
    kind = BackendKind.parse(v["backend"])
    return NodeConfig(kind, float(v["rate_hz"]), safety, enc,
                      OutputStage(maps), pio, ser, sim, sync=SyncMode.parse(v["sync"]),
                      realtime={n: v[n] for n in REALTIME_NAMES},
                      mocap=_mocap_options(v) if kind is BackendKind.SIM else None,
                      mocap_enabled=kind is BackendKind.SIM and bool(v["sim.mocap.enabled"]),
                      mocap_frame=str(v["sim.mocap.frame"]),
                      reconnect=ReconnectConfig(
                          enabled=kind is BackendKind.SERIAL and bool(v["serial.reconnect"]),
                          backoff_s=float(v["serial.reconnect_backoff_s"]),
                          give_up_s=float(v["serial.reconnect_give_up_s"])))


def make_backend(cfg):
    """Instantiate (not open) the configured backend."""
    if cfg.backend is BackendKind.SIM:
        from omni_polar_hw.backends.sim import SimBackend

        return SimBackend(cfg.sim, cfg.stage)
    if cfg.backend is BackendKind.PIO:
        from omni_polar_hw.backends.pio import PioBackend

        return PioBackend(cfg.pio)
    from omni_polar_hw.backends.serial_bridge import SerialBackend

    return SerialBackend(cfg.serial, cfg.stage.zero())
