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
    p.add_argument("--params", type=pathlib.Path, nargs="+", action="extend", metavar="FILE",
                   help="params files for all nodes, applied in order: in the same section "
                        "('/**' or a node's name) a later file wins; a node's section wins over "
                        "'/**' once a first file (platform.yaml) had '/**'. '--params A B' or "
                        "'--params A --params B'. Default: "
                        "config/platform.yaml config/sim.yaml with --sim, else "
                        "config/platform.yaml config/robot.yaml, from the installed share "
                        "folder. Given, it replaces that list: name platform.yaml too")
    p.add_argument("--excite", action="store_true",
                   help="commissioning: controller_node runs the identification signal on a weak "
                        "position hold (controller:=excite; bounds: excite.* parameters, e.g. "
                        "-p controller_node:excite.radius_m:=0.3) instead of the law; record it "
                        "with --record and fit it with identify")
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
    if not args.params:
        args.params = default_params(share_dir() / "config", args.sim)
    for path in args.params:
        if not path.is_file():
            p.error(f"--params: no such file: {path}")
    if args.record is not None and args.record.exists():
        p.error(f"--record: {args.record} exists already (a bag is never overwritten)")
    for item in args.param:
        node, sep, rest = item.partition(":")
        if node not in NODES or not sep or ":=" not in rest:
            p.error(f"--param must be NODE:NAME:=VALUE with NODE one of {', '.join(NODES)}, "
                    f"got {item!r}")
    return args, ros_args


def default_params(config, sim):
    """Return the default params files in ``config``: the robot description, then the nodes'."""
    return [config / "platform.yaml", config / ("sim.yaml" if sim else "robot.yaml")]


def params_file_args(paths):
    """Return ``--params-file`` arguments for ``paths``, in order (rcl: later ones win)."""
    return [arg for path in paths for arg in ("--params-file", str(path))]


def node_overrides(args, node):
    """Return the ``name:=value`` overrides bringup gives ``node`` (its own and ``--param``)."""
    items = []
    if node == "hardware_node":
        items.append("auto_activate:=false")
        if args.sim:
            items.append("backend:=sim")
    if node == "trajectory_node":
        items.append("autostart:=false")
    if node == "controller_node" and getattr(args, "excite", False):
        items.append("controller:=excite")
    for item in args.param:
        name, _, rest = item.partition(":")
        if name == node:
            items.append(rest)
    return items


def override_args(args, node):
    """Return `node_overrides` as ``-p node:name:=value`` arguments, for after the files.

    Qualified by node, not plain ``-p name:=value``: rcl files a plain one
    under ``/**``, and a node takes its parameters from every matching entry
    (``/**``, its own name) in the order those entries first appeared in the
    arguments, a later entry winning. With ``config/platform.yaml`` (a
    ``/**`` section) first, a plain ``-p`` would lose to the node file's own
    section (``auto_activate: true`` in ``config/sim.yaml``).
    """
    return [arg for item in node_overrides(args, node) for arg in ("-p", f"{node}:{item}")]
