"""Record the graph's topics into a rosbag2 bag (metadata.yaml + MCAP).

For machines without ``ros2 bag`` (ROS from PyPI wheels): the messages are
taken as serialized CDR (``raw=True`` subscriptions, nothing re-encoded) and
written through the ``rosbags`` library, which also writes the message
definitions into the MCAP schemas, so ``ros2 bag info``, Foxglove and the
``mcap`` reader open the bag. Bringup uses ``ros2 bag record -s mcap`` instead
where it exists. Stops (and closes the bag) on SIGINT/SIGTERM.
"""

import argparse
import pathlib
import sys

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
    "/diagnostics": "diagnostic_msgs/msg/DiagnosticArray",
    "reference_path": "nav_msgs/msg/Path",          # the reference's curve (transient-local)
    "desired_pose": "geometry_msgs/msg/PoseStamped",
    "travelled_path": "nav_msgs/msg/Path",
    "joint_states": "sensor_msgs/msg/JointState",
    "estop_state": "std_msgs/msg/Bool",             # latched e-stop (transient-local)
}
SENSOR_TOPICS = {"wheel_states"}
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


class BagRecorder(Node):
    """Subscribe raw to ``topics`` and write each message to an MCAP bag."""

    def __init__(self, out_dir, topics=None):
        super().__init__("bag_recorder")
        from rosbags.rosbag2 import StoragePlugin, Writer

        self.store = typestore_with_project_types()
        self.writer = Writer(pathlib.Path(out_dir), version=9,
                             storage_plugin=StoragePlugin.MCAP)
        self.writer.open()
        self.count = 0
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
        # Receive time, as ros2 bag record stamps messages.
        self.writer.write(conn, self.get_clock().now().nanoseconds, bytes(data))
        self.count += 1

    def close(self):
        """Close the bag (writes metadata.yaml)."""
        self.writer.close()


def main(argv=None):
    """Entry point: ``record OUT_DIR [--ros-args ...]``."""
    parser = argparse.ArgumentParser(prog="record", description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", help="bag folder to create (must not exist)")
    args, ros_args = parser.parse_known_args(argv)
    # SIGTERM from bringup closes the bag like Ctrl-C does, between two writes.
    stop = init([sys.argv[0], *ros_args])
    node = None
    try:
        node = BagRecorder(args.out_dir)
        spin(node, stop)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.close()
            print(f"record: {node.count} messages in {args.out_dir}", flush=True)
            node.destroy_node()
        try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
