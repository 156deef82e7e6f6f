"""The multi-process graph of `omni_polar_control.cli.bringup`: children and a monitor node."""

import shutil
import sys
import tempfile
import time

import rclpy
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger

from omni_polar_control.cli.bringup_args import child_param_args, executable, processes
from omni_polar_control.cli.processes import exit_reason, record_command, spawn, stop_process
from omni_polar_control.cli.service_calls import CallBudget, ServiceCaller
from omni_polar_control.nodes.ros_shutdown import try_shutdown
from omni_polar_msgs.msg import ControllerState, PolarPose, WheelState

STATUS_NAMES = {ControllerState.STATUS_IDLE: "idle", ControllerState.STATUS_RUNNING: "running",
                ControllerState.STATUS_HOLD_ZERO: "hold-0V",
                ControllerState.STATUS_ERROR: "error"}


class Monitor(Node):
    """Watches the graph's topics for bringup: rates, last values."""

    def __init__(self):
        super().__init__("bringup_monitor")
        self.counts = {"wheel_states": 0, "polar_pose": 0, "controller_state": 0}
        self.last_state = None
        self.last_wheels = None
        self.create_subscription(WheelState, "wheel_states", self._on_wheels,
                                 qos_profile_sensor_data)
        self.pose_sub = self.create_subscription(PolarPose, "polar_pose",
                                                 lambda m: self._count("polar_pose"), 10)
        self._pose_stamp = None  # that of the last controller_state (poses once running)
        self.create_subscription(ControllerState, "controller_state", self._on_state, 10)
        # The clients are made now, before the nodes come up: by the first call both the
        # request and the reply path are matched (a fresh client per call lost replies).
        self.caller = ServiceCaller(self, CallBudget(tries=3, timeout_s=3.0))
        self.caller.prepare([(ChangeState, "hardware_node/change_state"),
                             (GetState, "hardware_node/get_state"),
                             (Trigger, "trajectory_node/start")])

    def _count(self, name):
        self.counts[name] += 1

    def _on_wheels(self, msg):
        self.counts["wheel_states"] += 1
        self.last_wheels = msg

    def _on_state(self, msg):
        self.counts["controller_state"] += 1
        self.last_state = msg
        if self.pose_sub is None:  # running: the poses the controller stepped on
            stamp = (msg.pose_stamp.sec, msg.pose_stamp.nanosec)
            if stamp != self._pose_stamp and stamp != (0, 0):
                self.counts["polar_pose"] += 1
            self._pose_stamp = stamp

    def count_poses_from_states(self):
        """From now on count ``polar_pose`` by the poses ``controller_state`` carries.

        A ``polar_pose`` subscriber in this process woke with the controller at every
        sample, and on 2 cores that delays the command; the startup check is done.
        """
        if self.pose_sub is not None:
            self.destroy_subscription(self.pose_sub)
            self.pose_sub = None


class Graph:
    """The children, their order, and the safe stop.

    The children are `bringup_args.processes`: by default three, the odometry
    in the hardware's (`omni_polar_control.cli.hardware_process`). ``procs`` is
    keyed by executable; the one hosting ``hardware_node`` is stopped last.
    """

    def __init__(self, args, ros_args):
        self.args = args
        self.ros_args = ros_args
        self.procs = {}
        self.hosts = dict(processes(args))  # executable -> the nodes it runs
        self.hw_name = next(n for n, nodes in self.hosts.items() if "hardware_node" in nodes)
        self.monitor = None
        self.died = None
        self.t_running = None
        self._tmp = None

    # ------------------------------------------------------------------ start
    def _start_children(self):
        a = self.args
        # Namespaced params files and overrides go here (bringup_args.child_param_args).
        self._tmp = tempfile.mkdtemp(prefix="bringup_params_")
        for name, nodes in self.hosts.items():
            cmd = executable(name) + ["--ros-args", *child_param_args(a, nodes, self._tmp),
                                      *self.ros_args]
            self.procs[name] = spawn(cmd)
        if a.record is not None:
            self.procs["recorder"] = spawn(record_command(a.record, getattr(a, "namespace", ""),
                                                          self.ros_args))

    def _check_children(self):
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is not None:
                nodes = self.hosts.get(name, ())
                if nodes != (name,) and nodes:  # say which nodes went with it
                    name = f"{name} ({', '.join(nodes)})"
                self.died = (name, code)
                why = exit_reason(name, code)
                print(f"bringup: {name} died (exit code {code}{why}); stopping the graph",
                      file=sys.stderr, flush=True)
                return False
        return True

    def _spin_until(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self._check_children():
                return False
            rclpy.spin_once(self.monitor, timeout_sec=0.05)
            if predicate():
                return True
        print(f"bringup: timed out after {timeout:.0f} s waiting for {what}", file=sys.stderr,
              flush=True)
        return False

    def _lifecycle(self, transition_id, label, budget=None):
        ok, why = self.monitor.caller.transition("hardware_node", transition_id, budget)
        if not ok:
            print(f"bringup: hardware_node {label} failed: {why}", file=sys.stderr, flush=True)
        return ok

    def run(self, stop):
        """Start, supervise until stop or death; return the exit code."""
        # bringup owns SIGINT/SIGTERM (its safe stop needs a live context).
        rclpy.init(args=["bringup", "--ros-args", *self.ros_args],
                   signal_handler_options=SignalHandlerOptions.NO)
        self.monitor = Monitor()
        self._start_children()
        up = self.args.startup_timeout
        m = self.monitor
        if not self._spin_until(lambda: all(
                m.count_publishers(t) > 0 for t in ("controller_state", "reference")) and
                m.count_subscribers("wheel_voltage_cmd") > 0, up, "the nodes to come up"):
            return 1
        if not (self._lifecycle(Transition.TRANSITION_CONFIGURE, "configure")
                and self._lifecycle(Transition.TRANSITION_ACTIVATE, "activate")):
            return 1
        if not self._spin_until(lambda: m.counts["wheel_states"] > 0 and
                                m.counts["polar_pose"] > 0, up, "wheel_states and polar_pose"):
            return 1
        # ~/start is idempotent (a second start while running changes nothing): retrying
        # after a lost reply is safe.
        res, why = m.caller.call(Trigger, "trajectory_node/start", Trigger.Request())
        if res is None or not res.success:
            why = why or f"it answered: {res.message}"
            print(f"bringup: trajectory_node/start failed: {why}", file=sys.stderr, flush=True)
            return 1
        self.t_running = time.monotonic()
        where = f" in /{self.args.namespace}" if getattr(self.args, "namespace", "") else ""
        print(f"bringup: running{where} ({'sim' if self.args.sim else 'hardware'}; "
              f"params {' '.join(str(p) for p in self.args.params)})", flush=True)
        return self._supervise(stop)

    def _supervise(self, stop):
        a = self.args
        if not a.status_period:
            # No status lines: stop listening, so the monitor takes no CPU from the nodes'
            # sample path (on 2 cores every process that wakes per sample delays it).
            for sub in list(self.monitor.subscriptions):
                self.monitor.destroy_subscription(sub)
        else:
            self.monitor.count_poses_from_states()
        next_status = time.monotonic() + a.status_period
        last_counts = dict(self.monitor.counts)
        last_t = time.monotonic()
        while not stop:
            if not self._check_children():
                return 1
            rclpy.spin_once(self.monitor, timeout_sec=0.05)
            now = time.monotonic()
            if a.duration and now - self.t_running >= a.duration:
                break
            if a.status_period and now >= next_status:
                print(self._status_line(last_counts, now - last_t), flush=True)
                last_counts, last_t = dict(self.monitor.counts), now
                next_status = now + a.status_period
        return 0

    def _status_line(self, last, dt):
        m = self.monitor
        rates = " ".join(f"{k}={(m.counts[k] - last[k]) / dt:.0f}Hz" for k in m.counts)
        s = m.last_state
        tail = ""
        if s is not None:
            est = " ".join(f"{n}={v:.3f}" for n, v in zip(s.estimate_names, s.estimate_values))
            e = s.pose_error
            tail = (f" {STATUS_NAMES.get(s.status, s.status)} e_r={e[0] * 1000:+.1f}mm "
                    f"e_phi={e[1]:+.4f}rad e_theta={e[2]:+.4f}rad "
                    f"U=[{', '.join(f'{v:+.1f}' for v in s.voltage)}]V {est}"
                    f" overruns={s.overruns}")
        return f"bringup: t={time.monotonic() - self.t_running:.0f}s {rates}{tail}"

    # ------------------------------------------------------------------- stop
    def shutdown(self):
        """Safe order: 0 V first (deactivate), then the others, hardware last.

        The hardware's process goes last with whatever it hosts (the odometry,
        by default): nothing downstream of it is left running without it.
        """
        hw = self.procs.get(self.hw_name)
        if self.monitor is not None and hw is not None and hw.poll() is None:
            # Two tries of 2 s: the stop must not hang, and the hardware's own command
            # timeout gives 0 V anyway when the controller goes.
            self._lifecycle(Transition.TRANSITION_DEACTIVATE, "deactivate",
                            CallBudget(tries=2, timeout_s=2.0, ready_timeout_s=2.0))
        for name in ("controller_node", "trajectory_node", "odometry_node", "recorder"):
            if name in self.procs and name != self.hw_name:
                stop_process(self.procs[name])
        if hw is not None:
            stop_process(hw)
        if self.monitor is not None:
            self.monitor.destroy_node()
        if self._tmp is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
        try_shutdown()
        if self.died is not None:
            print(f"bringup: stopped after {self.died[0]} died", file=sys.stderr, flush=True)

