"""hardware_node over real DDS (sim backend): timeout, SIGKILLed commander, e-stop, SIGTERM, flood.

The node runs as a child process; this test records ``wheel_states`` in-process.
Timing is judged by the node's own stamps (when it read the counters) against
the wall time of the event, with a margin for 5-15 ms machine stalls.
"""

import math
import os
import signal
import sys
import threading
import time

import pytest

from omni_polar_msgs.msg import WheelState, WheelVoltages
from rosproc import REPO, Listener, call_idempotent, start, stop, wait_for

DOMAIN = 61
pytestmark = pytest.mark.graph
TIMEOUT, PERIOD, MARGIN = 0.2, 0.01, 0.05
ZERO_CODES = ["8192", "8192", "8192"]

COMMANDER = """
import sys, time, rclpy
from omni_polar_msgs.msg import WheelVoltages
rclpy.init()
n = rclpy.create_node('commander')
p = n.create_publisher(WheelVoltages, 'wheel_voltage_cmd', 10)
while True:
    m = WheelVoltages(voltage=[6.0, 6.0, 6.0])
    m.header.stamp = n.get_clock().now().to_msg()
    p.publish(m)
    time.sleep(0.02)
"""


def stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def start_node(tmp_path, name, *extra):
    log = tmp_path / f"{name}.writes"
    cmd = [sys.executable, "-m", "omni_polar_hw.hardware_node", "--ros-args",
           "--params-file", str(REPO / "config" / "sim.yaml"),
           "-p", f"write_log_path:={log}", "-p", f"command_timeout_s:={TIMEOUT}", *extra]
    proc = start(cmd, DOMAIN, log_path=tmp_path / f"{name}.log",
                 PYTHONPATH=f"{REPO}:{os.environ.get('PYTHONPATH', '')}")
    return proc, log


@pytest.fixture(scope="module")
def listener():
    from nav_msgs.msg import Odometry

    lis = Listener(DOMAIN, {"wheel_states": WheelState, "sim/true_pose": Odometry})
    yield lis
    lis.close()


class Commander:
    """Publish a command at 50 Hz from this process until stopped."""

    def __init__(self, node, volts=(6.0, 6.0, 6.0)):
        self.pub = node.create_publisher(WheelVoltages, "wheel_voltage_cmd", 10)
        self.node, self.volts, self.run, self.last = node, list(volts), True, None
        self.t = threading.Thread(target=self._loop, daemon=True)
        self.t.start()

    def _loop(self):
        while self.run:
            m = WheelVoltages(voltage=self.volts)
            m.header.stamp = self.node.get_clock().now().to_msg()
            self.pub.publish(m)
            self.last = time.time()
            time.sleep(0.02)

    def stop(self):
        self.run = False
        self.t.join()
        return self.last


def states_after(listener, t0):
    return [m for _, m in listener.get("wheel_states") if stamp_s(m) > t0]


def moving(m):
    return any(abs(v) > 1.0 for v in m.applied_voltage)


def zero(m):
    return all(v == 0.0 for v in m.applied_voltage)


def wait_states(listener, t0, pred, timeout=15.0):
    return wait_for(lambda: any(pred(m) for m in states_after(listener, t0)), timeout)


def test_command_timeout_gives_zero_within_one_cycle(listener, tmp_path):
    proc, _ = start_node(tmp_path, "timeout")
    try:
        t0 = time.time()
        assert wait_states(listener, t0, lambda m: True, 20.0), "node publishes nothing"
        cmd = Commander(listener.node)
        assert wait_states(listener, t0, moving)
        time.sleep(0.3)
        last = cmd.stop()
        assert wait_states(listener, last, zero)
        after = states_after(listener, last)
        first_zero = next(m for m in after if zero(m))
        # 0 V no later than timeout + one cycle after the last command (plus stall margin),
        # and flagged as a timeout (bit 8).
        assert stamp_s(first_zero) - last <= TIMEOUT + PERIOD + MARGIN
        assert first_zero.faults & WheelState.FAULT_COMMAND_TIMEOUT
        # Until the timeout the last command held (it is the timeout, not something else).
        held = [m for m in after if stamp_s(m) < last + TIMEOUT - MARGIN]
        assert held and all(moving(m) for m in held)
        cycles = [m.cycle for m in after]
        assert cycles == sorted(cycles)
        # Equal voltages turn the simulated robot on the spot: its true heading moved.
        poses = [m for _, m in listener.get("sim/true_pose")]
        assert poses and abs(poses[-1].pose.pose.orientation.z) > 1e-3
    finally:
        stop(proc)


def test_sigkill_of_commander_gives_zero(listener, tmp_path):
    proc, _ = start_node(tmp_path, "kill")
    cmdr = start([sys.executable, "-c", COMMANDER], DOMAIN)
    try:
        t0 = time.time()
        assert wait_states(listener, t0, moving, 15.0), "commands never applied"
        time.sleep(0.2)
        stop(cmdr, sig=signal.SIGKILL)
        killed = time.time()
        assert wait_states(listener, killed, zero)
        first_zero = next(m for m in states_after(listener, killed) if zero(m))
        assert stamp_s(first_zero) - killed <= TIMEOUT + PERIOD + MARGIN
    finally:
        stop(cmdr, sig=signal.SIGKILL)
        stop(proc)


def call(node, name, timeout=15.0):
    from std_srvs.srv import Trigger

    # estop and clear_estop: the same latch or release if a lost answer makes it resend.
    return call_idempotent(node, Trigger, name, Trigger.Request(), timeout)


def test_estop_latches_and_only_clear_releases(listener, tmp_path):
    from std_msgs.msg import Bool

    proc, _ = start_node(tmp_path, "estop")
    cmd = Commander(listener.node)
    try:
        t0 = time.time()
        assert wait_states(listener, t0, moving, 20.0)
        assert call(listener.node, "/hardware_node/estop").success
        t1 = time.time()
        time.sleep(0.5)  # commands keep coming all along
        after = [m for m in states_after(listener, t1 + MARGIN)]
        assert after and all(zero(m) and m.faults & WheelState.FAULT_ESTOP for m in after)
        assert call(listener.node, "/hardware_node/clear_estop").success
        t2 = time.time()
        assert wait_states(listener, t2, moving)
        # The topic latches it too; False does not clear it.
        pub = listener.node.create_publisher(Bool, "estop", 10)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 15.0)
        pub.publish(Bool(data=True))
        time.sleep(0.1)
        pub.publish(Bool(data=False))
        t3 = time.time()
        time.sleep(0.3)
        after = states_after(listener, t3)
        assert after and all(zero(m) for m in after)
        assert call(listener.node, "/hardware_node/clear_estop").success
        assert wait_states(listener, time.time(), moving)
    finally:
        cmd.stop()
        stop(proc)


def test_sigterm_last_write_is_zero_and_exit_code_0(listener, tmp_path):
    proc, log = start_node(tmp_path, "term")
    cmd = Commander(listener.node)
    try:
        assert wait_states(listener, time.time(), moving, 20.0)
        rc = stop(proc, sig=signal.SIGTERM)
    finally:
        cmd.stop()
        stop(proc)
    assert rc == 0, (tmp_path / "term.log").read_text()
    lines = log.read_text().splitlines()
    assert any(line.split()[1:4] != ZERO_CODES for line in lines)  # it did drive
    assert lines[-1].split()[1:4] == ZERO_CODES
    assert [float(v) for v in lines[-1].split()[4:]] == [0.0, 0.0, 0.0]


def test_flood_of_bad_commands_over_dds(listener, tmp_path):
    proc, log = start_node(tmp_path, "flood")
    try:
        t0 = time.time()
        assert wait_states(listener, t0, lambda m: True, 20.0)
        pub = listener.node.create_publisher(WheelVoltages, "wheel_voltage_cmd", 100)
        assert wait_for(lambda: pub.get_subscription_count() > 0, 15.0)
        bad = [[math.nan, 0.0, 0.0], [math.inf] * 3, [1.0, 2.0], [], [1e308, -1e308, 1e308],
               [0.0] * 7, [-math.inf, 5.0, 5.0], [1e300, 1e300, -1e300]]
        for i in range(3000):
            pub.publish(WheelVoltages(voltage=bad[i % len(bad)]))
            if i % 200 == 0:
                time.sleep(0.005)
        time.sleep(0.3)
        assert proc.poll() is None  # still running
    finally:
        stop(proc)
    states = states_after(listener, t0)
    assert states
    for m in states:
        assert all(math.isfinite(v) and abs(v) <= 24.0 for v in m.applied_voltage)
    codes = [int(c) for line in log.read_text().splitlines() for c in line.split()[1:4]]
    assert codes and all(0 <= c <= 16383 for c in codes)
    # Huge finite commands are clamped, the rest refused: some cycle saw a refusal.
    assert any(m.faults & WheelState.FAULT_COMMAND_INVALID for m in states)


def test_bad_parameter_changes_refused_with_the_reason(listener, tmp_path):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    proc, _ = start_node(tmp_path, "params")
    cli = listener.node.create_client(SetParameters, "/hardware_node/set_parameters")
    try:
        assert cli.wait_for_service(timeout_sec=15.0)

        def set_param(name, value):
            if isinstance(value, str):
                v = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
            else:
                v = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
            req = SetParameters.Request(parameters=[Parameter(name=name, value=v)])
            return call_idempotent(listener.node, SetParameters,
                                   "/hardware_node/set_parameters", req).results[0]

        # Ranges: rclpy's own check from the descriptor, naming parameter and value.
        res = set_param("command_timeout_s", math.nan)
        assert not res.successful and "command_timeout_s" in res.reason and "nan" in res.reason
        res = set_param("rate_hz", 5000.0)
        assert not res.successful and "rate_hz" in res.reason and "5000" in res.reason
        # Choices: the table's check (before this node had one, 'can' was accepted).
        res = set_param("output.mode", "can")
        assert not res.successful
        assert res.reason == "output.mode must be one of bipolar, magnitude_direction, got 'can'"
        # The backend decides which rows the node declares: fixed once it started.
        res = set_param("backend", "pio")
        assert not res.successful and "backend" in res.reason
        assert set_param("command_timeout_s", 0.3).successful  # a good one goes through
        assert proc.poll() is None
    finally:
        listener.node.destroy_client(cli)
        stop(proc)
