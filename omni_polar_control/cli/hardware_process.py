"""``hardware_odometry``: the hardware node and the odometry in one process (bringup's default).

bringup (multi-process) runs this instead of ``hardware_node`` and
``odometry_node`` apart: the odometry gets each wheel state by a direct call
(`link_odometry`) inside the hardware's cycle, so the sample path crosses DDS
twice (``polar_pose``, which carries its wheel state, to the controller; its
command back) instead of three times. Each DDS hop costs
about 0.5 ms of executor wake and delivery on these 2-core machines, and one
process less wakes per sample (docs/results.md, graph-latency). The odometry
still publishes ``polar_pose``, ``odom`` and ``/tf`` and serves
``odometry_node/set_pose``: the graph looks the same from outside.

The process is the hardware node's (`omni_polar_hw.hardware_node.main`): its
lifecycle, its real-time options (applied to the whole process, so the
odometry's ``realtime_*`` parameters are not applied here), its exit code, and
its last write (0 V) before either node is destroyed. Killing it stops both
nodes. Each node alone stays a ``ros2 run`` executable of its own.
"""

import sys


def link_odometry(hw, odometry):
    """Feed ``odometry`` each wheel state of ``hw`` by a direct call, not the topic.

    The odometry runs in the hardware's cycle just after the reading, and
    ``polar_pose`` is the cycle's first message: it carries the wheel state, so
    the controller steps on it alone (before the pose carried the wheel state,
    the controller waited for both, and publishing ``wheel_states`` first put
    ~0.2 ms, one more cold publish, on the path). What is left is monitoring:
    the odometry's ``odom`` and ``/tf``, the hardware's ``sim/true_pose`` and,
    sample-triggered, ``wheel_states`` go out once the command answering that
    reading is written, or at the next cycle if none came
    (``defer_monitoring``): until then the cores are the controller's.
    Free-running, ``wheel_states`` goes out at once: the controller takes its
    wheel speeds from it.

    Parameters
    ----------
    hw : omni_polar_hw.hardware_node.HardwareNode
    odometry : omni_polar_control.nodes.odometry_node.OdometryNode
        Its ``wheel_states`` subscription is removed, so no reading is
        integrated twice.
    """
    odometry.destroy_subscription(odometry.sub_wheels)
    odometry.sub_wheels = None
    hw.state_sinks.append(odometry.on_wheel_sample)
    hw.defer_monitoring = True
    odometry.later = hw.later


def _odometry_beside(hw):
    from omni_polar_control.nodes.odometry_node import OdometryNode

    odometry = OdometryNode()
    link_odometry(hw, odometry)
    return [odometry]


def main(args=None):
    """Run both nodes until SIGINT, SIGTERM or a fault; return the exit code."""
    from omni_polar_hw import hardware_node

    return hardware_node.main(args, companions=_odometry_beside)


if __name__ == "__main__":
    sys.exit(main())
