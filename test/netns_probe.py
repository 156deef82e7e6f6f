"""What a user on the second host does, run inside its network namespace (test/netns.py).

``monitor``: wait until the robot's nodes are seen and ``polar_pose`` flows,
echo ``polar_pose`` for ``--echo-s`` seconds, call ``hardware_node/estop``,
then keep listening to ``wheel_states`` for ``--after-s`` seconds.
``call NAME``: call one ``std_srvs/Trigger`` service.
Either writes one JSON object to ``--out`` (times: ``time.time()``, the clock
the nodes stamp with on this machine) and exits 0; the test judges it.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from std_srvs.srv import Trigger


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def spin_for(node, seconds, until=None):
    """Spin ``node`` for ``seconds`` or until ``until()``; return whether it came true."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.02)
        if until is not None and until():
            return True
    return until is None


def call(node, name, timeout):
    """Call a Trigger service; return ``(response or None, time of the answer)``."""
    client = node.create_client(Trigger, name)
    if not client.wait_for_service(timeout_sec=timeout):
        return None, time.time()
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    return future.result(), time.time()


def monitor(node, args):
    from omni_polar_msgs.msg import PolarPose, WheelState

    poses, wheels = [], []
    node.create_subscription(PolarPose, "polar_pose", poses.append, QoSProfile(depth=1000))
    deep_sensor = QoSProfile(depth=1000, reliability=qos_profile_sensor_data.reliability,
                             durability=qos_profile_sensor_data.durability)
    node.create_subscription(WheelState, "wheel_states",
                             lambda m: wheels.append((time.time(), m)), deep_sensor)
    wanted = set(args.nodes.split(","))

    def seen():
        return {n for n, _ns in node.get_node_names_and_namespaces()}

    t0 = time.monotonic()
    found = spin_for(node, args.timeout, lambda: wanted <= seen() and len(poses) >= 10)
    out = {"discovery_s": time.monotonic() - t0, "nodes": sorted(seen()), "found": found}
    if not found:
        return out
    poses.clear()
    spin_for(node, args.echo_s)
    echoed = list(poses)
    out["echo"] = [{"cycle": m.cycle, "stamp": stamp(m), "frame": m.header.frame_id,
                    "r": m.r} for m in echoed]
    t_call = time.time()
    res, t_answer = call(node, args.estop, args.timeout)
    out.update(estop_sent=t_call, estop_answered=t_answer,
               estop=None if res is None else {"success": res.success,
                                               "message": res.message})
    spin_for(node, args.after_s)
    out["wheels"] = [{"stamp": stamp(m), "received": t, "applied": list(m.applied_voltage)}
                     for t, m in wheels]
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="what", required=True)
    m = sub.add_parser("monitor")
    m.add_argument("--nodes", default="hardware_node,odometry_node,trajectory_node,"
                                       "controller_node")
    m.add_argument("--echo-s", type=float, default=1.5)
    m.add_argument("--after-s", type=float, default=0.5)
    m.add_argument("--estop", default="hardware_node/estop")
    m.add_argument("--timeout", type=float, default=20.0)
    c = sub.add_parser("call")
    c.add_argument("name")
    c.add_argument("--timeout", type=float, default=20.0)
    for q in (m, c):
        q.add_argument("--out", required=True, help="JSON file to write")
    args = p.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("laptop_probe")
    try:
        if args.what == "monitor":
            out = monitor(node, args)
        else:
            res, t = call(node, args.name, args.timeout)
            out = {"answered": t, "response": None if res is None else {
                "success": res.success, "message": res.message}}
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    with open(args.out, "w") as fh:
        json.dump(out, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
