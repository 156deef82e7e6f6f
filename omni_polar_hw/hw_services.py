"""The hardware node's e-stop (topic and services), ``/diagnostics`` and ``joint_states``.

A mixin of `omni_polar_hw.hardware_node.HardwareNode`, kept apart so the node
file reads as its lifecycle and its loop. The e-stop latches: 0 V at once
(not at the next cycle), commands ignored until ``~/clear_estop``, which
leaves 0 V until a new command. ``estop`` (std_msgs/Bool, True latches) is the
command input; ``estop_state`` (std_msgs/Bool, transient-local: a late
subscriber gets the last one) says whether it is latched, published at start
and at each change. ``/diagnostics`` condenses the node's state
(`omni_polar_hw.hw_messages.diagnostic_status`), the sample clock's counts and
latencies included. ``joint_states`` (sensor_msgs/JointState: wheel angle
[rad], speed [rad/s] and the voltage held over the reading [V] as effort,
joints ``wheel_1..3``) goes out every k-th cycle (``joint_states_rate_hz``,
0: none), as monitoring: after the cycle's answer is written.
"""

import time

from omni_polar_control.nodes import conversions_view
from omni_polar_hw import hw_messages


class EstopAndDiagnostics:
    """E-stop topic, state and services, the diagnostics timer and joint states."""

    def create_estop_and_diagnostics(self):
        """Create ``estop``, ``estop_state``, ``joint_states``, the services and the timer."""
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from sensor_msgs.msg import JointState
        from std_msgs.msg import Bool
        from std_srvs.srv import Trigger

        self._DiagnosticArray = DiagnosticArray
        self._Bool, self._JointState = Bool, JointState
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_estop_state = self.create_publisher(Bool, "estop_state", latched)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self._joint_every = 0  # publish joint_states every this many cycles (0: none)
        self._publish_estop_state()
        self.create_subscription(Bool, "estop", self._on_estop_topic, 10)
        self.create_service(Trigger, "~/estop", self._srv_estop)
        self.create_service(Trigger, "~/clear_estop", self._srv_clear)
        period = float(self.get_parameter("diagnostics_period_s").value)
        self.create_timer(period, self._publish_diagnostics)

    def _publish_estop_state(self):
        self.pub_estop_state.publish(self._Bool(data=bool(self._estopped)))

    def configure_joint_states(self):
        """Set the ``joint_states`` decimation from ``joint_states_rate_hz`` (at configure)."""
        rate = float(self.get_parameter("joint_states_rate_hz").value)
        self._joint_every = 0 if rate <= 0.0 else max(1, round(self.cfg.rate_hz / rate))

    def joint_states_due(self, cycle):
        """Return whether cycle number ``cycle`` publishes ``joint_states``."""
        return self._joint_every > 0 and cycle % self._joint_every == 0

    def publish_joint_states(self, stamp, reading, command):
        """Publish ``joint_states`` of one reading and the voltage held over it."""
        self.pub_joints.publish(conversions_view.fill_joint_state(
            self._JointState(), stamp, self._frame, reading.angle, reading.velocity,
            command.volts if command is not None else (0.0, 0.0, 0.0)))

    def _engage_estop(self):
        changed, self._estopped = not self._estopped, True
        if self.gate is not None:
            self.gate.estop()
            self._write_zero()  # now, not at the next cycle
        if changed:
            self._publish_estop_state()  # after the write: 0 V goes first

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
        changed, self._estopped = self._estopped, False
        if changed:
            self._publish_estop_state()
        if self.gate is not None:
            self.gate.clear_estop()
        response.success = True
        response.message = "e-stop cleared; 0 V until a new command"
        return response

    # -- diagnostics ---------------------------------------------------------------
    def _publish_diagnostics(self):
        self._stats.measure_rate(time.monotonic())
        arr = self._DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [hw_messages.diagnostic_status(
            self._state_machine.current_state[1], self.cfg, self._stats, self._estopped,
            self.gate, self._fault_text, self.backend,
            self._writes.tracker if self._writes else None, self._reconnect)]
        # /diagnostics is shared by every robot of the domain: the name says whose.
        arr.status[0].name = f"{self.get_fully_qualified_name().lstrip('/')}: hardware"
        self.pub_diag.publish(arr)
