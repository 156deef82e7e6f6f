"""Ages hold across hosts: the command timeout and the stale-input rule with clocks 0.5 s apart.

Two graphs at once (four processes each, ``config/sim.yaml``), one per offset.
The robot's host is emulated ``OFFSET`` s ahead of the controller's: the
hardware and trajectory nodes stamp ``+OFFSET`` (``stamp_offset_s``; the
odometry copies the hardware's stamps), the controller ``-OFFSET``. So the
controller sees its inputs ``OFFSET`` s from its clock and the hardware the
commands ``OFFSET`` s the other way. With the stamps judged against the local
clock (the old rule), +0.5 s made every command 0.5 s old (the hardware timed
them all out) and -0.5 s every input (the controller held). Judged by arrival:

1. With inputs flowing nothing holds: the controller RUNNING and the hardware
   without a command timeout, for 1 s.
2. The stale-input rule acts on time: the trajectory process stopped, the
   controller holds (INPUT_STALE) more than ``input_timeout_s`` (0.1 s) after the
   last reference was sent and within 0.1 s + 60 ms (watchdog every 25 ms, a
   cycle, stalls of 5-15 ms).
3. The command timeout acts on time: the controller process stopped, the
   hardware's first wheel state with ``FAULT_COMMAND_TIMEOUT`` (0 V applied) comes
   ``command_timeout_s`` (0.2 s) after the last command was sent, within one cycle
   (10 ms) + 40 ms.

Times are the nodes' own stamps with the known offsets taken off (one machine,
one clock underneath), never this test's timing.

A stop is judged only when the node that must act ran through it: its own
messages (and the samples it acts on) stamped with no gap over ``RAN_GAP``.
On two loaded cores with two graphs at once, a node was seen silent for the
whole 0.5 s stop of another (its cycle count consecutive across the gap): gdb
showed its publish waiting for the stopped process's Fast DDS shared-memory
port lock (docs/realtime.md). A rule cannot be seen acting in a process that did
not run. Each part tries up
to ``ROUNDS`` stops and at least one must be judged; every judged one must pass.
"""

import os
import signal
import time

import pytest

from rosproc import Listener, executable, start, stop, wait_for

pytestmark = pytest.mark.graph
DOMAINS = {+0.5: 171, -0.5: 172}
PARAMS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                      "config", "sim.yaml")
INPUT_TIMEOUT = 0.1    # controller input_timeout_s (config/sim.yaml)
COMMAND_TIMEOUT = 0.2  # hardware command_timeout_s (config/sim.yaml)
REF_PERIOD = 0.01      # 1 / trajectory_node rate_hz (config/sim.yaml)
RAN_GAP = 0.04         # [s] the largest gap in a node's stamps that counts as running
ROUNDS = 4             # stops tried per part until one is judged


def _t(msg):
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _ran(times, t0, t1):
    """Return True when ``times`` [s] cover ``[t0, t1]`` with no gap over ``RAN_GAP``."""
    inside = sorted(t for t in times if t0 - RAN_GAP < t < t1 + RAN_GAP)
    edges = [t0, *inside, t1]
    return bool(inside) and all(b - a <= RAN_GAP for a, b in zip(edges, edges[1:]))


class OffsetGraph:
    """The four nodes with the robot's stamps ``offset`` s ahead of the controller's."""

    def __init__(self, offset, log_dir):
        from omni_polar_msgs.msg import (
            ControllerState,
            PolarPose,
            PolarReference,
            WheelState,
            WheelVoltages,
        )

        self.offset = offset
        self.domain = DOMAINS[offset]
        shift = {"hardware_node": offset, "trajectory_node": offset,
                 "controller_node": -offset, "odometry_node": None}
        self.procs = {}
        for name, off in shift.items():
            extra = [] if off is None else ["-p", f"stamp_offset_s:={off}"]
            self.procs[name] = start(
                [executable(name), "--ros-args", "--params-file", PARAMS, *extra],
                self.domain, log_path=os.path.join(log_dir, f"{name}_{self.domain}.log"))
        self.listener = Listener(self.domain, {
            "controller_state": ControllerState, "reference": PolarReference,
            "wheel_states": WheelState, "wheel_voltage_cmd": WheelVoltages,
            "polar_pose": PolarPose})
        self.log_dir = log_dir

    def close(self):
        for p in self.procs.values():
            try:
                os.kill(p.pid, signal.SIGCONT)
            except OSError:
                pass
        self.listener.close()
        for p in self.procs.values():
            stop(p)

    def logs(self):
        out = []
        for name in self.procs:
            path = os.path.join(self.log_dir, f"{name}_{self.domain}.log")
            with open(path) as f:
                out.append(f"--- {name}\n" + f.read()[-2000:])
        return "\n".join(out)

    def running_for(self, seconds):
        """Return True once the controller ran, no hold, for ``seconds`` (its stamps)."""
        from omni_polar_msgs.msg import ControllerState

        states = self.listener.get("controller_state")
        if not states or time.monotonic() - states[-1][0] > 0.3:
            return False
        t_end = _t(states[-1][1])
        window = [m for _, m in states if _t(m) > t_end - seconds]
        return _t(states[0][1]) < t_end - seconds and all(
            m.status == ControllerState.STATUS_RUNNING for m in window)

    def heard_past(self, t_wall, *topics):
        """Wait until each ``(topic, shift)`` was heard stamped (+ shift) 0.2 s past ``t_wall``.

        A starved listener hears messages late: judge a stop only from a complete record.
        """
        def caught_up():
            return all(any(_t(m) + shift > t_wall + 0.2 for _, m in self.listener.get(topic))
                       for topic, shift in topics)
        assert wait_for(caught_up, 15.0), self.logs()

    def stop_for(self, name, seconds):
        """SIGSTOP the process ``name`` for ``seconds``.

        Returns the records heard before the stop and the wall time of the SIGCONT.
        """
        before = self.listener.get_all()
        pid = self.procs[name].pid
        os.kill(pid, signal.SIGSTOP)
        time.sleep(seconds)
        t_cont = time.time()
        os.kill(pid, signal.SIGCONT)
        return before, t_cont


@pytest.fixture(scope="module")
def graphs(tmp_path_factory):
    log_dir = str(tmp_path_factory.mktemp("clock_offset"))
    made = []
    try:
        for off in DOMAINS:
            made.append(OffsetGraph(off, log_dir))
        yield {g.offset: g for g in made}
    finally:
        for g in made:
            g.close()


def _judge_reference_stop(g, offset):
    """Stop the trajectory node 0.5 s; return None (not judged) or the failures found."""
    from omni_polar_msgs.msg import ControllerState

    _, t_cont = g.stop_for("trajectory_node", 0.5)
    g.heard_past(t_cont, ("reference", -offset), ("controller_state", offset))
    # The last reference sent before the SIGCONT, from everything heard by now (the
    # listener, starved, may hear a message late; at the stop it may not have yet).
    t_last_ref = max(_t(m) - offset for _, m in g.listener.get("reference")
                     if _t(m) - offset < t_cont)                   # sent, the one clock
    states = [(_t(m) + offset, m) for _, m in g.listener.get("controller_state")
              if t_last_ref - 1.0 < _t(m) + offset < t_cont + 1.0]
    # The controller and the samples it steps on (hardware, odometry) all ran.
    if not (_ran([t for t, _ in states], t_last_ref, t_cont)
            and all(_ran([_t(m) - offset for _, m in g.listener.get(topic)], t_last_ref, t_cont)
                    for topic in ("wheel_states", "polar_pose"))):
        return None
    states = [(t, m) for t, m in states if t_last_ref < t < t_cont]
    holds = [t for t, m in states if m.status == ControllerState.STATUS_HOLD_ZERO]
    reasons = {m.hold_reason for _, m in states if m.status == ControllerState.STATUS_HOLD_ZERO}
    if not holds:
        return ["no hold while the reference was stopped", g.logs()]
    failures = []
    if ControllerState.HOLD_INPUT_STALE not in reasons:
        failures.append(f"hold reasons {reasons}")
    # It arrived after it was sent, and the rule is "arrived longer ago than 0.1 s": no hold
    # before that, and no law step after it until the trajectory is back. (Judged from both
    # sides, so a controller_state the listener lost cannot pass a late hold.) The last
    # reference sent may never reach the controller: the trajectory node is stopped right
    # after it, and a lost sample is not resent by a stopped writer. The hold then counts
    # from the one before, a reference period earlier (96.7 and 97.2 ms seen in CI runs).
    if not holds[0] - t_last_ref > INPUT_TIMEOUT - REF_PERIOD - 1e-3:
        failures.append(f"hold {holds[0] - t_last_ref:.4f} s after the last reference")
    late = [t - t_last_ref for t, m in states if m.status == ControllerState.STATUS_RUNNING
            and t - t_last_ref > INPUT_TIMEOUT + 0.06]
    if late:
        failures.append(f"law steps after the timeout: {late}")
    return failures


def _judge_command_stop(g, offset):
    """Stop the controller 0.5 s; return None (not judged) or the failures found."""
    from omni_polar_msgs.msg import WheelState

    _, t_cont = g.stop_for("controller_node", 0.5)
    g.heard_past(t_cont, ("wheel_voltage_cmd", offset), ("wheel_states", -offset))
    t_last_cmd = max(_t(m) + offset for _, m in g.listener.get("wheel_voltage_cmd")
                     if _t(m) + offset < t_cont)                   # sent, the one clock
    states = [(_t(m) - offset, m) for _, m in g.listener.get("wheel_states")]
    # The hardware ran through the stop and took commands up to it.
    before = [m for t, m in states if t_last_cmd - 0.1 < t <= t_last_cmd]
    if not (_ran([t for t, _ in states], t_last_cmd, t_cont) and before
            and not any(m.faults & WheelState.FAULT_COMMAND_TIMEOUT for m in before)):
        return None
    after = [(t, m) for t, m in states if t_last_cmd < t < t_cont]
    timed_out = [(t, m) for t, m in after if m.faults & WheelState.FAULT_COMMAND_TIMEOUT]
    if not timed_out:
        return ["no command timeout while the controller was stopped", g.logs()]
    t_zero, first = timed_out[0]
    failures = []
    if list(first.applied_voltage) != [0.0, 0.0, 0.0]:
        failures.append(f"first timed-out state applies {list(first.applied_voltage)}")
    # Not before command_timeout_s, and from one cycle + 40 ms after it every state heard
    # (best effort: the listener may miss some) shows the timeout and 0 V.
    if not t_zero - t_last_cmd > COMMAND_TIMEOUT - 0.01:
        failures.append(f"timeout {t_zero - t_last_cmd:.4f} s after the last command")
    late = [(round(t - t_last_cmd, 3), m.faults) for t, m in after
            if t - t_last_cmd > COMMAND_TIMEOUT + 0.05
            and not (m.faults & WheelState.FAULT_COMMAND_TIMEOUT
                     and list(m.applied_voltage) == [0.0, 0.0, 0.0])]
    if late:
        failures.append(f"states without the timeout after it: {late}")
    return failures


def _rounds(g, judge, offset):
    """Stop up to ``ROUNDS`` times until one is judged; return the judged one's failures."""
    for _ in range(ROUNDS):
        assert wait_for(lambda: g.running_for(0.5), 15.0), g.logs()
        failures = judge(g, offset)
        if failures is not None:
            return failures
    pytest.fail(f"none of {ROUNDS} stops judged: a node did not run through any\n{g.logs()}")


@pytest.mark.parametrize("offset", list(DOMAINS))
def test_ages_hold_with_clocks_apart(graphs, offset):
    from omni_polar_msgs.msg import WheelState

    g = graphs[offset]
    # 1. Inputs flowing: the controller drives and keeps driving, the hardware takes it.
    assert wait_for(lambda: g.running_for(1.0), 40.0), g.logs()
    # The listener's match of a topic may complete only at the next discovery announcement
    # (~3 s; seen after another graph test in the same process): wait for 50 of each.
    assert g.listener.wait_all(15.0, count=50), g.logs()

    def taking_commands():
        ws = g.listener.get("wheel_states")[-50:]
        return len(ws) == 50 and not any(
            m.faults & WheelState.FAULT_COMMAND_TIMEOUT for _, m in ws) and any(
            max(abs(v) for v in m.applied_voltage) > 0.05 for _, m in ws)
    # 50 states in a row (0.5 s) with the commands taken; judged on the old rule, every
    # command was 0.5 s old at +0.5 s. A starved graph can miss commands for a while.
    assert wait_for(taking_commands, 15.0), \
        [m.faults for _, m in g.listener.get("wheel_states")[-50:]]

    # 2. The reference stops: the controller holds, input_timeout_s after the last one sent.
    assert _rounds(g, _judge_reference_stop, offset) == []
    assert wait_for(lambda: g.running_for(0.5), 15.0), g.logs()
    # 3. The commands stop: the hardware writes 0 V command_timeout_s after the last one.
    assert _rounds(g, _judge_command_stop, offset) == []
