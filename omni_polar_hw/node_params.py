"""The hardware node's parameter table, free of ROS: one `Param` row per parameter.

A row names the backend and plant that read it (``Param.when``): the node
declares only those (`declared`) and `refuse` refuses a value given for
another (``sim.*`` unless the backend is sim; ``sim.alpha``, ``sim.f`` and the
other Eq. 11 rows unless the plant is eq11), naming the backend or plant.
The configured objects are built from the values by
`omni_polar_hw.node_config.build`.
"""

import enum

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.params.param_table import Param, refuse_unread, select
from omni_polar_control.core.params.robot_description import ROBOT
from omni_polar_control.core.sampling import SYNC_CHOICES
from omni_polar_control.nodes.realtime import REALTIME
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.family import FAMILY_SEED


class BackendKind(enum.Enum):
    """Which backend the node runs."""

    SIM = "sim"
    PIO = "pio"
    SERIAL = "serial"

    @classmethod
    def parse(cls, text):
        """Return the kind named ``text`` or raise `ParameterError`."""
        try:
            return cls(str(text).strip().lower())
        except ValueError:
            raise ParameterError("backend", text, "must be one of sim, pio, serial") from None


P = Param
# Which rows a backend and a plant read (Param.when): the node declares only those.
SIM = (("backend", ("sim",)),)
EQ11 = SIM + (("sim.plant", ("eq11",)),)
BODY = SIM + (("sim.plant", (PlantKind.RIGID_BODY.value, PlantKind.MUJOCO.value)),)
PIO = (("backend", ("pio",)),)
SERIAL = (("backend", ("serial",)),)
SAME = -1.0  # a sim.* plant-truth value that follows the robot description
# sim.* plant truth -> the robot description row it follows when SAME.
PLANT_TRUTH = {"sim.alpha": ("robot.drive.alpha_nominal", 1e-6),
               "sim.beta": ("robot.drive.beta_nominal", 0.0),
               "sim.wheel_radius": ("robot.wheel_radius_r", 0.001),
               "sim.wheel_base": ("robot.wheel_distance_l", 0.001)}
PARAMETERS = (
    P("backend", BackendKind.SIM.value, "hardware backend: sim, pio or serial", "-",
      read_only=True, choices=tuple(k.value for k in BackendKind)),
    P("rate_hz", 100.0, "loop rate: the robot's sample clock", "Hz", 1.0, 2000.0),
    P("sync", "sample_triggered", "sample_triggered: a command is written when it arrives if "
      "it answers the newest reading (or the one before); free_running: written at the next "
      "cycle (omni_polar_hw.sample_sync)", "-", choices=SYNC_CHOICES),
    P("auto_activate", False, "configure and activate at start (standalone use)", "-"),
    P("exit_on_error", True, "leave the process with code 1 after a latched fault (0 V "
      "written): frozen counters, an exception in the loop, a backend error no reconnect "
      "mends (pio, sim; serial with serial.reconnect false or past serial.reconnect_give_up_s"
      ", a board refusing a request); not a serial board's reset or replug it recovers from",
      "-"),
    P("command_timeout_s", 0.2, "command age beyond which 0 V is applied", "s", 0.001, 10.0),
    P("check_command_stamp", True, "refuse commands stamped further than stamp_tolerance_s "
      "from their arrival (ages count from arrival either way)", "-"),
    P("stamp_tolerance_s", 0.75, "largest |arrival - stamp| of a command taken; wider than "
      "clock offsets between hosts (0.5 s), far wider than path delays", "s", 0.001, 60.0),
    P("stamp_offset_s", 0.0, "for tests only: shifts this node's outgoing header stamps "
      "(wheel_states, sim/true_pose), as a clock that far ahead would", "s", -10.0, 10.0),
    P("slew_rate_v_per_s", 480.0, "slew limit of normal commands; 0 = off", "V/s", 0.0, 1e6),
    P("frozen_voltage_v", 6.0, "|U| that must move a wheel (frozen-counter check)",
      "V", 0.01, 1000.0),
    P("frozen_cycles", 50, "cycles of frozen counter at that |U| that make a fault; 0 = off",
      "-", 0, 100000),
    P("diagnostics_period_s", 1.0, "/diagnostics period", "s", 0.05, 60.0),
    P("joint_states_rate_hz", 50.0, "joint_states rate (every k-th cycle, k = rate_hz / "
      "this, rounded; at most every cycle); 0 = none", "Hz", 0.0, 2000.0),
    P("frame_id", "base_link", "frame of the wheel state header; child frame of sim/true_pose",
      "-"),
    P("odom_frame", "odom", "frame of sim/true_pose (REP-105 odom; sim backend)", "-",
      when=SIM),
    P("write_log_path", "", "if set, append every DAC write (codes, volts) to this file", "-"),
    P("encoder.signs", [1, 1, 1], "+1/-1 per wheel: count direction vs model", "-", -1, 1,
      length=3),
    P("encoder.max_wheel_speed", 60.0, "above this an increment is a jump fault",
      "rad/s", 0.1, 10000.0),
    P("encoder.filter_tau_s", 0.0, "wheel-speed low-pass time constant; 0 = off", "s", 0.0, 10.0),
    P("output.mode", "bipolar", "bipolar or magnitude_direction",
      "-", choices=("bipolar", "magnitude_direction")),
    P("output.model_limit_v", 24.0, "|U| clamp (model volts)", "V", 0.01, 1000.0),
    P("output.card_full_scale_v", 10.0, "card output at the model limit", "V", 0.01, 100.0),
    P("output.card_min_v", -10.0, "card output at code 0", "V", -100.0, 100.0),
    P("output.card_max_v", 10.0, "card output at code 2^bits", "V", -100.0, 100.0),
    P("output.bits", 14, "DAC resolution", "bits", 1, 24),
    P("output.signs", [1, 1, 1], "+1/-1 per wheel: driver wiring polarity", "-", -1, 1,
      length=3),
    P("output.direction_high_is_negative", True, "direction bit set means U < 0", "-"),
    P("pio.device", "/dev/port", "port I/O device (needs root or CAP_SYS_RAWIO)", "-", when=PIO),
    P("pio.dio_base", 0, "DIO card I/O base; 0 = from PCI sysfs", "-", 0, 65535, when=PIO),
    P("pio.da_base", 0, "DAC card I/O base; 0 = from PCI sysfs", "-", 0, 65535, when=PIO),
    P("pio.dio_pci_slot", "", "DIO card PCI slot for the sysfs lookup (e.g. 0000:03:01.0)", "-",
      when=PIO),
    P("pio.da_pci_slot", "", "DAC card PCI slot for the sysfs lookup", "-", when=PIO),
    P("pio.settle_s", 0.0, "extra wait per counter control step", "s", 0.0, 0.001, when=PIO),
    P("pio.dio.data_port", 0xC0, "offset of the data-bus input port", "-", 0, 255, when=PIO),
    P("pio.dio.control_port", 0xC4, "offset of the SEL/XY/OE output port", "-", 0, 255, when=PIO),
    P("pio.dio.aux_port", 0xC8, "offset of the reset/EN output port", "-", 0, 255, when=PIO),
    P("pio.dio.config_port", 0xCC, "offset of the 8255 control word", "-", 0, 255, when=PIO),
    P("pio.dio.wheels", [0, 0, 0, 1, 1, 0], "(chip, axis) of wheels 1, 2, 3, flattened", "-",
      when=PIO),
    P("pio.da.dal", 0xF0, "offset of the DA low byte", "-", 0, 255, when=PIO),
    P("pio.da.dah", 0xF4, "offset of the DA high byte", "-", 0, 255, when=PIO),
    P("pio.da.strobe_base", 0xE0, "offset of DAC chip select 0", "-", 0, 255, when=PIO),
    P("pio.da.dout_low", 0xF8, "offset of the digital output (direction bits)", "-", 0, 255,
      when=PIO),
    P("pio.da.channels", [0, 1, 2], "DAC channel of wheels 1, 2, 3", "-", when=PIO),
    P("pio.da.direction_bits", [0, 1, 2], "digital output bit of each wheel's direction", "-",
      when=PIO),
    P("serial.port", "/dev/ttyACM0", "serial bridge tty", "-", when=SERIAL),
    P("serial.baudrate", 115200, "serial line speed", "Bd", 1200, 4000000, when=SERIAL),
    P("serial.timeout_s", 0.02, "response wait per attempt", "s", 0.001, 1.0, when=SERIAL),
    P("serial.retries", 2, "extra attempts per request", "-", 0, 20, when=SERIAL),
    P("serial.watchdog_ms", 250, "board-side watchdog", "ms", 10, 60000, when=SERIAL),
    P("serial.reconnect", True, "on a board reset (it answers unconfigured) or a lost link "
      "(port gone, no answer) hold 0 V and reopen, reconfigure, rebase the counters, all "
      "while active; false: such a fault latches (exit_on_error)", "-", when=SERIAL),
    P("serial.reconnect_backoff_s", 0.1, "wait after a failed reopen; doubles per failure up "
      "to 16 times this (the first attempt is at once)", "s", 0.01, 10.0, when=SERIAL),
    P("serial.reconnect_give_up_s", 0.0, "a link still down this long after the fault "
      "latches a backend fault (exit_on_error); 0 = retry for ever", "s", 0.0, 86400.0,
      when=SERIAL),
    P("sim.alpha", SAME, "plant's Eq. 11 alpha; -1 = robot.drive.alpha_nominal",
      "rad/(s^2 V)", SAME, 1000.0, when=EQ11),
    P("sim.beta", SAME, "plant's Eq. 11 beta; -1 = robot.drive.beta_nominal", "1/s",
      SAME, 1000.0, when=EQ11),
    P("sim.f", [0.3, 0.3, 0.3], "Eq. 11 f per wheel", "rad/s^2", -1000.0, 1000.0,
      length=3, when=EQ11),
    P("sim.coulomb_friction", True, "f opposes motion and holds a wheel at rest", "-", when=EQ11),
    P("sim.schedule", "", "alpha/beta intervals 't0 t1 alpha beta; ...'",
      "s, s, rad/(s^2 V), 1/s", when=EQ11),
    P("sim.initial_pose", [0.01, 0.0, 0.0], "x, y, theta at configure (the paper's runs "
      "start at r = 0.01 m, as the odometry)", "m, m, rad", length=3, when=SIM),
    P("sim.slip", [0.0, 0.0, 0.0], "fraction of rim speed lost per wheel", "-", length=3,
      when=EQ11),
    P("sim.accel_noise", 0.0, "std of wheel acceleration noise", "rad/s^2", 0.0, 100.0, when=EQ11),
    P("sim.count_noise", 0, "uniform jitter on readings", "counts", 0, 1000, when=SIM),
    P("sim.encoder_phase", 0.5, "start within the first count: 0.5 mid-count (unbiased), "
      "0 on an edge (readings half a count low)", "counts", 0.0, 0.999, when=SIM),
    P("sim.wheel_radius", SAME, "plant's wheel radius R; -1 = robot.wheel_radius_r", "m",
      SAME, 10.0, when=SIM),
    P("sim.wheel_base", SAME, "plant's L, centre to wheel; -1 = robot.wheel_distance_l", "m",
      SAME, 10.0, when=SIM),
    P("sim.drive_watchdog_s", 0.25, "the emulated drives' watchdog: no read for this long "
      "(the node's process stopped) cuts them to 0 V and the robot coasts through the rest "
      "of the gap; shorter gaps (stalls) are lost time; 0 = never", "s", 0.0, 60.0, when=SIM),
    P("sim.seed", 0, "noise seed", "-", 0, 2**31 - 1, when=SIM),
    P("sim.plant", PlantKind.RIGID_BODY.value, "plant model: rigid_body (one body on three "
      "motor-driven wheels, with slip), mujoco (multibody, passive rollers), both with the "
      "robot.* platform rows, or eq11 (the paper's Eq. 11 drives: sim.alpha, beta, f, "
      "schedule, coulomb_friction, slip, accel_noise, which only it reads)", "-",
      read_only=True, choices=tuple(k.value for k in PlantKind), when=SIM),
    P("sim.family_draw", -1, "plant family draw (omni_polar_control.plants.family): draw i of "
      "family sim.family_seed replaces sim.plant's plant (kind, platform, wheel phase: even i "
      "rigid_body, odd mujoco; its timing is the graph's own); -1 = none", "-", -1, 2**31 - 1,
      read_only=True, when=BODY),
    P("sim.family_seed", FAMILY_SEED, "seed of the plant family sim.family_draw draws from "
      f"({FAMILY_SEED}: the family benchmark's, docs/results.md)", "-", 0, 2**31 - 1,
      read_only=True, when=BODY),
    # Emulated motion capture of the plant's truth (omni_polar_control.sim.mocap).
    P("sim.mocap.enabled", False, "publish mocap/pose (geometry_msgs/PoseStamped): the "
      "plant's true pose as a motion-capture system sees it", "-", when=SIM),
    P("sim.mocap.frame", "world", "frame of mocap/pose", "-", when=SIM),
    P("sim.mocap.rate_hz", 120.0, "captures per second", "Hz", 1.0, 1000.0, when=SIM),
    P("sim.mocap.latency_s", 0.02, "publication after capture (the stamp is the capture "
      "instant; sent at the first loop cycle that late or later)", "s", 0.0, 0.5, when=SIM),
    P("sim.mocap.noise_m", 0.0005, "1-sigma position noise per axis", "m", 0.0, 1.0,
      when=SIM),
    P("sim.mocap.noise_rad", 0.002, "1-sigma heading noise", "rad", 0.0, 1.0, when=SIM),
    P("sim.mocap.dropout_rate", 0.0, "chance that a capture is lost", "-", 0.0, 1.0,
      when=SIM),
    P("sim.mocap.dropout_s", [0.0, 0.0], "start (after the first capture) and length of a "
      "window without captures (length 0: none)", "s", 0.0, 1e6, length=2, when=SIM),
    P("sim.mocap.outlier_rate", 0.0, "chance that a capture is displaced by outlier_m", "-",
      0.0, 1.0, when=SIM),
    P("sim.mocap.outlier_at_s", 0.0, "one capture this long after the first is displaced by "
      "outlier_m (0: none)", "s", 0.0, 1e6, when=SIM),
    P("sim.mocap.outlier_m", 0.5, "displacement of an outlier, in a random direction", "m",
      0.0, 100.0, when=SIM),
    P("sim.mocap.world_offset", [0.0, 0.0, 0.0], "pose (x, y, yaw) of odom in the mocap "
      "world: what the fusion's alignment finds", "m, m, rad", -1e4, 1e4, length=3, when=SIM),
    P("sim.mocap.marker_offset", [0.0, 0.0, 0.0], "pose (x, y, yaw) of the marker set in "
      "base_link", "m, m, rad", -10.0, 10.0, length=3, when=SIM),
    P("sim.mocap.marker_height_m", 0.3, "height of the marker set above the floor", "m",
      0.0, 10.0, when=SIM),
) + ROBOT + REALTIME
DEFAULTS = {p.name: p.default for p in PARAMETERS}
#: The selector rows, in the order they are read: each decides which rows follow.
SELECTORS = ("backend", "sim.plant")


def selection(values):
    """Return ``{selector: value}`` of ``values`` (missing: the defaults)."""
    return {name: values.get(name, DEFAULTS[name]) for name in SELECTORS}


def declared(values):
    """Return the rows the backend and plant of ``values`` read: the node declares these."""
    return select(PARAMETERS, selection(values))


def _reader(sel):
    def what(row):
        needs = dict(row.when)
        if sel["backend"] not in needs["backend"]:
            return f"backend {sel['backend']} (only {', '.join(needs['backend'])} reads it)"
        return f"sim.plant {sel['sim.plant']} (only {', '.join(needs['sim.plant'])} reads it)"
    return what


def refuse(values, given):
    """Raise `ParameterError` if ``given`` sets a row the backend or plant of ``values`` ignores.

    The message names the parameter, its value and the backend or plant.
    """
    sel = selection(values)
    refuse_unread(PARAMETERS, sel, given, _reader(sel))
