"""bringup's command line: node list, installed paths, arguments, per-node overrides.

Shared by the multi-process graph and the single-process run.
"""

import argparse
import json
import pathlib
import re

NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")
#: bringup's child processes (multi-process graph): executable -> the nodes it hosts.
#: The odometry shares the hardware's process (`omni_polar_control.cli.hardware_process`):
#: one DDS hop less on the sample path. ``--separate-odometry`` gives `SEPARATE` instead.
PROCESSES = {"hardware_odometry": ("hardware_node", "odometry_node"),
             "trajectory_node": ("trajectory_node",), "controller_node": ("controller_node",)}
SEPARATE = {name: (name,) for name in NODES}
#: Each node's frame-id parameters and their frames (REP-105); ``--namespace NAME``
#: prefixes them (``NAME/odom``), so two robots' frames do not collide.
FRAME_PARAMS = {
    "hardware_node": {"frame_id": "base_link", "odom_frame": "odom"},
    "odometry_node": {"odom_frame": "odom", "base_frame": "base_link"},
    "trajectory_node": {"frame_id": "odom", "base_frame": "base_link"},
    "controller_node": {"frame_id": "odom", "base_frame": "base_link"},
}
# A ROS namespace without its leading slash: tokens of letters, digits, '_', joined by '/'.
_NAMESPACE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*\Z")


def share_dir():
    """Return the installed ``share/omni_polar`` (config files live there)."""
    from ament_index_python.packages import get_package_share_directory

    return pathlib.Path(get_package_share_directory("omni_polar"))


def executable(name):
    """Return the command that runs ``lib/omni_polar/<name>``."""
    from ament_index_python.packages import get_package_prefix

    path = pathlib.Path(get_package_prefix("omni_polar")) / "lib" / "omni_polar" / name
    return [str(path)]


DESCRIPTION = ("start the robot's four nodes (three processes) without ros2 launch, and stop "
               "them safely")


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
    p.add_argument("--teleop", action="store_true",
                   help="drive by cmd_vel (geometry_msgs/TwistStamped in base_link, e.g. "
                        "teleop_twist_keyboard with stamped:=true) through the same law: "
                        "trajectory_node mode:=velocity, whatever its scenario (limits: "
                        "max_linear_speed, max_linear_accel, ... of trajectory_node)")
    p.add_argument("--record", type=pathlib.Path, metavar="DIR",
                   help="record the graph's topics into a rosbag2 (MCAP) bag DIR")
    p.add_argument("--duration", type=float, default=0.0,
                   help="stop by itself after this many seconds of running [s]; 0 = never")
    p.add_argument("--status-period", type=float, default=5.0,
                   help="seconds between status lines [s]; 0 = none")
    p.add_argument("--single-process", action="store_true",
                   help="all nodes in one executor in this process")
    p.add_argument("--separate-odometry", action="store_true",
                   help="odometry_node in a process of its own (four processes; by default it "
                        "shares the hardware node's: one DDS hop less per sample)")
    p.add_argument("--startup-timeout", type=float, default=30.0,
                   help="give up if the graph is not up within this time [s]")
    p.add_argument("--namespace", default="", metavar="NAME",
                   help="run the graph under NAME (several robots in one domain): every node, "
                        "topic and service as /NAME/... (/diagnostics, /tf stay global), frame "
                        "ids NAME/odom and NAME/base_link; the recorder records /NAME/...; "
                        "'-r __ns:=/NAME' after --ros-args does the same")
    p.add_argument("-p", "--param", action="append", default=[], metavar="NODE:NAME:=VALUE",
                   help="override one parameter of one node, e.g. "
                        "trajectory_node:scenario:=limacon-robot (repeatable)")
    args, ros_args = p.parse_known_args(argv)
    for name, value in (("--duration", args.duration), ("--status-period", args.status_period),
                        ("--startup-timeout", args.startup_timeout)):
        if not value >= 0:
            p.error(f"{name} must be >= 0 s, got {value}")
    if args.separate_odometry and args.single_process:
        p.error("--separate-odometry is for the multi-process graph, not --single-process")
    if not args.params:
        args.params = default_params(share_dir() / "config", args.sim)
    for path in args.params:
        if not path.is_file():
            p.error(f"--params: no such file: {path}")
    if args.record is not None and args.record.exists():
        p.error(f"--record: {args.record} exists already (a bag is never overwritten)")
    try:
        args.namespace = resolve_namespace(args.namespace, ros_args)
    except ValueError as exc:
        p.error(str(exc))
    if args.namespace and not any(a.startswith("__ns:=") for a in ros_args):
        ros_args = [*ros_args, "--ros-args", "-r", f"__ns:=/{args.namespace}"]
    for item in args.param:
        node, sep, rest = item.partition(":")
        if node not in NODES or not sep or ":=" not in rest:
            p.error(f"--param must be NODE:NAME:=VALUE with NODE one of {', '.join(NODES)}, "
                    f"got {item!r}")
    return args, ros_args


def resolve_namespace(namespace, ros_args):
    """Return the graph's namespace without slashes ("" for none).

    From ``--namespace`` or a ``-r __ns:=/NAME`` among the ROS arguments; the
    two, when both given, must agree. Raises ``ValueError`` naming
    ``--namespace`` for a name ROS would refuse.
    """
    given = [a.partition(":=")[2] for a in ros_args if a.startswith("__ns:=")]
    ns = namespace.strip("/")
    if given and ns and given[-1].strip("/") != ns:
        raise ValueError(f"--namespace {namespace} and -r __ns:={given[-1]} disagree")
    ns = ns or (given[-1].strip("/") if given else "")
    if ns and not _NAMESPACE.match(ns):
        raise ValueError(f"--namespace: {namespace or given[-1]!r} is not a ROS namespace "
                         "(letters, digits and '_' between '/', not starting with a digit)")
    return ns


def frame_overrides(namespace, node):
    """Return ``node``'s frame ids as ``name:=NAMESPACE/frame`` items ([] without a namespace)."""
    if not namespace:
        return []
    return [f"{name}:={namespace}/{frame}" for name, frame in FRAME_PARAMS.get(node, {}).items()]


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
        if getattr(args, "teleop", False):
            items.append("mode:=velocity")
        if getattr(args, "record", None) is not None:  # RunTrajectory's result names it
            items.append(f"record_bag_path:={json.dumps(str(args.record.resolve()))}")
    if node == "controller_node" and getattr(args, "excite", False):
        items.append("controller:=excite")
    # Before the user's own -p items: a frame given there still wins.
    items += frame_overrides(getattr(args, "namespace", ""), node)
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


# ------------------------------------------------------------------ namespace
# rcl matches a params-file section and a "-p node:name:=value" against the node's
# full name: "hardware_node" is "/hardware_node" and does not reach "/r1/hardware_node"
# (measured: its values were silently not applied). A namespaced graph therefore gets
# copies of the params files with their node sections moved under the namespace, and
# its overrides as one more file, last, in the node's own (namespaced) section.


def namespaced_params(paths, namespace, out_dir):
    """Copy params files into ``out_dir`` with relative node sections under ``namespace``.

    Parameters
    ----------
    paths : list of pathlib.Path
        The params files, in order.
    namespace : str
        The graph's namespace without slashes, e.g. ``"r1"``.
    out_dir : pathlib.Path
        Folder for the copies (exists).

    Returns
    -------
    list of pathlib.Path
        One copy per file, same order: a top-level key like ``hardware_node``
        becomes ``/r1/hardware_node``; absolute and wildcard keys (``/**``)
        stay as they are.
    """
    import yaml

    out = []
    for i, path in enumerate(paths):
        data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
        moved = {(k if str(k).startswith("/") or "*" in str(k) else f"/{namespace}/{k}"): v
                 for k, v in data.items()}
        copy = pathlib.Path(out_dir) / f"{i}_{pathlib.Path(path).name}"
        copy.write_text(yaml.safe_dump(moved, sort_keys=False))
        out.append(copy)
    return out


def overrides_file(args, node, out_dir):
    """Write `node_overrides` as a params file in ``node``'s namespaced section; return it."""
    import yaml

    values = {}
    for item in node_overrides(args, node):
        name, _, text = item.partition(":=")
        values[name] = yaml.safe_load(text)  # typed as rcl types a -p value
    path = pathlib.Path(out_dir) / f"{node}_overrides.yaml"
    path.write_text(yaml.safe_dump({f"/{args.namespace}/{node}": {"ros__parameters": values}}))
    return path


def processes(args):
    """Return bringup's child processes for ``args``: `PROCESSES` or `SEPARATE`."""
    return SEPARATE if getattr(args, "separate_odometry", False) else PROCESSES


def child_param_args(args, nodes, out_dir):
    """Return the params arguments of a child hosting ``nodes``: files, then overrides.

    ``nodes`` is a node name or a tuple of them (one process, several nodes:
    each override is qualified by its node, or sits in its node's section).
    """
    nodes = (nodes,) if isinstance(nodes, str) else tuple(nodes)
    if not getattr(args, "namespace", ""):
        return [*params_file_args(args.params),
                *(a for node in nodes for a in override_args(args, node))]
    files = namespaced_params(args.params, args.namespace, out_dir)
    return [*params_file_args(files),
            *(a for node in nodes
              for a in ("--params-file", str(overrides_file(args, node, out_dir))))]
