"""Single-process bringup: the four nodes in one executor (lowest latency).

The params file applies to every node by name, as in the multi-process
graph. The hardware node's lifecycle is driven by calling its transitions
directly. On Ctrl-C, SIGTERM or ``--duration``: deactivate (0 V) first, then
destroy the nodes.
"""

import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from omni_polar_control.nodes.ros_shutdown import init, try_shutdown


def run_single(args, ros_args):
    """Run the graph in this process; return the exit code."""
    from omni_polar_control.cli.bringup_args import NODES, node_overrides
    from omni_polar_control.nodes.controller_node import ControllerNode
    from omni_polar_control.nodes.odometry_node import OdometryNode
    from omni_polar_control.nodes.trajectory_node import TrajectoryNode
    from omni_polar_hw.hardware_node import HardwareNode

    overrides = {}
    for name in NODES:
        extra = node_overrides(args, name)
        overrides[name] = [_param(extra[i + 1]) for i in range(0, len(extra), 2)]
    # Our own SIGINT and SIGTERM (ros_shutdown.init): the context must outlive
    # them so the hardware can be deactivated (0 V) before the nodes go.
    stop = init(["bringup", "--ros-args", "--params-file", str(args.params), *ros_args])
    nodes = []
    code = 0
    hw = None
    try:
        hw = HardwareNode(parameter_overrides=overrides["hardware_node"])
        nodes.append(hw)
        for cls, name in ((OdometryNode, "odometry_node"), (TrajectoryNode, "trajectory_node"),
                          (ControllerNode, "controller_node")):
            nodes.append(cls(parameter_overrides=overrides[name]))
        executor = SingleThreadedExecutor()
        for n in nodes:
            executor.add_node(n)
        hw.trigger_configure()
        hw.trigger_activate()
        nodes[2].start()
        t0 = time.monotonic()
        print("bringup: running (single process)", flush=True)
        while rclpy.ok() and not stop:
            executor.spin_once(timeout_sec=0.05)
            if args.duration and time.monotonic() - t0 >= args.duration:
                break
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
    return code


def _param(text):
    """``name:=value`` → ``rclpy.parameter.Parameter`` (YAML-typed value)."""
    import yaml
    from rclpy.parameter import Parameter

    name, _, value = text.partition(":=")
    return Parameter(name, value=yaml.safe_load(value))
