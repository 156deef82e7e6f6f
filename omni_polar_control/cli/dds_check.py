"""Check that every omni_polar interface crosses DDS between two processes.

``ros2 run omni_polar dds_check talk`` publishes one sample of each
omni_polar_msgs message (fixed, recognisable values) and serves SetPose;
``ros2 run omni_polar dds_check listen`` on another process (or machine)
prints one line per interface received and exits 0 once all arrived, 1 on
timeout. Useful on the robot to see that a monitoring laptop is reachable.
"""

import argparse
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

from omni_polar_control.nodes.ros_shutdown import try_shutdown

PREFIX = "dds_check/"


def sample_messages():
    """Return ``{topic: message}`` with one filled-in message of every type."""
    from builtin_interfaces.msg import Time

    from omni_polar_msgs.msg import (
        ControllerState,
        PolarPose,
        PolarReference,
        WheelState,
        WheelVoltages,
    )

    pose = PolarPose(r=1.25, phi=7.5, theta=-3.5, r_dot=0.1, phi_dot=0.2, theta_dot=0.3,
                     x=0.5, y=-0.25, cycle=2**33 + 5)
    pose.header.frame_id = "odom"
    ref = PolarReference(kind=PolarReference.KIND_PATH_FOLLOWING, z_d=[1.0, 2.0, 3.0],
                         z_d_dot=[0.1, 0.2, 0.3], z_d_ddot=[-0.1, -0.2, -0.3],
                         reference_time=12.5, path_parameter=2.0, feasible=False,
                         name="r = 0.2 + 0.15*cos(phi)")
    ws = WheelState(cycle=2**40 + 7, raw_counts=[0, 2**32 - 1, 123456789],
                    counts=[-(2**40), 2**40, -5], angle=[0.1, -0.2, 0.3],
                    velocity=[1.5, -2.5, 3.5], applied_voltage=[-24.0, 0.0, 23.5],
                    faults=WheelState.FAULT_COMMAND_TIMEOUT | WheelState.FAULT_ESTOP
                    | WheelState.FAULT_INACTIVE,
                    answered_cycle=2**40 + 6, answer_latency=1.25e-3, missed_samples=17,
                    stale_commands=2**35 + 3)
    wv = WheelVoltages(voltage=[1.0, -2.0, 3.0], reading_cycle=2**40 + 6,
                       reading_stamp=Time(sec=1_700_000_000, nanosec=123_456_789))
    cs = ControllerState(controller="adaptive", preset="practical",
                         status=ControllerState.STATUS_RUNNING, pose_error=[0.01, -0.02, 0.03],
                         eta=[0.1, 0.2, 0.3], omega_star=[4.0, 5.0, 6.0],
                         voltage=[7.0, 8.0, -9.0], estimate_names=["alpha_hat", "beta_hat"],
                         estimate_values=[0.39, 0.41],
                         flags=ControllerState.FLAG_SOFT_START, speed_scale=0.75,
                         compute_time=1.5e-5, overruns=3, cycle=99,
                         hold_reason=ControllerState.HOLD_LINK_LOST)
    return {PREFIX + "polar_pose": pose, PREFIX + "reference": ref,
            PREFIX + "wheel_states": ws, PREFIX + "wheel_voltage_cmd": wv,
            PREFIX + "controller_state": cs}


def _qos():
    # Transient local + reliable: a late listener still gets the sample.
    return QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


def talk(node, duration):
    """Publish every sample (latched) and serve SetPose for ``duration`` [s]."""
    from omni_polar_msgs.srv import SetPose

    pubs = []
    for topic, msg in sample_messages().items():
        pub = node.create_publisher(type(msg), topic, _qos())
        pub.publish(msg)
        pubs.append(pub)

    def set_pose(request, response):
        response.success = True
        response.message = f"x={request.x} y={request.y} theta={request.theta}"
        return response

    node.create_service(SetPose, PREFIX + "set_pose", set_pose)
    end = time.monotonic() + duration
    while rclpy.ok() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.1)
    return 0


def listen(node, timeout):
    """Print each interface as it arrives; return 0 when all did, 1 on timeout."""
    from omni_polar_msgs.srv import SetPose

    samples = sample_messages()
    pending = set(samples)
    for topic, msg in samples.items():
        def on_msg(m, topic=topic):
            if topic in pending:
                pending.discard(topic)
                print(f"{topic} {type(m).__name__} {m!r}", flush=True)
        node.create_subscription(type(msg), topic, on_msg, _qos())
    client = node.create_client(SetPose, PREFIX + "set_pose")
    future = None
    served = False
    end = time.monotonic() + timeout
    while rclpy.ok() and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
        if future is None and client.service_is_ready():
            future = client.call_async(SetPose.Request(x=1.5, y=-2.5, theta=0.25))
        if not served and future is not None and future.done() and future.result():
            print(f"{PREFIX}set_pose SetPose {future.result().message}", flush=True)
            served = True
        if not pending and served:
            return 0
    print(f"dds_check: missing {sorted(pending)}{'' if served else ' and set_pose'}",
          file=sys.stderr)
    return 1


def main(argv=None):
    """Entry point: ``dds_check talk|listen [--seconds S]``."""
    parser = argparse.ArgumentParser(prog="dds_check", description=__doc__.splitlines()[0])
    parser.add_argument("role", choices=["talk", "listen"])
    parser.add_argument("--seconds", type=float, default=20.0,
                        help="talk: how long to serve [s]; listen: timeout [s]")
    args, ros_args = parser.parse_known_args(argv)
    rclpy.init(args=[sys.argv[0], *ros_args])
    node = Node(f"dds_check_{args.role}")
    code = 1
    try:
        code = talk(node, args.seconds) if args.role == "talk" else listen(node, args.seconds)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        node.destroy_node()
        try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
