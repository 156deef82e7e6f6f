"""Helpers for tests that run real ROS 2 processes from the install space.

Every child gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain
the test asks for, runs in its own session (so a group signal reaches all of
it, and a non-interactive shell's ignored SIGINT is not inherited), and is
killed with its group when the test ends.
"""

import contextlib
import os
import pathlib
import signal
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
INSTALL = pathlib.Path(os.environ.get("OMNI_POLAR_INSTALL", REPO / "install"))


def executable(name):
    """Return the path of ``lib/omni_polar/<name>`` in the install space."""
    return INSTALL / "omni_polar" / "lib" / "omni_polar" / name


def ros_env(domain_id, **extra):
    """Return an environment for a child on the loopback in ``domain_id``."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    env.update({k: str(v) for k, v in extra.items()})
    return env


def start(cmd, domain_id, *, log_path=None, **extra_env):
    """Start ``cmd`` (list) as a child in its own session; stdout+stderr to a file."""
    cmd = [str(c) for c in cmd]
    if cmd[0].endswith(".py") or not os.access(cmd[0], os.X_OK):
        cmd = [sys.executable, *cmd]
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL  # noqa: SIM115
    return subprocess.Popen(
        cmd, env=ros_env(domain_id, **extra_env), stdout=out, stderr=subprocess.STDOUT,
        start_new_session=True,
    )


BUSY = "while True:\n    pass\n"


def busy_loops(log_dir=None, count=2):
    """Start ``count`` busy-loop processes (one per core of a 2-core machine); return them.

    The load the graph tests and benchmarks are judged beside. Stop each with
    `stop` (``sig=signal.SIGKILL``: a busy loop ignores nothing else quicker).
    """
    # A busy loop joins no ROS graph: the domain it is given is never used.
    return [start([sys.executable, "-c", BUSY], 0,
                  log_path=os.path.join(log_dir, f"busy{i}.log") if log_dir else None)
            for i in range(count)]


def stop(proc, sig=signal.SIGINT, timeout=10.0):
    """Signal the child's group, wait, then SIGKILL what is left; return its code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    # Whatever it started in its group goes too.
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode


@contextlib.contextmanager
def graph_lock():
    """Hold the machine's graph lock while inside.

    The lock is ``$OMNI_GRAPH_LOCK``, else ``omni_graph.lock`` in the temporary
    directory: the one ``flock`` takes around graph test runs. A benchmark takes it
    per graph run, so other graphs interleave but never overlap it.
    """
    import fcntl
    import tempfile

    path = os.environ.get("OMNI_GRAPH_LOCK",
                          os.path.join(tempfile.gettempdir(), "omni_graph.lock"))
    with open(path, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


@contextlib.contextmanager
def running(*procs):
    """Context manager that stops every child on exit, even on failure."""
    try:
        yield procs
    finally:
        for p in procs:
            stop(p)


def wait_for(predicate, timeout, interval=0.02):
    """Poll ``predicate()`` until true or ``timeout`` [s]; return its last value."""
    deadline = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < deadline:
        time.sleep(interval)
        value = predicate()
    return value


def children_of(pid):
    """Return ``{pid: cmdline}`` of the direct children of ``pid`` (from /proc)."""
    out = {}
    for entry in pathlib.Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                out[int(entry.name)] = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except (OSError, ValueError, IndexError):
            continue
    return {k: v.decode(errors="replace") for k, v in out.items()}


def read_writes(path):
    """Return the hardware node's own write log: ``(wall time [s], volts)`` per DAC write.

    A line is ``time code code code volts volts volts`` (7 fields, the node's
    ``write_log_path``); a line cut short by a process killed mid-write is skipped.
    """
    rows = []
    for line in pathlib.Path(path).read_text().splitlines():
        f = line.split()
        if len(f) == 7:
            rows.append((float(f[0]), [float(v) for v in f[4:7]]))
    return rows


def alive(pid):
    """Return True while ``pid`` exists and is not a zombie."""
    try:
        stat = pathlib.Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


class Listener:
    """An in-process rclpy node on ``domain_id`` that records topics with stamps.

    ``records[topic]`` is a list of ``(receive_time_s, msg)``.
    """

    def __init__(self, domain_id, topics):
        import threading

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, qos_profile_sensor_data

        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("test_listener", context=self.context)
        self.records = {t: [] for t in topics}
        self.lock = threading.Lock()
        # Deep queues: on 2 busy cores this thread can lag for 100 ms and more; with
        # the default depths (5 for sensor data) the messages of that lag were lost
        # and a deadline judged on the first one seen looked late (seen in a soak).
        sensor = QoSProfile(depth=1000, reliability=qos_profile_sensor_data.reliability,
                            durability=qos_profile_sensor_data.durability)
        for topic, msg_type in topics.items():
            qos = sensor if topic == "wheel_states" else QoSProfile(depth=1000)
            self.node.create_subscription(
                msg_type, topic, lambda m, t=topic: self._on(t, m), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._run = True
        self._thread.start()

    def _on(self, topic, msg):
        with self.lock:
            self.records[topic].append((time.monotonic(), msg))

    def _spin(self):
        while self._run and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def wait_all(self, timeout, count=1):
        """Wait until every topic has ``count`` messages; return whether it happened.

        Discovery between a fresh participant and running nodes sometimes
        misses its first exchange and completes only at the next periodic
        announcement (about 3 s later), so a test checks this before judging.
        """
        return wait_for(lambda: all(len(r) >= count for r in self.get_all().values()), timeout)

    def get_all(self):
        """Return a copy of every topic's records."""
        with self.lock:
            return {t: list(r) for t, r in self.records.items()}

    def get(self, topic):
        """Return a copy of the records of ``topic``."""
        with self.lock:
            return list(self.records[topic])

    def close(self):
        """Stop spinning and shut the context down."""
        import rclpy

        self._run = False
        self._thread.join(2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def call_idempotent(node, srv_type, name, request, timeout=10.0, resend_s=2.0):
    """Call service ``name`` from ``node`` (spun by another thread); return the response.

    The request is sent again every ``resend_s`` [s] until ``timeout`` [s]: a
    service that has just appeared can lose the first response (its response
    writer has not matched this client's reader yet, though the request reader
    has), and waiting longer does not bring it back. Only for requests that may
    be applied twice (getting or setting parameters to the same values).
    """
    client = node.create_client(srv_type, name)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f"{name} never appeared"
        deadline = time.monotonic() + timeout
        while True:
            future = client.call_async(request)
            left = deadline - time.monotonic()
            if wait_for(future.done, max(0.0, min(resend_s, left))):
                return future.result()
            client.remove_pending_request(future)
            assert time.monotonic() < deadline, f"{name} did not answer in {timeout} s"
    finally:
        node.destroy_client(client)


def get_params(listener, node, names):
    """Return ``{name: value}`` of ``node`` over its ``get_parameters`` service."""
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import Parameter

    values = call_idempotent(listener.node, GetParameters, f"/{node}/get_parameters",
                             GetParameters.Request(names=list(names))).values
    return {n: Parameter.from_parameter_msg(ParameterMsg(name=n, value=v)).value
            for n, v in zip(names, values)}


def linked_nodes(domain_id, params_file):
    """Make the four nodes of ``bringup --single-process``, linked as it links them, active.

    In a context of their own. The hardware node's timer runs at 1 Hz: the caller
    runs its cycle (``_cycle_inner``) by hand. Returns ``(context, executor of the
    other three, hardware, odometry, trajectory, controller)``; the trajectory is
    started.
    """
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from omni_polar_control.cli.bringup_single import link_direct
    from omni_polar_control.nodes.controller_node import ControllerNode
    from omni_polar_control.nodes.odometry_node import OdometryNode
    from omni_polar_control.nodes.trajectory_node import TrajectoryNode
    from omni_polar_hw.hardware_node import OK, HardwareNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain_id,
               args=["linked", "--ros-args", "--params-file", str(params_file)])
    hw = HardwareNode(context=ctx, parameter_overrides=[Parameter("rate_hz", value=1.0)])
    odo, traj, ctl = (OdometryNode(context=ctx), TrajectoryNode(context=ctx),
                      ControllerNode(context=ctx))
    link_direct(hw, odo, ctl)
    if hw.trigger_configure() != OK or hw.trigger_activate() != OK:
        raise RuntimeError("hardware_node did not activate")
    traj.start()
    ex = SingleThreadedExecutor(context=ctx)
    for n in (odo, traj, ctl):
        ex.add_node(n)
    return ctx, ex, hw, odo, traj, ctl


def decoded(msg_type, sink):
    """Return a stand-in for a publisher's ``publish`` handing ``sink`` each message.

    The nodes publish the sample path's messages as bytes (``nodes/wire.py``):
    those are deserialized as ``msg_type``, as a subscriber would see them.
    """
    from rclpy.serialization import deserialize_message

    def publish(m):
        sink(deserialize_message(m, msg_type) if isinstance(m, bytes) else m)

    return publish
