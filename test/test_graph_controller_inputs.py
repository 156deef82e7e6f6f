"""controller_node alone, fed by this test over real DDS: bad inputs never move the motors.

The test publishes polar_pose, wheel_states and reference at 100 Hz from its
own process and records wheel_voltage_cmd. A valid set (robot 5 cm short of
a regulation goal) must give a non-zero command — so the zero checks below
can fail. Then each bad input in turn (NaN, inf, wrong frame, old stamp) is
published instead of the good one; every command the controller stamped from
50 ms after the first bad input was published (two periods of slack for the
message in flight) must be exactly 0 V. Judged on the controller's stamps (each
command carries the time its cycle judged the inputs) and the instant this test
published the bad input, not on when this process heard the commands: a starved
listener hears late, and a command stamped before the switch would look late.
"""

import math
import threading
import time

import pytest

from omni_polar_msgs.msg import PolarPose, PolarReference, WheelState, WheelVoltages
from rosproc import Listener, executable, start, stop, wait_for

DOMAIN = 21
pytestmark = pytest.mark.graph


def _now_stamp(offset=0.0):
    from builtin_interfaces.msg import Time

    t = time.time() + offset
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def _stamp_s(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def good():
    pose = PolarPose(r=0.2, phi=0.0, theta=math.pi / 2, x=0.2, y=0.0)
    pose.header.frame_id = "odom"
    wheels = WheelState(angle=[0.0, 0.0, 0.0], velocity=[0.0, 0.0, 0.0])
    wheels.header.frame_id = "base_link"
    ref = PolarReference(kind=PolarReference.KIND_REGULATION, z_d=[0.25, 0.0, math.pi / 2],
                         z_d_dot=[0.0, 0.0, 0.0], z_d_ddot=[0.0, 0.0, 0.0], feasible=True,
                         name="test-goal", path_parameter=math.nan)
    ref.header.frame_id = "odom"
    return {"pose": pose, "wheels": wheels, "ref": ref}


def bad_cases():
    def case(slot, mutate, offset=0.0):
        return slot, mutate, offset

    return {
        "pose NaN r": case("pose", lambda m: setattr(m, "r", math.nan)),
        "pose inf theta": case("pose", lambda m: setattr(m, "theta", math.inf)),
        "pose wrong frame": case("pose", lambda m: setattr(m.header, "frame_id", "map")),
        "pose old stamp": case("pose", lambda m: None, -1.0),
        "wheels NaN speed": case("wheels", lambda m: m.velocity.__setitem__(1, math.nan)),
        "wheels old stamp": case("wheels", lambda m: None, -1.0),
        "reference NaN rate": case("ref", lambda m: m.z_d_dot.__setitem__(0, math.nan)),
        "reference inf accel": case("ref", lambda m: m.z_d_ddot.__setitem__(2, math.inf)),
        "reference wrong frame": case("ref", lambda m: setattr(m.header, "frame_id", "map")),
        "reference old stamp": case("ref", lambda m: None, -1.0),
    }


def input_publishers(node):
    """Return the publishers of the controller's three inputs on ``node``, by slot."""
    return {"pose": node.create_publisher(PolarPose, "polar_pose", 10),
            "wheels": node.create_publisher(WheelState, "wheel_states", 10),
            "ref": node.create_publisher(PolarReference, "reference", 10)}


class Feeder:
    """Publishes the three inputs at 100 Hz; ``bad`` selects a corrupted one."""

    def __init__(self, listener):
        self.pubs = input_publishers(listener.node)
        self.bad = None
        self.first_bad = None  # wall time [s] after the first bad set was published
        self.run = True
        self.thread = threading.Thread(target=self.loop, daemon=True)
        self.thread.start()

    def loop(self):
        while self.run:
            msgs = good()
            offsets = {"pose": 0.0, "wheels": 0.0, "ref": 0.0}
            bad = self.bad
            if bad is not None:
                slot, mutate, offset = bad
                mutate(msgs[slot])
                offsets[slot] = offset
            for slot, msg in msgs.items():
                msg.header.stamp = _now_stamp(offsets[slot])
                self.pubs[slot].publish(msg)
            if bad is not None and self.first_bad is None:
                self.first_bad = time.time()
            time.sleep(0.01)


def test_bad_inputs_never_give_a_nonzero_command(tmp_path):
    proc = start([executable("controller_node"), "--ros-args", "-p", "controller:=robust",
                  "-p", "preset:=practical", "-p", "input_timeout_s:=0.1"], DOMAIN,
                 log_path=tmp_path / "controller.log")
    listener = Listener(DOMAIN, {"wheel_voltage_cmd": WheelVoltages})
    feeder = Feeder(listener)
    try:
        def nonzero_recent():
            recs = listener.get("wheel_voltage_cmd")[-5:]
            return len(recs) == 5 and all(max(abs(v) for v in m.voltage) > 0.1
                                          for _, m in recs)

        assert wait_for(nonzero_recent, 20.0), "valid inputs never gave a non-zero command"
        failures = []
        for name, bad in bad_cases().items():
            feeder.first_bad = None
            feeder.bad = bad
            assert wait_for(lambda: feeder.first_bad is not None, 5.0), name
            time.sleep(0.4)
            t_bad = feeder.first_bad
            cmds = [m for _, m in listener.get("wheel_voltage_cmd") if _stamp_s(m) > t_bad + 0.05]
            nonzero = [list(m.voltage) for m in cmds if any(v != 0.0 for v in m.voltage)]
            if not cmds or nonzero:
                failures.append(f"{name}: {len(cmds)} commands, non-zero: {nonzero[:3]}")
            feeder.bad = None
            assert wait_for(nonzero_recent, 5.0), f"no recovery after {name}"
        assert not failures, failures
    finally:
        feeder.run = False
        feeder.thread.join(1.0)
        listener.close()
        stop(proc)


def test_the_law_compares_the_pose_with_the_reference_at_the_pose_stamp(tmp_path):
    # The pose is stamped 30 ms before the reference it is published with (as when the
    # counters were read a while before the trajectory ticked); the reference moves at
    # phi_d' = 0.5 rad/s. Carried to the pose's instant, phi_d = 0.5 * (-0.03) rad, so the
    # error the law sees is phi - phi_d = 0 + 0.015 = +0.015 rad (+-0.005 when the latest
    # pose and reference come from neighbouring 10 ms rounds). Carried to the cycle's own
    # time instead (the old rule) it was -0.5 * (now - t_ref), between about -0.01 and 0.
    # Free-running: the law steps on a timer, after all three of a round arrived. (Sample-
    # triggered it steps when a pose arrives, before that round's reference, which this
    # feeder restarts at phi_d = 0 each round; the carry is the same code in both modes.)
    from omni_polar_msgs.msg import ControllerState

    proc = start([executable("controller_node"), "--ros-args", "-p", "controller:=robust",
                  "-p", "preset:=practical", "-p", "input_timeout_s:=0.1",
                  "-p", "soft_start_time_s:=0.0", "-p", "sync:=free_running"], DOMAIN + 1,
                 log_path=tmp_path / "controller.log")
    listener = Listener(DOMAIN + 1, {"controller_state": ControllerState})
    pubs = input_publishers(listener.node)
    run = {"on": True}

    def loop():
        while run["on"]:
            msgs = good()
            ref = msgs["ref"]
            ref.kind, ref.z_d_dot = PolarReference.KIND_TRACKING, [0.0, 0.5, 0.0]
            t = time.time()
            for slot, offset in (("pose", -0.03), ("wheels", -0.03), ("ref", 0.0)):
                msgs[slot].header.stamp = _now_stamp(offset - (time.time() - t))
                pubs[slot].publish(msgs[slot])
            time.sleep(0.01)

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        def running():
            return [m for _, m in listener.get("controller_state")
                    if m.status == ControllerState.STATUS_RUNNING]

        log = tmp_path / "controller.log"
        assert wait_for(lambda: len(running()) > 60, 20.0), log.read_text()
        errors = sorted(m.pose_error[1] for m in running()[-50:])
        assert errors[len(errors) // 2] == pytest.approx(0.015, abs=0.004), errors
        assert all(m.pose_error[0] == pytest.approx(-0.05) for m in running()[-50:])
    finally:
        run["on"] = False
        thread.join(1.0)
        listener.close()
        stop(proc)


def test_a_controller_that_fell_behind_answers_the_newest_pose(tmp_path):
    # The controller is stopped (SIGSTOP: a stall, a starved core) while five readings
    # (cycles c+1 .. c+5, 2 ms apart) arrive, then continued 30 ms later, well inside
    # input_timeout_s. Its pose subscription keeps one sample: it steps on cycle c+5 and
    # answers that, not five old ones in turn (each of which the hardware would refuse as
    # stale, the newest of them only after four law steps). One early take of c+1 while
    # its DDS thread was still reading the burst is allowed: at most two answered, and
    # the newest among them. Best-effort samples to a stopped process may be dropped in
    # transport (a CI run on a starved machine heard nothing of one burst for 3 s, and
    # its reliable reference 2.4 s late, by a retransmission): a round in which the
    # newest was not answered is not judged, more than two answers always fail, and
    # three of at most six rounds must be judged.
    import os
    import signal

    proc = start([executable("controller_node"), "--ros-args", "-p", "controller:=robust",
                  "-p", "preset:=practical", "-p", "input_timeout_s:=0.1"], DOMAIN + 2,
                 log_path=tmp_path / "controller.log")
    listener = Listener(DOMAIN + 2, {"wheel_voltage_cmd": WheelVoltages})
    pubs = input_publishers(listener.node)
    run = {"on": True, "paused": False, "cycle": 0}
    lock = threading.Lock()

    def send(cycle):
        msgs = good()
        msgs["pose"].cycle = msgs["wheels"].cycle = cycle
        for slot in ("ref", "wheels", "pose"):
            msgs[slot].header.stamp = _now_stamp()
            pubs[slot].publish(msgs[slot])

    def loop():
        while run["on"]:
            with lock:
                if not run["paused"]:
                    run["cycle"] += 1
                    send(run["cycle"])
            time.sleep(0.01)

    def answered_since(cycle):
        return {m.reading_cycle for _, m in listener.get("wheel_voltage_cmd")
                if m.reading_cycle > cycle}

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()
    try:
        log = tmp_path / "controller.log"
        assert wait_for(lambda: len(answered_since(0)) > 50, 20.0), log.read_text()
        judged = 0
        for _ in range(6):
            if judged == 3:
                break
            with lock:
                run["paused"] = True
                first = run["cycle"] + 1
            time.sleep(0.02)  # the last loop cycle answered
            os.kill(proc.pid, signal.SIGSTOP)
            try:
                for k in range(5):
                    send(first + k)
                    time.sleep(0.002)
                time.sleep(0.03)
            finally:
                os.kill(proc.pid, signal.SIGCONT)
            # The feeder stays paused: nothing newer than the burst can be answered. A
            # starved listener (the full suite, a busy core) heard the answer after 0.3 s.
            wait_for(lambda f=first: f + 4 in answered_since(f - 1), 3.0)
            time.sleep(0.05)  # an answer to an older one of the burst would be out by now
            burst = answered_since(first - 1)
            assert len(burst) <= 2, (first, sorted(burst))  # never old ones in turn
            judged += first + 4 in burst
            with lock:
                run["cycle"] = first + 4
                run["paused"] = False
            assert wait_for(lambda f=first: len(answered_since(f + 4)) > 20, 5.0)
        assert judged == 3, f"only {judged} bursts answered in 6 rounds"
    finally:
        run["on"] = False
        thread.join(1.0)
        listener.close()
        stop(proc)
