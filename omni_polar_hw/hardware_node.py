"""The hardware node: a lifecycle node owning counters and motor outputs.

configure opens the backend (and writes 0 V), activate starts the fixed-rate
loop, deactivate / cleanup / shutdown / error write 0 V. Each cycle reads
the counters, publishes ``wheel_states`` (sensor-data QoS) and writes what
`omni_polar_hw.safety.CommandGate` decides. A latched fault (backend error,
frozen counters, an exception in the loop) writes 0 V and takes the node
through the lifecycle error transition to unconfigured; with
``exit_on_error`` the process then exits with code 1. SIGINT / SIGTERM end
the spin and the last write is 0 V; the exit code is then 0.
"""

import math
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from rclpy.qos import qos_profile_sensor_data
from rclpy.time import Time

from omni_polar_control.core.errors import OmniPolarError
from omni_polar_control.nodes.ros_params import check_update
from omni_polar_control.nodes.ros_shutdown import init, try_shutdown
from omni_polar_hw.backends.base import BackendError
from omni_polar_hw.encoders import EncoderDecoder, EncoderFault
from omni_polar_hw.node_config import PARAMETERS, BackendKind, build, make_backend
from omni_polar_hw.safety import CommandGate, Fault

OK = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


class HardwareNode(LifecycleNode):
    """See the module docstring. Parameters: `omni_polar_hw.node_config.PARAMETERS`."""

    def __init__(self, **kwargs):
        super().__init__("hardware_node", **kwargs)
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Bool
        from std_srvs.srv import Trigger

        from omni_polar_msgs.msg import WheelState, WheelVoltages

        for p in PARAMETERS:
            self.declare_parameter(p.name, p.default, p.descriptor())
        # Run-time changes (applied at the next configure) are refused with a reason
        # naming the parameter when they are NaN, out of range or of the wrong type.
        self.add_on_set_parameters_callback(lambda ps: check_update(PARAMETERS, ps))
        self.auto_activate = bool(self.get_parameter("auto_activate").value)
        self.exit_code = None
        self.cfg = None
        self.backend = None
        self.gate = None
        self.decoder = None
        self._timer = None
        self._estopped = False
        self._log = None
        self._stats = {"cycles": 0, "overruns": 0, "jumps": 0, "backend_errors": 0}
        self._fault_text = ""
        self._window = (time.monotonic(), 0)
        self._rate = 0.0
        self._WheelState = WheelState
        self._Odometry = Odometry
        self._DiagnosticArray = DiagnosticArray
        self.pub_state = self.create_publisher(WheelState, "wheel_states", qos_profile_sensor_data)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.pub_pose = None
        self.create_subscription(WheelVoltages, "wheel_voltage_cmd", self._on_command, 10)
        self.create_subscription(Bool, "estop", self._on_estop_topic, 10)
        self.create_service(Trigger, "~/estop", self._srv_estop)
        self.create_service(Trigger, "~/clear_estop", self._srv_clear)
        period = float(self.get_parameter("diagnostics_period_s").value)
        self.create_timer(period, self._publish_diagnostics)

    # -- lifecycle -------------------------------------------------------------
    def on_configure(self, state):
        """Build the configuration, open the backend, write 0 V."""
        values = {p.name: self.get_parameter(p.name).value for p in PARAMETERS}
        try:
            self.cfg = build(values)
        except OmniPolarError as e:
            self.get_logger().error(f"bad parameters: {e}")
            return FAILURE
        self.backend = make_backend(self.cfg)
        try:
            self.backend.open()
        except BackendError as e:
            self.get_logger().error(f"cannot open the {self.cfg.backend.value} backend: {e}")
            self.backend = None
            return FAILURE
        self.gate = CommandGate(self.cfg.safety, self.cfg.stage)
        if self._estopped:
            self.gate.estop()
        self.decoder = EncoderDecoder(self.cfg.encoder)
        path = self.get_parameter("write_log_path").value
        self._log = open(path, "a", buffering=1) if path else None  # noqa: SIM115
        if self.cfg.backend is BackendKind.SIM and self.pub_pose is None:
            self.pub_pose = self.create_publisher(self._Odometry, "sim/true_pose", 10)
        self._fault_text = ""
        return OK if self._write_zero() else FAILURE

    def on_activate(self, state):
        """Take the current counts as zero and start the loop."""
        try:
            self.decoder.reset(self.backend.read_counts())
        except BackendError as e:
            self.get_logger().error(f"backend failed at activation: {e}")
            return FAILURE
        self._stats["cycles"] = 0
        self._last_t = None
        self.gate.set_active(True)
        self._timer = self.create_timer(1.0 / self.cfg.rate_hz, self._cycle)
        self.get_logger().info(
            f"active: {self.cfg.backend.value} backend at {self.cfg.rate_hz} Hz")
        return OK

    def on_deactivate(self, state):
        """Stop the loop and write 0 V; ERROR if a fault brought us here."""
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

    # -- helpers ---------------------------------------------------------------
    def _stop_loop(self):
        if self.gate is not None:
            self.gate.set_active(False)
        if self._timer is not None:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = None

    def _write(self, cmd):
        self.backend.write_outputs(cmd)
        if self._log is not None:
            self._log.write(f"{time.time():.6f} {' '.join(map(str, cmd.codes))} "
                            f"{' '.join(f'{v:.6f}' for v in cmd.volts)}\n")

    def _write_zero(self):
        """Write 0 V; return False (and log) if the backend refuses."""
        if self.backend is None or self.cfg is None:
            return True
        try:
            self._write(self.cfg.stage.zero())
            return True
        except Exception as e:  # the last line of defence: never raise from here
            self.get_logger().error(f"could not write 0 V: {e}")
            return False

    def _release(self):
        self._write_zero()
        if self.backend is not None:
            try:
                self.backend.close()
            except Exception as e:
                self.get_logger().error(f"closing the backend: {e}")
            self.backend = None
        if self._log is not None:
            self._log.close()
            self._log = None

    def stop_outputs(self):
        """Write 0 V and release the device (called on the way out of main)."""
        self._stop_loop()
        self._release()

    def _fault(self, fault, text):
        self._fault_text = text
        self.get_logger().error(f"fault: {text}: 0 V, error state")
        if self.gate is not None:
            self.gate.latch_fault(fault)
        self._write_zero()
        self.trigger_deactivate()  # on_deactivate returns ERROR -> on_error

    # -- the loop ----------------------------------------------------------------
    def _cycle(self):
        if self.gate is None or not self.gate.active:
            return
        try:
            self._cycle_inner()
        except BackendError as e:
            self._stats["backend_errors"] += 1
            self._fault(Fault.BACKEND, f"backend error: {e}")
        except Exception as e:  # a bug must still stop the motors
            self._fault(Fault.BACKEND, f"exception in the loop: {e!r}")

    def _cycle_inner(self):
        now = time.monotonic()
        period = 1.0 / self.cfg.rate_hz
        dt = period if self._last_t is None else now - self._last_t
        self._last_t = now
        extra = Fault.NONE
        if dt > 2.0 * period:  # started later than one whole period
            self._stats["overruns"] += 1
            extra |= Fault.OVERRUN
        raw = self.backend.read_counts()
        stamp = self.get_clock().now()
        reading = self.decoder.update(raw, dt)
        if reading.faults & EncoderFault.JUMP:
            self._stats["jumps"] += 1
            extra |= Fault.COUNTER_JUMP
        frozen = self.gate.check_frozen(reading.delta)
        out = self.gate.step(now, dt)
        self._write(out.command)
        self._stats["cycles"] += 1
        msg = self._WheelState()
        msg.header.stamp = stamp.to_msg()
        msg.header.frame_id = self.get_parameter("frame_id").value
        msg.cycle = self._stats["cycles"]
        msg.raw_counts = [int(x) for x in reading.raw]
        msg.counts = [int(x) for x in reading.counts]
        msg.angle = [float(x) for x in reading.angle]
        msg.velocity = [float(x) for x in reading.velocity]
        msg.applied_voltage = [float(x) for x in out.command.volts]
        msg.faults = int(out.faults | extra)
        self.pub_state.publish(msg)
        if self.pub_pose is not None:
            self._publish_true_pose(stamp)
        if frozen.any():
            wheels = [i + 1 for i in range(3) if frozen[i]]
            self._fault(Fault.COUNTER_FROZEN, f"counter frozen on wheel(s) {wheels}")

    def _publish_true_pose(self, stamp):
        pose = self.backend.true_pose()
        if pose is None:
            return
        x, y, th = pose
        m = self._Odometry()
        m.header.stamp = stamp.to_msg()
        m.header.frame_id = "odom"
        m.child_frame_id = "base_link"
        m.pose.pose.position.x = x
        m.pose.pose.position.y = y
        m.pose.pose.orientation.z = math.sin(th / 2.0)
        m.pose.pose.orientation.w = math.cos(th / 2.0)
        v = getattr(self.backend, "body_velocity", None)
        if v is not None:  # world-frame rates -> base_link twist
            c, s = math.cos(th), math.sin(th)
            m.twist.twist.linear.x = c * v[0] + s * v[1]
            m.twist.twist.linear.y = -s * v[0] + c * v[1]
            m.twist.twist.angular.z = float(v[2])
        self.pub_pose.publish(m)

    # -- inputs ------------------------------------------------------------------
    def _on_command(self, msg):
        if self.gate is None:
            return
        age = None
        st = msg.header.stamp
        if self.get_parameter("check_command_stamp").value and (st.sec or st.nanosec):
            age = (self.get_clock().now() - Time.from_msg(st)).nanoseconds * 1e-9
        self.gate.submit(list(msg.voltage), time.monotonic(), age)

    def _engage_estop(self):
        self._estopped = True
        if self.gate is not None:
            self.gate.estop()
            self._write_zero()  # now, not at the next cycle

    def _on_estop_topic(self, msg):
        if msg.data:
            self._engage_estop()

    def _srv_estop(self, request, response):
        self._engage_estop()
        self.get_logger().warning("e-stop latched")
        response.success = True
        response.message = "e-stop latched: 0 V, commands ignored until ~/clear_estop"
        return response

    def _srv_clear(self, request, response):
        self._estopped = False
        if self.gate is not None:
            self.gate.clear_estop()
        response.success = True
        response.message = "e-stop cleared; 0 V until a new command"
        return response

    # -- diagnostics ---------------------------------------------------------------
    def _publish_diagnostics(self):
        from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

        t0, c0 = self._window
        now, c = time.monotonic(), self._stats["cycles"]
        if now > t0 and c >= c0:
            self._rate = (c - c0) / (now - t0)
        self._window = (now, c)
        st = DiagnosticStatus()
        st.name = "hardware_node: hardware"
        st.hardware_id = self.cfg.backend.value if self.cfg else "none"
        level, text = DiagnosticStatus.OK, "ok"
        vals = {"state": self._state_machine.current_state[1],
                "rate_hz_target": f"{self.cfg.rate_hz if self.cfg else 0.0:.1f}",
                "rate_hz_achieved": f"{self._rate:.1f}", "estop": str(self._estopped)}
        vals.update({k: str(v) for k, v in self._stats.items()})
        if self.gate is not None:
            vals.update({k: str(v) for k, v in self.gate.counts.items()})
            vals["latched_faults"] = str(self.gate.latched)
            if self.gate.latched:
                level, text = DiagnosticStatus.ERROR, self._fault_text or "fault latched"
        if self._fault_text and level == DiagnosticStatus.OK:
            level, text = DiagnosticStatus.ERROR, self._fault_text
        if self.backend is not None:
            h = self.backend.health()
            vals["backend_status"] = h.status.value
            vals["backend_message"] = h.message
            vals["backend_errors"] = str(h.errors)
            vals.update({f"backend_{k}": v for k, v in (h.details or {}).items()})
        if level == DiagnosticStatus.OK and self._estopped:
            level, text = DiagnosticStatus.WARN, "e-stop latched"
        st.level, st.message = level, text
        st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
        arr = self._DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [st]
        self.pub_diag.publish(arr)


def main(args=None):
    """Run the node; return the process exit code (0, or 1 after a fault)."""
    stop = init(args)
    node = None
    code = 0
    try:
        node = HardwareNode()
        if node.auto_activate:
            if node.trigger_configure() != OK or node.trigger_activate() != OK:
                node.exit_code = 1  # standalone and not running: say so
        executor = SingleThreadedExecutor()
        executor.add_node(node)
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
            node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
