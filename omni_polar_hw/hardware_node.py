"""The hardware node: a lifecycle node owning counters and motor outputs.

configure opens the backend (and writes 0 V), activate starts the fixed-rate
loop, deactivate / cleanup / shutdown / error write 0 V. The loop is the
robot's sample clock: each cycle reads the counters and publishes them as
``wheel_states`` (sensor-data QoS, numbered by ``cycle``, stamped with the
read time); `omni_polar_hw.safety.CommandGate` decides what reaches the DAC.

``sync`` (`omni_polar_hw.sample_sync`): ``sample_triggered`` (default) writes
a command when it arrives if it answers the newest reading or the one before
it (``WheelVoltages.reading_cycle``); the cycle itself writes only a stop (0 V:
timeout, refused command, e-stop, fault), otherwise the DAC holds the last
voltage, also through a missed sample (no answer within 1.5 periods,
counted). ``free_running`` writes the latest command at each cycle, as before.
Each ``wheel_states`` carries the read→write latency of the last answer
written and the missed / stale counts; ``/diagnostics`` their summary.
``joint_states`` and the latched ``estop_state`` are `omni_polar_hw.hw_services`'.
A serial board's reset or replug is mended while active: `omni_polar_hw.hw_recovery`.
The real-time options (`omni_polar_control.nodes.realtime`) are applied at
the first configure; a refusal fails the configure with the reason.
A latched fault (backend error,
frozen counters, an exception in the loop) writes 0 V and takes the node
through the lifecycle error transition to unconfigured; before the loop stops
(on any deactivation) one last ``wheel_states`` goes out with the fault bits
and ``FAULT_INACTIVE``, so upstream sees the reason, not silence; with
``exit_on_error`` the process then exits with code 1. SIGINT / SIGTERM end
the spin and the last write is 0 V; the exit code is then 0.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.nodes import realtime
from omni_polar_control.nodes.conversions_fields import NodeClock
from omni_polar_control.nodes.ros_params import check_update, declare_selected
from omni_polar_control.nodes.ros_shutdown import (
    freeze_startup_objects,
    init,
    make_executor,
    try_shutdown,
)
from omni_polar_hw import hw_messages
from omni_polar_hw.backends.base import Backend, BackendError
from omni_polar_hw.encoders import EncoderDecoder
from omni_polar_hw.hw_loop import IDLE_PHASE, MAX_IDLE_PERIOD_S, SampleLoop
from omni_polar_hw.hw_recovery import BoardRecovery
from omni_polar_hw.hw_services import EstopAndDiagnostics
from omni_polar_hw.hw_writes import OutputWrites
from omni_polar_hw.node_config import (
    PARAMETERS,
    SELECTORS,
    BackendKind,
    build,
    make_backend,
    refuse,
)
from omni_polar_hw.safety import CommandGate
from omni_polar_hw.sample_sync import AnswerTracker, SampledWrites

OK = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class HardwareNode(SampleLoop, OutputWrites, BoardRecovery, EstopAndDiagnostics, LifecycleNode):
    """See the module docstring. Parameters: `omni_polar_hw.node_config.PARAMETERS`.

    The loop and the command inputs are `omni_polar_hw.hw_loop.SampleLoop`'s, the
    writes and the fault's way out `omni_polar_hw.hw_writes.OutputWrites`'s.
    """

    def __init__(self, **kwargs):
        super().__init__("hardware_node", **kwargs)
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry

        from omni_polar_msgs.msg import WheelState, WheelVoltages

        # The rows its backend and plant read; a value given for another is refused.
        _, self.rows = declare_selected(self, PARAMETERS, SELECTORS, refuse)
        # Run-time changes (applied at the next configure) are refused with a reason
        # naming the parameter when they are NaN, out of range or of the wrong type.
        self.add_on_set_parameters_callback(lambda ps: check_update(PARAMETERS, ps))
        self.auto_activate = bool(self.get_parameter("auto_activate").value)
        self.exit_code = None
        self.cfg = None
        self.backend = None
        self._latch = self._apply = None  # the backend's latch_ and apply_fraction (configure)
        self.gate = None
        self.decoder = None
        self._timer = None
        self._idle_timers = []     # the backend's idle call, phased between reads
        self._estopped = False
        self._log = None
        self._stats = hw_messages.CycleStats()
        self._clock_now = NodeClock(self)  # the stamps' clock (ROS time if use_sim_time)
        self._fault_text = ""
        self._writes = None        # sample_sync.SampledWrites: what to write, when
        self._last_cmd = None      # the DacCommand last written
        self._last_state = None    # the WheelState last published (for the last word)
        self._realtime_done = False
        # Direct calls in one process, each called with every conv.WheelSample before the
        # topic is published (bringup --single-process: the whole path; bringup's hardware
        # process: the odometry, whose pose carries the sample to the controller).
        self.state_sinks = []
        # With defer_monitoring, what is only for monitoring (sim/true_pose, wheel_states
        # when sample-triggered, and whatever the sinks hand to `later`) waits until this
        # cycle's answer is written or the next cycle begins: meanwhile the cores are the
        # controller's (two cores).
        self.defer_monitoring = False
        self._later = []
        self._WheelState = WheelState
        self._WheelVoltages = WheelVoltages
        self._Odometry = Odometry
        self._PoseStamped = PoseStamped
        self.pub_state = self.create_publisher(WheelState, "wheel_states", qos_profile_sensor_data)
        self.pub_pose = None
        self._mocap = self._pub_mocap = None  # sim.mocap: its captures and mocap/pose
        # Best-effort on the sample path (publishers stay reliable, so echo and bags match):
        # a late retransmission would answer an old reading anyway, and the reliable
        # protocol's acknowledgements are traffic on the path (docs/architecture.md).
        # Raw: the command's bytes are read by hand (`omni_polar_control.nodes.wire`).
        self.sub_cmd = self.create_subscription(WheelVoltages, "wheel_voltage_cmd",
                                                self.on_command, qos_profile_sensor_data,
                                                raw=True)
        self.create_estop_and_diagnostics()

    # -- lifecycle -------------------------------------------------------------
    def on_configure(self, state):
        """Build the configuration, open the backend, write 0 V."""
        try:
            return self._configure()
        except Exception as e:  # rclpy's lifecycle would turn it into a silent ERROR
            self.get_logger().error(f"configure failed: {e!r}")
            raise

    def _configure(self):
        values = {p.name: self.get_parameter(p.name).value for p in self.rows}
        try:
            self.cfg = build(values)
        except OmniPolarError as e:
            self.get_logger().error(f"bad parameters: {e}")
            return FAILURE
        if not self._realtime_done:
            try:
                done = realtime.apply(self.cfg.realtime)
            except OmniPolarError as e:
                self.get_logger().error(f"real-time options: {e}")
                return FAILURE
            self._realtime_done = True
            if done:
                self.get_logger().info(f"real-time: {', '.join(done)}")
        self._frame = self.get_parameter("frame_id").value
        if self.cfg.backend is BackendKind.SIM:  # declared on the sim backend only
            self._odom_frame = self.get_parameter("odom_frame").value  # of sim/true_pose
        self._check_stamp = bool(self.get_parameter("check_command_stamp").value)
        self._stamp_offset_ns = int(round(self.get_parameter("stamp_offset_s").value * 1e9))
        self._offset_warned = False
        self._period = 1.0 / self.cfg.rate_hz
        self.backend = make_backend(self.cfg)
        self._latch = float(self.backend.latch_fraction)
        self._apply = float(self.backend.apply_fraction)
        try:
            self.backend.open()
        except BackendError as e:
            self.get_logger().error(f"cannot open the {self.cfg.backend.value} backend: {e}")
            self.backend = None
            return FAILURE
        self.gate = CommandGate(self.cfg.safety, self.cfg.stage)
        self._writes = SampledWrites(self.gate, AnswerTracker(self.cfg.sync, self._period),
                                     self._period)
        if self._estopped:
            self.gate.estop()
        self.decoder = EncoderDecoder(self.cfg.encoder)
        self.configure_recovery()
        self.configure_joint_states()
        path = self.get_parameter("write_log_path").value
        self._log = open(path, "a", buffering=1) if path else None  # noqa: SIM115
        if self.cfg.backend is BackendKind.SIM and self.pub_pose is None:
            self.pub_pose = self.create_publisher(self._Odometry, "sim/true_pose", 10)
        self._configure_mocap()
        self._fault_text = ""
        return OK if self._write_zero() else FAILURE

    def on_activate(self, state):
        """Take the current counts as zero and start the loop."""
        try:
            self.decoder.reset(self.backend.read_counts())
        except BackendError as e:
            self.get_logger().error(f"backend failed at activation: {e}")
            return FAILURE
        self._stats.restart()
        self._writes.restart()
        self.gate.set_active(True)
        if type(self.backend).idle is not Backend.idle and self._period <= MAX_IDLE_PERIOD_S:
            # A timer fires at its creation + k periods, on schedule whatever its callbacks'
            # delays: the idle timer first, the loop's (1 - IDLE_PHASE) of a period later.
            idle_timer = self.create_timer(self._period, self._idle)
            start = time.monotonic()
            time.sleep((1.0 - IDLE_PHASE) * self._period)
            self._timer = self.create_timer(self._period, self._cycle)
            self._idle_timers = [idle_timer]
            phase = 1.0 - (time.monotonic() - start) / self._period
            if abs(phase - IDLE_PHASE) > 0.1:  # the sleep overslept (a stall): it still works
                self.get_logger().info(f"idle call at {phase:.2f} of a period after the reads")
        else:
            self._timer = self.create_timer(self._period, self._cycle)
        self.get_logger().info(
            f"active: {self.cfg.backend.value} backend at {self.cfg.rate_hz} Hz, "
            f"{self.cfg.sync.value}")
        return OK

    def on_deactivate(self, state):
        """Stop the loop and write 0 V; ERROR if a fault brought us here."""
        self._publish_last()
        self._stop_loop()
        ok = self._write_zero()
        return ERROR if (self.gate and self.gate.latched) or not ok else OK

    def on_cleanup(self, state):
        """Write 0 V and close the backend."""
        self._release()
        return OK

    def on_shutdown(self, state):
        """Write 0 V and close the backend."""
        self._stop_loop()
        self._release()
        return OK

    def on_error(self, state):
        """Write 0 V (if the device still listens), close it, go to unconfigured."""
        self._stop_loop()
        self._release()
        if self.get_parameter("exit_on_error").value:
            self.exit_code = 1
        return OK

def main(args=None, companions=None):
    """Run the node; return the process exit code (0, or 1 after a fault).

    Parameters
    ----------
    args : list of str, optional
        The process's arguments (rclpy's ``--ros-args`` among them).
    companions : callable, optional
        Called with the hardware node once it exists; returns more nodes to
        spin in this process's executor (bringup's hardware process hosts the
        odometry this way). They are destroyed before the hardware node, after
        its last write (0 V). A failure to make them is a failure of this
        process: 0 V, exit code 1.
    """
    stop = init(args)
    node = None
    others = []
    code = 0
    try:
        node = HardwareNode()
        if companions is not None:
            others = list(companions(node))
        if node.auto_activate:
            if node.trigger_configure() != OK or node.trigger_activate() != OK:
                node.get_logger().error("configure/activate failed: outputs stay at 0 V")
                node.exit_code = 1  # standalone and not running: say so
        executor = make_executor(node.get_parameter("executor").value)
        for n in (node, *others):
            executor.add_node(n)
        freeze_startup_objects()
        while not stop and rclpy.ok() and node.exit_code is None:
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as e:
        print(f"hardware_node: {e!r}", file=sys.stderr)
        code = 1
    finally:
        if node is not None:
            node.stop_outputs()  # the last write is 0 V, whatever happened
            code = code or (node.exit_code or 0)
            for other in others:
                other.destroy_node()
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
