"""The hardware node's e-stop (topic and services) and its ``/diagnostics``.

A mixin of `omni_polar_hw.hardware_node.HardwareNode`, kept apart so the node
file reads as its lifecycle and its loop. The e-stop latches: 0 V at once
(not at the next cycle), commands ignored until ``~/clear_estop``, which
leaves 0 V until a new command. ``/diagnostics`` condenses the node's state
(`omni_polar_hw.hw_messages.diagnostic_status`), the sample clock's counts and
latencies included.
"""

import time

from omni_polar_hw import hw_messages


class EstopAndDiagnostics:
    """E-stop topic and services, and the diagnostics timer, of the hardware node."""

    def create_estop_and_diagnostics(self):
        """Create the ``estop`` subscription, ``~/estop``, ``~/clear_estop``, the timer."""
        from diagnostic_msgs.msg import DiagnosticArray
        from std_msgs.msg import Bool
        from std_srvs.srv import Trigger

        self._DiagnosticArray = DiagnosticArray
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_subscription(Bool, "estop", self._on_estop_topic, 10)
        self.create_service(Trigger, "~/estop", self._srv_estop)
        self.create_service(Trigger, "~/clear_estop", self._srv_clear)
        period = float(self.get_parameter("diagnostics_period_s").value)
        self.create_timer(period, self._publish_diagnostics)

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
        self._stats.measure_rate(time.monotonic())
        arr = self._DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        arr.status = [hw_messages.diagnostic_status(
            self._state_machine.current_state[1], self.cfg, self._stats, self._estopped,
            self.gate, self._fault_text, self.backend,
            self._writes.tracker if self._writes else None)]
        # /diagnostics is shared by every robot of the domain: the name says whose.
        arr.status[0].name = f"{self.get_fully_qualified_name().lstrip('/')}: hardware"
        self.pub_diag.publish(arr)
