"""Test-wide settings: DDS stays on the loopback, each run gets a domain."""

import os
import pathlib

# Set before anything imports rclpy: discovery must never leave the loopback.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", "42")
os.environ.setdefault("MPLBACKEND", "Agg")

# Test files that import ROS 2 (rclpy, messages, the installed nodes). The core
# check on another Python (tools/run_core_tests.sh, no ROS there) leaves them
# out; single ROS tests in other files carry the `ros` marker.
ROS_TEST_FILES = [
    "test_foundation.py", "test_graph_bringup.py", "test_graph_clock_offset.py",
    "test_graph_controller_inputs.py",
    "test_controller_sampling.py", "test_graph_kill.py", "test_graph_nodes.py",
    "test_graph_ramp.py", "test_graph_single.py", "test_graph_sync.py",
    "test_graph_tf.py", "test_hw_messages.py", "test_hw_node.py", "test_hw_node_faults.py",
    "test_graph_robot_description.py", "test_ros_shutdown.py", "test_graph_plants.py",
    "test_graph_identify.py", "test_graph_two_hosts.py", "test_graph_two_robots.py",
    "test_graph_hold.py", "test_service_calls.py", "test_hardware_process.py",
    "test_hw_read_stamp.py", "test_hw_idle.py", "test_single_process_path.py",
    "test_trajectory_pose.py", "test_wire.py", "test_param_refusal.py", "test_graph_mocap.py",
    "test_graph_view.py", "test_conversions_view.py", "test_trajectory_teleop.py",
    "test_hw_node_board_faults.py", "test_graph_action.py", "test_bench_soak.py",
]
# Every graph test runs the nodes: ROS, whether listed above or not.
ROS_TEST_FILES += sorted({p.name for p in pathlib.Path(__file__).parent.glob("test_graph_*.py")}
                         - set(ROS_TEST_FILES))
collect_ignore = ROS_TEST_FILES if os.environ.get("OMNI_POLAR_CORE_ONLY") == "1" else []
