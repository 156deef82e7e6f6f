"""Recovery after a hold, on the four-node graph (sim backend, robot ellipse).

Shared by ``benchmarks/bench_recovery.py`` (5 s holds) and
``test/test_graph_hold.py`` (short holds). Cases:

estop
    ``hardware_node/estop``, hold, ``hardware_node/clear_estop``, then
    ``trajectory_node/start`` (the default ``resume_after_estop`` waits for it).
controller
    SIGSTOP of the controller process, hold, SIGCONT.
trajectory
    SIGSTOP of the trajectory process, hold, SIGCONT.

Each case returns a dict: ``path_speed`` (the reference's largest Cartesian
speed over the 3 s before the fault and from the release to 3 s after the
resume [m/s]: the ellipse's path speed varies 0.042-0.060 m/s, and a fault on
its slow part resumes toward its fast one), ``peak_speed`` (the robot's true
speed, ``sim/true_pose`` differenced over 50 ms, largest from the release to
3 s after the resume [m/s]), ``peak_u`` (largest |U| commanded in that
window [V]), ``estimate_change`` (largest relative change of any estimate across the
hold: its value at the last law step before the hold began against the first
one once the controller drives again), ``estimate_drift`` (the same over the 3 s before
the fault, for comparison: the adaptation at work),
``back_s`` (from the resume to the first moment the position error
``hypot(e_r, r e_phi)`` stays under 2 mm for 0.5 s with the soft start over
[s]; None if not within the window) and ``base_error`` (largest position error
over the 3 s before the fault [m]).
"""

import math
import os
import signal
import time

REPO_PARAMS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                           "config", "sim.yaml")
NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")
CASES = ("estop", "controller", "trajectory")
WITHIN = 0.002


def _stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def node_commands(params):
    """Yield ``(name, command)`` of each of `NODES` on `REPO_PARAMS`.

    ``params``: node -> ``["name:=value", ...]`` beside the file; the hardware
    node activates itself.
    """
    from rosproc import executable

    for name in NODES:
        given = (["auto_activate:=true"] if name == "hardware_node" else []) \
            + list(params.get(name, ()))
        extra = [a for p in given for a in ("-p", p)]
        yield name, [executable(name), "--ros-args", "--params-file", REPO_PARAMS, *extra]


def continue_all(procs):
    """SIGCONT each of ``procs`` (a stopped process would not stop on its signal)."""
    for p in procs:
        try:
            os.kill(p.pid, signal.SIGCONT)
        except OSError:
            pass


class RecoveryGraph:
    """The four nodes as processes on ``domain`` and a listener; use as a context manager."""

    def __init__(self, domain, log_dir, params=None):
        self.domain = domain
        self.log_dir = log_dir
        self.params = params or {}   # node -> ["name:=value", ...] beside the params file
        self.procs = {}
        self.listener = None
        self.clients = {}

    def __enter__(self):
        from nav_msgs.msg import Odometry
        from std_srvs.srv import Trigger

        from omni_polar_msgs.msg import ControllerState, PolarReference, WheelVoltages
        from rosproc import Listener, start

        for name, cmd in node_commands(self.params):
            self.procs[name] = start(cmd, self.domain,
                                     log_path=os.path.join(self.log_dir, f"{name}.log"))
        self.listener = Listener(self.domain, {
            "sim/true_pose": Odometry, "reference": PolarReference,
            "controller_state": ControllerState, "wheel_voltage_cmd": WheelVoltages})
        # Service calls from a node of their own, spun here: calls made on the
        # listener's node (spun by its thread) left that thread stuck.
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self._ctx = rclpy.Context()
        rclpy.init(context=self._ctx, domain_id=self.domain)
        self._caller = rclpy.create_node("recovery_caller", context=self._ctx)
        self._exec = SingleThreadedExecutor(context=self._ctx)
        self._exec.add_node(self._caller)
        for srv in ("hardware_node/estop", "hardware_node/clear_estop",
                    "trajectory_node/start"):
            self.clients[srv] = self._caller.create_client(Trigger, srv)
        return self

    def __exit__(self, *exc):
        from rosproc import stop

        continue_all(self.procs.values())
        if self.listener is not None:
            self.listener.close()
        if getattr(self, "_caller", None) is not None:
            import rclpy

            self._caller.destroy_node()
            rclpy.try_shutdown(context=self._ctx)
        for p in self.procs.values():
            stop(p)

    def call(self, srv, timeout=5.0):
        """Call a Trigger service (retried once a second); return the response."""
        from std_srvs.srv import Trigger

        client = self.clients[srv]
        deadline = time.monotonic() + timeout
        while not client.service_is_ready() and time.monotonic() < deadline:
            self._exec.spin_once(timeout_sec=0.05)
        while time.monotonic() < deadline:
            future = client.call_async(Trigger.Request())
            end = min(deadline, time.monotonic() + 1.0)
            while not future.done() and time.monotonic() < end:
                self._exec.spin_once(timeout_sec=0.01)
            if future.done():
                return future.result()
            client.remove_pending_request(future)
        raise RuntimeError(f"{srv} did not answer within {timeout} s")

    def wait_tracking(self, timeout=40.0, settle=4.0):
        """Wait until the controller has tracked within 2 mm, no hold, for ``settle`` s."""
        from omni_polar_msgs.msg import ControllerState
        from rosproc import wait_for

        def ok():
            recs = self.listener.get("controller_state")
            if not recs or time.monotonic() - recs[-1][0] > 0.5:
                return False
            t_end = recs[-1][0]
            window = [m for t, m in recs if t > t_end - settle]
            # Settled: driving, the soft start over, the error under 2 mm.
            return recs[0][0] < t_end - settle and all(
                m.status == ControllerState.STATUS_RUNNING
                and not m.flags & ControllerState.FLAG_SOFT_START
                and math.hypot(m.pose_error[0], 0.2 * m.pose_error[1]) < WITHIN
                for m in window)
        return wait_for(ok, timeout)

    def run_case(self, case, hold_s, window_s=10.0, start_delay_s=0.5):
        """Run one case (see the module doc); return its figures."""
        t_fault = time.monotonic()
        if case == "estop":
            self.call("hardware_node/estop")
            time.sleep(hold_s)
            t_release = time.monotonic()
            self.call("hardware_node/clear_estop")
            time.sleep(start_delay_s)
            t_resume = time.monotonic()
            self.call("trajectory_node/start")
        else:
            pid = self.procs[f"{case}_node"].pid
            os.kill(pid, signal.SIGSTOP)
            time.sleep(hold_s)
            os.kill(pid, signal.SIGCONT)
            t_release = t_resume = time.monotonic()
        time.sleep(window_s)
        return figures(self.listener.get_all(), t_fault, t_release, t_resume, window_s)


def _rel(values, ref):
    return max(abs(v - r) / max(abs(r), 1e-9) for v, r in zip(values, ref))


def figures(recs, t_fault, t_release, t_resume, window_s):
    """Return the figures of one case from the listener's records (see the module doc)."""
    from omni_polar_msgs.msg import ControllerState

    refs = [m for t, m in recs["reference"] if t_fault - 3.0 <= t < t_fault]
    resumed = [m for t, m in recs["reference"] if t_release <= t <= t_resume + 3.0]
    path_speed = max((math.hypot(m.z_d_dot[0], m.z_d[0] * m.z_d_dot[1])
                      for m in refs + resumed), default=math.nan)
    poses = [(t, _stamp(m), m.pose.pose.position.x, m.pose.pose.position.y)
             for t, m in recs["sim/true_pose"]]
    peak_speed = 0.0
    for a, b in zip(poses, poses[5:]):
        if t_release <= b[0] <= t_resume + 3.0 and b[1] > a[1]:
            peak_speed = max(peak_speed, math.hypot(b[2] - a[2], b[3] - a[3]) / (b[1] - a[1]))
    peak_u = max((max(abs(v) for v in m.voltage) for t, m in recs["wheel_voltage_cmd"]
                  if t_release <= t <= t_resume + 3.0), default=0.0)
    states = recs["controller_state"]
    # The estimates must be frozen through the hold: judge them from the last law step before
    # the controller entered its hold (a stopped trajectory node is noticed only after
    # input_timeout_s, and the law adapts in those cycles), or before the fault if no hold
    # state was published (a stopped controller publishes nothing).
    held = [t for t, m in states if t >= t_fault and m.status == ControllerState.STATUS_HOLD_ZERO]
    t_hold = held[0] if held else t_fault
    before = [m for t, m in states if t < t_hold and m.estimate_values
              and m.status == ControllerState.STATUS_RUNNING]
    change = drift = math.nan
    first = [m for t, m in states if t >= t_release and m.estimate_values
             and m.status == ControllerState.STATUS_RUNNING]
    early = [m for t, m in states if t_fault - 3.0 <= t and m.estimate_values]
    if before and first:
        change = _rel(first[0].estimate_values, before[-1].estimate_values)
        drift = _rel(before[-1].estimate_values, early[0].estimate_values)
    r_ref = refs[-1].z_d[0] if refs else 0.2

    def err(m):
        return math.hypot(m.pose_error[0], r_ref * m.pose_error[1])

    base = max((err(m) for t, m in states if t_fault - 3.0 <= t < t_fault
                and m.status == ControllerState.STATUS_RUNNING), default=math.nan)
    after = [(t, m) for t, m in states if t_resume <= t <= t_resume + window_s]
    back = None
    good_since = None
    for t, m in after:
        good = m.status == ControllerState.STATUS_RUNNING and err(m) < WITHIN \
            and not m.flags & ControllerState.FLAG_SOFT_START
        if not good:
            good_since = None
        elif good_since is None:
            good_since = t
        elif t - good_since >= 0.5:
            back = good_since - t_resume
            break
    holds = sorted({m.hold_reason for t, m in states if t_fault <= t <= t_resume
                    and m.status == ControllerState.STATUS_HOLD_ZERO})
    return dict(path_speed=path_speed, peak_speed=peak_speed, peak_u=peak_u,
                estimate_change=change, estimate_drift=drift, back_s=back, base_error=base,
                hold_reasons=holds)
