"""The robot watched and driven from a second host, over a real link (test/netns.py).

Two network namespaces on this machine joined by a veth pair stand for the
robot PC and a laptop; DDS discovers across the pair (SUBNET inside the two
namespaces only), and ``ip link set ... down`` is the cable pulled out.

- A monitor on the laptop sees the robot's nodes, echoes ``polar_pose`` at the
  hardware's rate and calls ``hardware_node/estop``: the robot's wheel states
  then show 0 V.
- ``controller_node`` on the laptop, the rest on the robot: cutting the link
  gives 0 V on the robot within ``command_timeout_s`` (0.2 s) + one cycle
  (10 ms) of the last command that crossed it (the hardware node's own write
  log, same system clock); restoring it must not make the robot lurch to
  catch up with the reference that ran on meanwhile: peak true speed (the sim
  backend's ``sim/true_pose`` twist) at most 1.5 times the path speed.

A 60 ms margin covers the 5-15 ms stalls of these shared machines, as in
test_graph_kill.py. Skipped, loudly, only where neither root nor an
unprivileged user namespace allows network namespaces.
"""

import json
import math
import time

import pytest

from netns import two_hosts
from rosproc import REPO, executable, read_writes, stop, wait_for

pytestmark = pytest.mark.graph
PROBE = REPO / "test" / "netns_probe.py"
CONFIG = REPO / "config"
FILES = ["--params-file", CONFIG / "platform.yaml", "--params-file", CONFIG / "sim.yaml"]
PERIOD = 0.01           # hardware_node rate_hz 100 (config/sim.yaml)
COMMAND_TIMEOUT = 0.2   # hardware_node command_timeout_s (config/sim.yaml)
MARGIN = 0.06
ZERO = [0.0, 0.0, 0.0]
CUT_S = 1.5             # the reference runs on 1.5 s (~8 cm of the ellipse) meanwhile
AFTER_S = 5.0           # soft start (2 s) and more after the link is back


def read_json(path, proc, log):
    code = proc.wait(90)
    assert code == 0 and path.exists(), log.read_text() if log.exists() else code
    return json.loads(path.read_text())




def test_laptop_monitor_lists_echoes_and_estops_the_robot(tmp_path):
    with two_hosts() as hosts:
        hosts.start("robot", [executable("bringup"), "--sim", "--status-period", "0"], 101,
                    log_path=tmp_path / "bringup.log")
        probe = hosts.start("laptop", [PROBE, "monitor", "--out", tmp_path / "seen.json"], 101,
                            log_path=tmp_path / "probe.log")
        seen = read_json(tmp_path / "seen.json", probe, tmp_path / "probe.log")
        robot_log = (tmp_path / "bringup.log").read_text()
    assert seen["found"], (seen["nodes"], robot_log)
    assert {"hardware_node", "odometry_node", "trajectory_node", "controller_node",
            "bringup_monitor"} <= set(seen["nodes"])
    # The echo: every hardware cycle's pose (reliable, deep queue), in the robot's frame.
    # 1.5 s at 100 Hz is 150 cycles; >= 100 leaves room for a stalled machine.
    echo = seen["echo"]
    cycles = [e["cycle"] for e in echo]
    assert len(echo) >= 100, len(echo)
    assert len(set(cycles)) >= 0.95 * (cycles[-1] - cycles[0] + 1), cycles
    assert {e["frame"] for e in echo} == {"odom"}
    # The hardware's own stamps step by its period: the echo carries the 100 Hz stream.
    steps = sorted(b["stamp"] - a["stamp"] for a, b in zip(echo, echo[1:])
                   if b["cycle"] == a["cycle"] + 1)
    assert steps[len(steps) // 2] == pytest.approx(PERIOD, abs=0.002)
    # The e-stop, called from the laptop, answered; read after the answer, 0 V.
    assert seen["estop"] is not None and seen["estop"]["success"], seen["estop"]
    wheels = seen["wheels"]
    before = [w for w in wheels if w["stamp"] < seen["estop_sent"]]
    after = [w for w in wheels if w["stamp"] > seen["estop_answered"]]
    assert any(max(map(abs, w["applied"])) > 0.05 for w in before[-20:]), "never driven"
    assert len(after) >= 10, len(after)
    assert all(w["applied"] == ZERO for w in after), after[:5]


@pytest.fixture(scope="module")
def link_cut(tmp_path_factory):
    """Run the controller on the laptop: drive, cut the link for `CUT_S`, restore, drive."""
    from omni_polar_control.cli.report import read_bag

    tmp = tmp_path_factory.mktemp("link_cut")
    writes = tmp / "writes.log"
    with two_hosts() as hosts:
        def node(host, name, *extra):
            return hosts.start(host, [executable(name), "--ros-args", *FILES, *extra], 102,
                               log_path=tmp / f"{name}.log")

        node("robot", "hardware_node", "-p", f"hardware_node:write_log_path:={writes}")
        node("robot", "odometry_node")
        node("robot", "trajectory_node", "-p", "trajectory_node:autostart:=false")
        rec = hosts.start("robot", [executable("record"), tmp / "bag"], 102,
                          log_path=tmp / "record.log")
        node("laptop", "controller_node")
        # The user on the laptop starts the reference once everything is up.
        start = hosts.start("laptop", [PROBE, "call", "trajectory_node/start", "--out",
                                       tmp / "start.json"], 102, log_path=tmp / "start.log")
        started = read_json(tmp / "start.json", start, tmp / "start.log")
        assert started["response"] and started["response"]["success"], started

        def driven_for(seconds):
            rows = [t for t, v in read_writes(writes) if v != ZERO] if writes.exists() else []
            return bool(rows) and rows[-1] - rows[0] >= seconds

        assert wait_for(lambda: driven_for(3.0), 40.0, interval=0.1), (
            (tmp / "controller_node.log").read_text())
        t_cut = time.time()
        hosts.link(False)
        time.sleep(CUT_S)
        t_up = time.time()
        hosts.link(True)
        time.sleep(AFTER_S)
        stop(rec)  # SIGINT: the bag is closed
    return {"writes": read_writes(writes), "t_cut": t_cut, "t_up": t_up,
            "bag": read_bag(tmp / "bag"), "dir": tmp}


def test_link_cut_gives_zero_volts_within_the_command_timeout(link_cut):
    rows, t_cut, t_up = link_cut["writes"], link_cut["t_cut"], link_cut["t_up"]
    # Driven up to the cut by commands from the laptop...
    assert any(v != ZERO for t, v in rows if t_cut - 0.5 < t <= t_cut), rows[-5:]
    # ...and nothing crossed the link once it was down (in-flight packets aside).
    t_last = max(t for t, v in rows if t < t_up and v != ZERO)
    assert t_last < t_cut + 0.05, ("commands crossed the cut link", t_last - t_cut)
    zeros = [t for t, v in rows if t_last < t < t_up and v == ZERO]
    assert zeros, "0 V was never written while the link was down"
    # The hardware's rule, on its own clock: 0 V within the timeout + one cycle.
    t_zero = zeros[0]
    print(f"0 V {t_zero - t_last:.3f} s after the last command, {t_zero - t_cut:.3f} s "
          "after the cut")
    assert t_zero - t_last <= COMMAND_TIMEOUT + PERIOD + MARGIN, (t_zero - t_last,
                                                                  t_zero - t_cut)
    # It stays at 0 V until the link is back.
    assert all(v == ZERO for t, v in rows if t_zero <= t < t_up)


def speed_of_reference(msg):
    """Path speed [m/s] of a polar reference: |d(x, y)/dt| = hypot(r', r phi')."""
    return math.hypot(msg.z_d_dot[0], msg.z_d[0] * msg.z_d_dot[1])


def test_link_restored_resumes_without_a_lurch(link_cut):
    bag, t_up = link_cut["bag"], link_cut["t_up"]
    path_speed = max(speed_of_reference(m) for _, m in bag["reference"])
    window = [(t, math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y))
              for t, m in bag["sim/true_pose"] if t_up <= t <= t_up + AFTER_S]
    assert window, "no true pose recorded after the link came back"
    # The law runs again on the laptop once the link is back (its state crossed back)...
    running = [t for t, m in bag["controller_state"] if t > t_up and m.status == 1]
    assert running, "the controller never ran again after the link came back"
    # ...and the robot moves again, not merely stands still.
    peak = max(s for _, s in window)
    assert peak > 0.3 * path_speed, (peak, path_speed)
    # The no-lurch rule.
    print(f"after the link came back: peak true speed {peak:.3f} m/s, "
          f"{peak / path_speed:.2f}x the path speed {path_speed:.3f} m/s")
    t_peak = next(t for t, v in window if v == peak)
    # On failure, what the law was doing around the peak (a rare one seen: 1.55x).
    around = [(round(t - t_up, 3), m.status, m.hold_reason) for t, m in bag["controller_state"]
              if t_peak - 0.3 <= t <= t_peak + 0.05][::5]
    assert peak <= 1.5 * path_speed, (f"peak {peak:.3f} m/s = {peak / path_speed:.2f}x the "
                                      f"path speed {path_speed:.3f} m/s, {t_peak - t_up:.3f} s "
                                      f"after the link came back; controller (t, status, "
                                      f"hold) before it: {around}")
