"""Two sim robots side by side in one domain: ``bringup --namespace r1`` and ``r2``.

Different scenarios (r1 the ellipse, r2 the limacon), so a robot that
tracked the other's reference, or took the other's parameters, shows it.
Judged from their own topics: every node, topic and service under its
namespace, frames prefixed, each robot's true pose on its own reference and
far from the other's; r1's bag read back as bag_report reads it (namespace
found from the bag).
"""

import json
import math
import os
import signal
import subprocess
import time

import pytest

from omni_polar_control.core.kinematics import polar_to_cartesian
from omni_polar_msgs.msg import ControllerState, PolarReference
from rosproc import Listener, call_idempotent, executable, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAIN = 103
SCENARIOS = {"r1": "ellipse-robot", "r2": "limacon-robot"}
NODES = ("hardware_node", "odometry_node", "trajectory_node", "controller_node")
TOPICS = ("wheel_states", "wheel_voltage_cmd", "polar_pose", "odom", "reference",
          "controller_state", "sim/true_pose")
SETTLE_S = 6.0   # soft start 2 s, start ramp 2 s, then some tracking
JUDGED_S = 3.0
# Measured here (both graphs at once on 2 cores, load average ~7 from other work): RMS
# 0.16 mm (r1) and 0.49 mm (r2) from their own references over the judged 3 s, and at
# least 20 cm from the other's; in a full CI run (load from the other tests) r1 once 4 mm.
# Bounds: 10 mm own (a graph on a stalled machine), 3 cm from the other's: what tells
# cross-talk apart is the gap between the two, not the tracking figure.
OWN_BOUND_M = 0.010
OTHER_MIN_M = 0.03


def stamp(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def position_on(ref, t):
    """Return ``(x, y)`` [m] of reference message ``ref`` carried to time ``t`` [s]."""
    from omni_polar_control.cli.report import reference_at

    z_d, _ = reference_at(ref, stamp(ref), t)
    return polar_to_cartesian(z_d[0], z_d[1])


def distances(truths, refs):
    """Return the distance [m] of each true pose to the latest reference before it."""
    out, i = [], 0
    for t, pose in truths:
        while i + 1 < len(refs) and refs[i + 1][0] <= t:
            i += 1
        if refs[i][0] <= t:
            x, y = position_on(refs[i][1], t)
            p = pose.pose.pose.position
            out.append(math.hypot(p.x - x, p.y - y))
    return out


def get_parameter(node, target, name, timeout=10.0):
    """Return the value of parameter ``name`` of node ``target`` (a double)."""
    from rcl_interfaces.srv import GetParameters

    res = call_idempotent(node, GetParameters, f"{target}/get_parameters",
                          GetParameters.Request(names=[name]), timeout)
    return res.values[0].double_value if res.values else None


def test_two_robots_in_one_domain_keep_to_their_own(tmp_path):
    from nav_msgs.msg import Odometry

    topics = {}
    for ns in SCENARIOS:
        topics.update({f"/{ns}/reference": PolarReference, f"/{ns}/sim/true_pose": Odometry,
                       f"/{ns}/controller_state": ControllerState})
    listener = Listener(DOMAIN, topics)
    procs = []
    try:
        for ns, scenario in SCENARIOS.items():
            extra = ["--record", tmp_path / "bag"] if ns == "r1" else []
            procs.append(start([executable("bringup"), "--sim", "--namespace", ns,
                                "--status-period", "0",
                                "-p", f"trajectory_node:scenario:={scenario}", *extra],
                               DOMAIN, log_path=tmp_path / f"{ns}.log"))

        def both_running():
            return all(any(m.status == ControllerState.STATUS_RUNNING
                           for _, m in listener.get(f"/{ns}/controller_state")[-5:])
                       for ns in SCENARIOS)

        assert wait_for(both_running, 40.0), [(tmp_path / f"{ns}.log").read_text()
                                              for ns in SCENARIOS]
        time.sleep(SETTLE_S + JUDGED_S)
        # Judged on what came while both ran: a stop puts 0 V on while the reference runs on.
        records = listener.get_all()
        graph = listener.node
        ramps = {ns: get_parameter(graph, f"/{ns}/trajectory_node", "start_ramp_s")
                 for ns in SCENARIOS}
        nodes = set(graph.get_node_names_and_namespaces())
        names = {t for t, _ in graph.get_topic_names_and_types()}
        services = {s for s, _ in graph.get_service_names_and_types()}
        for proc in procs:
            os.kill(proc.pid, signal.SIGINT)
        for proc in procs:
            assert proc.wait(30) == 0, proc.args
    finally:
        listener.close()
        for proc in procs:
            stop(proc)
    # Both graphs, each wholly under its namespace; nothing of theirs left at the root.
    for ns in SCENARIOS:
        assert {(n, f"/{ns}") for n in NODES} <= nodes, nodes
        assert {f"/{ns}/{t}" for t in TOPICS} <= names, names
        assert {f"/{ns}/hardware_node/estop", f"/{ns}/trajectory_node/start"} <= services
    assert not {f"/{t}" for t in TOPICS} & names
    assert not {n for n, ns in nodes if ns == "/"} & set(NODES)
    # The params file's node sections reached the namespaced nodes: config/sim.yaml's
    # trajectory_node start_ramp_s is 2 s, the node's default 0.
    assert ramps == {"r1": 2.0, "r2": 2.0}, ramps
    truths, refs = {}, {}
    for ns, scenario in SCENARIOS.items():
        ref = [(stamp(m), m) for _, m in records[f"/{ns}/reference"]]
        truth = [(stamp(m), m) for _, m in records[f"/{ns}/sim/true_pose"]]
        assert ref and truth, ns
        # Its own parameters reached it (the scenario), and its own frames.
        assert {m.name for _, m in ref} == {scenario}
        assert {m.header.frame_id for _, m in ref} == {f"{ns}/odom"}
        assert {(m.header.frame_id, m.child_frame_id) for _, m in truth} == {
            (f"{ns}/odom", f"{ns}/base_link")}
        t_run = min(stamp(m) for _, m in records[f"/{ns}/controller_state"]
                    if m.status == ControllerState.STATUS_RUNNING)
        truths[ns] = [(t, m) for t, m in truth if t > t_run + SETTLE_S]
        refs[ns] = ref
        assert len(truths[ns]) > 100, (ns, len(truths[ns]))
    for ns, other in (("r1", "r2"), ("r2", "r1")):
        own = distances(truths[ns], refs[ns])
        far = distances(truths[ns], refs[other])
        rms = math.sqrt(sum(d * d for d in own) / len(own))
        print(f"{ns}: rms {rms * 1e3:.2f} mm from its own reference, "
              f"min {min(far) * 1e3:.0f} mm from the other's")
        assert rms < OWN_BOUND_M, (ns, rms)
        assert min(far) > OTHER_MIN_M, (ns, min(far))
    _check_bag(tmp_path / "bag", tmp_path / "report")


def _check_bag(bag, out):
    """r1's bag: only r1's topics (and the shared /diagnostics); bag_report finds r1."""
    from rosbags.rosbag2 import Reader

    with Reader(bag) as reader:
        recorded = {c.topic for c in reader.connections}
    assert {t for t in recorded if not t.startswith("/r1/")} == {"/diagnostics"}, recorded
    rep = subprocess.run([str(executable("bag_report")), str(bag), "--out", str(out),
                          "--settle-time", str(SETTLE_S)],
                         capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stdout + rep.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["diverged"] is False
    assert metrics["rms_position_error_m"] < OWN_BOUND_M
