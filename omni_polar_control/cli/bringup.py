"""bringup: start the robot's four nodes without ``ros2 launch``, and stop them safely.

Three processes (`omni_polar_control.cli.bringup_args.PROCESSES`):
``hardware_odometry`` (hardware_node and odometry_node, the odometry fed by a
direct call: `omni_polar_control.cli.hardware_process`), trajectory_node,
controller_node; ``--separate-odometry`` gives odometry_node a process of its
own (four). Order: the hardware's process (configured, motors at 0 V) →
trajectory_node → controller_node → (recorder) → wait until every node is
up → activate the hardware → wait until wheel_states, polar_pose and
controller_state flow → start the reference. A one-line status is printed
every ``--status-period`` seconds.

Stop (Ctrl-C, SIGTERM, ``--duration`` elapsed, or a child dying): the
hardware is deactivated first (0 V at once, bypassing the slew limit), then
controller, trajectory (odometry, when apart) and the recorder get SIGINT,
the hardware's process (with the odometry it hosts) last; anything still
alive after a grace period is killed with its process group. If a child
died, bringup names it (and the nodes it hosted) and exits 1.
If bringup itself dies without that stop (SIGKILL), the kernel sends each
child SIGTERM (a parent-death signal, `omni_polar_control.cli.processes`):
the hardware writes 0 V and the recorder closes its bag, as on their own
SIGTERM.

``--single-process`` runs all four nodes in one executor in this process
(lowest latency; no DDS hop between processes). ``--namespace NAME`` runs
the graph under ``/NAME`` with frame ids ``NAME/odom`` and ``NAME/base_link``
(several robots in one domain; `omni_polar_control.cli.bringup_args`).
"""

import sys

from omni_polar_control.cli.bringup_args import parse_args


def main(argv=None):
    """Entry point (see module doc); returns the exit code."""
    args, ros_args = parse_args(sys.argv[1:] if argv is None else argv)
    if args.single_process:
        from omni_polar_control.cli.bringup_single import run_single

        return run_single(args, ros_args)
    from omni_polar_control.cli.bringup_graph import Graph
    from omni_polar_control.nodes.ros_shutdown import StopRequest

    graph = Graph(args, ros_args)
    stop = StopRequest().install()
    try:
        return graph.run(stop)
    finally:
        graph.shutdown()



if __name__ == "__main__":
    sys.exit(main())
