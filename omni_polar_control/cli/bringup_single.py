"""Single-process bringup: the four nodes in one executor (lowest latency).

The params files (in order, later ones win) apply to every node by name, as
in the multi-process graph. The hardware node's lifecycle is driven by
calling its transitions directly. On Ctrl-C, SIGTERM or ``--duration``:
deactivate (0 V) first, then destroy the nodes.

The critical path is direct calls between the node objects (`link_direct`):
the hardware cycle hands its wheel state to the controller and the
odometry, the odometry its pose to the controller, the controller its
command to the hardware, all inside the hardware's timer callback; rclpy has
no intra-process transport, and each executor hop costs about 0.5 ms. The
topics are still published (monitoring, bags); the subscriptions those calls
replace are removed, so nothing is handled twice. The hardware node's
real-time options apply to the whole process.

``--record DIR`` records in a child process, the multi-process graph's
recorder with the same topics (`omni_polar_control.cli.processes.record_command`),
so the bag's writes take nothing from this process's cycle. The hardware
is activated once the recorder subscribes to every topic published here,
and stopped once the nodes are gone (the last 0 V writes are in the bag); a
recorder that dies stops the run (exit 1), as a dead child does in the
multi-process graph.
"""

import shutil
import sys
import tempfile
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.lifecycle import TransitionCallbackReturn

from omni_polar_control.cli.processes import exit_reason, record_command, spawn, stop_process
from omni_polar_control.nodes.ros_shutdown import (
    freeze_startup_objects,
    init,
    make_executor,
    try_shutdown,
)


def run_single(args, ros_args):
    """Run the graph in this process; return the exit code."""
    from omni_polar_control.cli.bringup_args import (
        NODES,
        namespaced_params,
        node_overrides,
        params_file_args,
    )
    from omni_polar_control.nodes.controller_node import ControllerNode
    from omni_polar_control.nodes.odometry_node import OdometryNode
    from omni_polar_control.nodes.trajectory_node import TrajectoryNode
    from omni_polar_hw.hardware_node import HardwareNode

    overrides = {name: [_param(item) for item in node_overrides(args, name)] for name in NODES}
    # Our own SIGINT and SIGTERM (ros_shutdown.init): the context must outlive
    # them so the hardware can be deactivated (0 V) before the nodes go.
    files, tmp = args.params, None
    if getattr(args, "namespace", ""):  # node sections under the namespace (bringup_args)
        tmp = tempfile.mkdtemp(prefix="bringup_params_")
        files = namespaced_params(args.params, args.namespace, tmp)
    stop = init(["bringup", "--ros-args", *params_file_args(files), *ros_args])
    if tmp is not None:
        shutil.rmtree(tmp, ignore_errors=True)  # rcl has read the files
    nodes = []
    code = 0
    hw = None
    recorder = None
    try:
        if args.record is not None:
            recorder = spawn(record_command(args.record, getattr(args, "namespace", ""),
                                            ros_args))
        hw = HardwareNode(parameter_overrides=overrides["hardware_node"])
        nodes.append(hw)
        for cls, name in ((OdometryNode, "odometry_node"), (TrajectoryNode, "trajectory_node"),
                          (ControllerNode, "controller_node")):
            nodes.append(cls(parameter_overrides=overrides[name]))
        link_direct(hw, nodes[1], nodes[3])
        executor = make_executor(hw.get_parameter("executor").value)
        for n in nodes:
            executor.add_node(n)
        if recorder is not None:
            _wait_for_recorder(executor, hw, recorder, stop, args.startup_timeout)
        for name, transition in (("configure", hw.trigger_configure),
                                 ("activate", hw.trigger_activate)):
            if transition() != TransitionCallbackReturn.SUCCESS:
                raise RuntimeError(f"hardware_node {name} failed (see its log above)")
        nodes[2].start()
        freeze_startup_objects()
        t0 = time.monotonic()
        print("bringup: running (single process)", flush=True)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.05)
            if args.duration and time.monotonic() - t0 >= args.duration:
                break
            if recorder is not None and recorder.poll() is not None:
                raise RuntimeError(f"the recorder died (exit code {recorder.returncode}"
                               f"{exit_reason('recorder', recorder.returncode)})")
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception as exc:  # noqa: BLE001 - any failure: motors to 0 V, then report
        print(f"bringup: {exc!r}", file=sys.stderr, flush=True)
        code = 1
    finally:
        if hw is not None:
            try:
                hw.trigger_deactivate()
            except Exception as exc:  # noqa: BLE001
                print(f"bringup: deactivate failed: {exc!r}", file=sys.stderr, flush=True)
        for n in reversed(nodes):
            n.destroy_node()
        try_shutdown()
        if recorder is not None:
            stop_process(recorder)  # SIGINT: it closes the bag
            print(f"bringup: recorded into {args.record}", flush=True)
    return code


def _wait_for_recorder(executor, node, recorder, stop, timeout):
    """Spin until the recorder subscribes to every recorded topic published here.

    Raises ``RuntimeError`` if it dies or is not there within ``timeout`` [s].
    """
    from omni_polar_control.cli.recorder import TOPICS

    def missing():
        # Only topics with a publisher: ros2 bag record subscribes once it sees one.
        return [t for t in TOPICS
                if node.count_publishers(t) > 0 and node.count_subscribers(t) == 0]

    deadline = time.monotonic() + timeout
    while not stop and (left := missing()):
        if recorder.poll() is not None:
            raise RuntimeError(f"the recorder died (exit code {recorder.returncode})")
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out after {timeout:.0f} s waiting for the recorder "
                               f"to subscribe to {', '.join(left)}")
        executor.spin_once(timeout_sec=0.05)


def link_direct(hw, odometry, controller):
    """Wire hardware → odometry → controller → hardware as direct calls (module doc).

    Sample-triggered, the pose carries its wheel state and the controller steps
    on it alone: the wheel state goes to the odometry only. Free-running, the
    controller keeps the latest wheel speeds itself, so it gets each wheel
    state first.
    """
    from omni_polar_control.core.sampling import SyncMode

    for node, sub in ((odometry, odometry.sub_wheels), (controller, controller.sub_pose),
                      (controller, controller.sub_wheels), (hw, hw.sub_cmd)):
        node.destroy_subscription(sub)
    if controller.sync is SyncMode.FREE_RUNNING:
        hw.state_sinks.append(controller.on_wheel_sample)
    hw.state_sinks.append(odometry.on_wheel_sample)
    if controller.pose_source == "fused":  # the fused pose only (none before the alignment)
        if odometry.fusion is None:
            raise RuntimeError("controller pose_source fused needs odometry fusion.enabled")
        odometry.fusion.fused_sinks.append(controller.on_pose_sample)
    else:
        odometry.pose_sinks.append(controller.on_pose_sample)
    controller.command_sinks.append(hw.on_answer)


def _param(text):
    """``name:=value`` → ``rclpy.parameter.Parameter`` (YAML-typed value)."""
    import yaml
    from rclpy.parameter import Parameter

    name, _, value = text.partition(":=")
    return Parameter(name, value=yaml.safe_load(value))
