"""Record the graph's topics into a rosbag2 bag (metadata.yaml + MCAP).

For machines without ``ros2 bag`` (ROS from PyPI wheels): the messages are
taken as serialized CDR (``raw=True`` subscriptions, nothing re-encoded) and
written through the ``rosbags`` library, which also writes the message
definitions into the MCAP schemas, so ``ros2 bag info``, Foxglove and the
``mcap`` reader open the bag. Bringup uses ``ros2 bag record -s mcap`` instead
where it exists. Stops (and closes the bag) on SIGINT/SIGTERM.

A full disk would cut a bag mid-chunk: the writer keeps up to 1 MiB in memory
and writes it, then the summary and ``metadata.yaml``, at the next chunk and at
close. So the recorder stops while there is still room for that: every
``CHECK_PERIOD_S`` it takes the free space of the bag's file system, less what
it holds unwritten, and below ``--min-free-mb`` it closes the bag (readable up
to there), says so on stderr and ``/diagnostics`` (ERROR) and exits with
`EXIT_DISK_FULL`; bringup names that and stops the graph (0 V). A write that
fails anyway (another writer took the space) ends the same way.
"""

import argparse
import errno
import os
import pathlib
import sys
import time

from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data

from omni_polar_control.nodes.ros_shutdown import init, spin, try_shutdown

#: topic (relative) -> ROS type name; what bringup records by default.
TOPICS = {
    "wheel_states": "omni_polar_msgs/msg/WheelState",
    "wheel_voltage_cmd": "omni_polar_msgs/msg/WheelVoltages",
    "polar_pose": "omni_polar_msgs/msg/PolarPose",
    "odom": "nav_msgs/msg/Odometry",
    "reference": "omni_polar_msgs/msg/PolarReference",
    "controller_state": "omni_polar_msgs/msg/ControllerState",
    "excitation": "omni_polar_msgs/msg/WheelVoltages",  # injected part (bringup --excite)
    "excitation/plan": "std_msgs/msg/String",       # its break-away, amplitudes (latched)
    "sim/true_pose": "nav_msgs/msg/Odometry",
    "mocap/pose": "geometry_msgs/msg/PoseStamped",  # motion capture (or the sim's)
    "odometry/fused": "nav_msgs/msg/Odometry",      # the odometry node's fusion.enabled
    "fused/polar_pose": "omni_polar_msgs/msg/PolarPose",  # its pose for pose_source fused
    "fused/innovation": "geometry_msgs/msg/Vector3Stamped",  # its samples' innovations
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "reference_path": "nav_msgs/msg/Path",          # the reference's curve (transient-local)
    "desired_pose": "geometry_msgs/msg/PoseStamped",
    "travelled_path": "nav_msgs/msg/Path",
    "joint_states": "sensor_msgs/msg/JointState",
    "estop_state": "std_msgs/msg/Bool",             # latched e-stop (transient-local)
}
SENSOR_TOPICS = {"wheel_states"}
#: The recorder's exit code when it stopped for lack of space (bringup names it).
EXIT_DISK_FULL = 4
CHECK_PERIOD_S = 0.5  # [s] between two looks at the free space
MIB = 1 << 20
#: Published transient-local: subscribed so, a recorder started later still gets them.
LATCHED_TOPICS = {"reference_path", "estop_state", "excitation/plan"}


def typestore_with_project_types():
    """Return a rosbags Jazzy typestore that also knows omni_polar_msgs."""
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    share = pathlib.Path(get_package_share_directory("omni_polar_msgs")) / "msg"
    types = {}
    for path in sorted(share.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"omni_polar_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def _ros_class(type_name):
    pkg, _, name = type_name.split("/")
    return getattr(__import__(f"{pkg}.msg", fromlist=[name]), name)


def free_bytes(path):
    """Return the bytes an unprivileged writer may still use on ``path``'s file system."""
    st = os.statvfs(path)
    return st.f_bavail * st.f_frsize


def bag_bytes(path):
    """Return the bytes the files of the bag folder ``path`` take now."""
    return sum(f.stat().st_size for f in pathlib.Path(path).iterdir() if f.is_file())


class BagRecorder(Node):
    """Subscribe raw to ``topics`` and write each message to an MCAP bag.

    Parameters
    ----------
    out_dir : str or path
        The bag folder to create (must not exist).
    topics : dict or None
        ``{topic: type name}`` (default `TOPICS`).
    min_free_bytes : int
        [B] >= 0: stop (close the bag) when the free space less what is not yet
        written falls under this.
    """

    def __init__(self, out_dir, topics=None, min_free_bytes=64 * MIB):
        super().__init__("bag_recorder")
        from diagnostic_msgs.msg import DiagnosticArray
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.out_dir = pathlib.Path(out_dir)
        self.min_free_bytes = int(min_free_bytes)
        self.store = typestore_with_project_types()
        self.writer = Writer(self.out_dir, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.count = 0
        self.bytes_given = 0  # [B] message bytes handed to the writer
        self.stopped_why = ""  # set when recording stopped for lack of space
        self.stopped_at = None  # [s] monotonic
        self._closed = False
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.create_timer(CHECK_PERIOD_S, self._check_space)
        ns = self.get_namespace().rstrip("/")
        for topic, type_name in (topics or TOPICS).items():
            full = topic if topic.startswith("/") else f"{ns}/{topic}"
            conn = self.writer.add_connection(full, type_name, typestore=self.store)
            qos = qos_profile_sensor_data if topic in SENSOR_TOPICS else 10
            if topic in LATCHED_TOPICS:
                qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            self.create_subscription(_ros_class(type_name), topic,
                                     lambda data, c=conn: self._write(c, data), qos, raw=True)

    def _write(self, conn, data):
        if self.stopped_why:
            return
        raw = bytes(data)
        try:  # receive time, as ros2 bag record stamps messages
            self.writer.write(conn, self.get_clock().now().nanoseconds, raw)
        except OSError as e:
            if e.errno not in (errno.ENOSPC, errno.EDQUOT):
                raise
            self._stop(f"a write failed: {e.strerror}")
            return
        self.count += 1
        self.bytes_given += len(raw) + 64  # the record's header and index entry, about

    def _check_space(self):
        if self.stopped_why:
            self._pub_diag.publish(self._diag)  # again: a monitor may have joined late
            return
        unwritten = max(0, self.bytes_given - bag_bytes(self.out_dir))
        left = free_bytes(self.out_dir) - unwritten
        if left < self.min_free_bytes:
            self._stop(f"{left / MIB:.1f} MiB left on the bag's disk, under the "
                       f"{self.min_free_bytes / MIB:.1f} MiB kept free (--min-free-mb)")

    def _stop(self, why):
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        self.stopped_why = why
        self.stopped_at = time.monotonic()
        text = f"recording stopped after {self.count} messages: {why}"
        self.get_logger().error(text)
        try:
            self.close()
            text += "; the bag is closed and readable up to here"
        except OSError as e:
            text += f"; closing the bag failed too ({e.strerror}): it may be cut"
        print(f"record: {text}", file=sys.stderr, flush=True)
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=DiagnosticStatus.ERROR, name="bag_recorder: disk",
                                       message=text, hardware_id=str(self.out_dir),
                                       values=[KeyValue(key="messages", value=str(self.count))])]
        self._diag = msg
        self._pub_diag.publish(msg)

    def lingered(self, seconds=1.0):
        """Return True ``seconds`` after recording stopped (its ERROR had time to go out)."""
        return self.stopped_at is not None and time.monotonic() - self.stopped_at > seconds

    def close(self):
        """Close the bag (writes metadata.yaml); once."""
        if not self._closed:
            self._closed = True
            self.writer.close()


def main(argv=None):
    """Entry point: ``record OUT_DIR [--ros-args ...]``."""
    parser = argparse.ArgumentParser(prog="record", description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", help="bag folder to create (must not exist)")
    parser.add_argument("--min-free-mb", type=float, default=64.0,
                        help="[MiB] >= 0: stop and close the bag when less is left (default 64)")
    args, ros_args = parser.parse_known_args(argv)
    if not args.min_free_mb >= 0.0:
        parser.error(f"--min-free-mb must be >= 0 MiB, got {args.min_free_mb}")
    # SIGTERM from bringup closes the bag like Ctrl-C does, between two writes.
    stop = init([sys.argv[0], *ros_args])
    node = None
    try:
        node = BagRecorder(args.out_dir, min_free_bytes=int(args.min_free_mb * MIB))
        spin(node, stop, done=node.lingered)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            print(f"record: {node.count} messages in {args.out_dir}", flush=True)
            node.destroy_node()
        try_shutdown()
    return EXIT_DISK_FULL if node is not None and node.stopped_why else 0


if __name__ == "__main__":
    sys.exit(main())
