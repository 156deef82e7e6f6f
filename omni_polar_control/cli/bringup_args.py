"""bringup's command line: node list, installed paths, arguments, per-node overrides.

Shared by the multi-process graph and the single-process run.
"""

import argparse
import pathlib

NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")


def share_dir():
    """Return the installed ``share/omni_polar`` (config files live there)."""
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory("omni_polar"))


def executable(name):
    """Return the command that runs ``lib/omni_polar/<name>``."""
    from ament_index_python.packages import get_package_prefix

    path = pathlib.Path(get_package_prefix("omni_polar")) / "lib" / "omni_polar" / name
    return [str(path)]


DESCRIPTION = "start the robot's four nodes without ros2 launch, and stop them safely"


def parse_args(argv):
    """Parse the command line; return ``(args, ros_args)``."""
    p = argparse.ArgumentParser(prog="bringup", description=DESCRIPTION)
    p.add_argument("--sim", action="store_true", help="use the simulated plant backend")
    p.add_argument("--params", type=pathlib.Path,
                   help="params file for all nodes (default: config/sim.yaml with --sim, "
                        "else config/robot.yaml, from the installed share folder)")
    p.add_argument("--record", type=pathlib.Path, metavar="DIR",
                   help="record the graph's topics into a rosbag2 (MCAP) bag DIR")
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop by itself after this many seconds of running [s]; 0 = never")
    p.add_argument("--status-period", type=float, default=5.0,
                   help="seconds between status lines [s]; 0 = none")
    p.add_argument("--single-process", action="store_true",
                   help="all nodes in one executor in this process")
    p.add_argument("--startup-timeout", type=float, default=30.0,
                   help="give up if the graph is not up within this time [s]")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="override one parameter of one node, e.g. "
                        "trajectory_node:scenario:=limacon-robot (repeatable)")
    args, ros_args = p.parse_known_args(argv)
    for name, value in (("--duration", args.duration), ("--status-period", args.status_period),
                        ("--startup-timeout", args.startup_timeout)):
        if not value >= 0:
            p.error(f"{name} must be >= 0 s, got {value}")
    if args.params is None:
        args.params = share_dir() / "config" / ("sim.yaml" if args.sim else "robot.yaml")
    if not args.params.is_file():
        p.error(f"--params: no such file: {args.params}")
    if args.record is not None and args.record.exists():
        p.error(f"--record: {args.record} exists already (a bag is never overwritten)")
    for item in args.param:
        node, sep, rest = item.partition(":")
        if node not in NODES or not sep or ":=" not in rest:
            p.error(f"--param must be NODE:NAME:=VALUE with NODE one of {', '.join(NODES)}, "
                    f"got {item!r}")
    return args, ros_args


def node_overrides(args, node):
    """Return the ``-p name:=value`` arguments bringup adds for ``node``."""
    extra = []
    if node == "hardware_node":
        extra += ["-p", "auto_activate:=false"]
        if args.sim:
            extra += ["-p", "backend:=sim"]
    if node == "trajectory_node":
        extra += ["-p", "autostart:=false"]
    for item in args.param:
        name, _, rest = item.partition(":")
        if name == node:
            extra += ["-p", rest]
    return extra


