"""The backend's idle call runs between reads, at its phase of the period after one.

The sim backend integrates its plant there, to the next read's instant when only
a stop can be written before it, so the read on the sample's path has nothing
left to integrate. The hardware node at 50 Hz on the sim backend, spun by an
executor of its own context for 0.7 s.
"""

import time

import pytest

pytestmark = pytest.mark.ros
RATE_HZ = 50.0


@pytest.mark.parametrize("sync", ["free_running", "sample_triggered"])
def test_idle_runs_once_between_reads_at_its_phase(sync):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from omni_polar_hw.hardware_node import IDLE_PHASE, OK, HardwareNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=59)
    hw = HardwareNode(context=ctx, parameter_overrides=[
        Parameter("backend", value="sim"), Parameter("rate_hz", value=RATE_HZ),
        Parameter("sync", value=sync)])
    events = []
    try:
        assert hw.trigger_configure() == OK
        backend = hw.backend
        read, idle = backend.read_counts, backend.idle

        def logged_read():
            events.append(("read", time.monotonic()))
            return read()

        def logged_idle(next_read=None):
            events.append(("idle", time.monotonic(), backend.t, next_read))
            idle(next_read)

        backend.read_counts, backend.idle = logged_read, logged_idle
        assert hw.trigger_activate() == OK
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(hw)
        end = time.monotonic() + 0.7
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.01)
        hw.trigger_deactivate()
        after = len(events)
        executor.spin_once(timeout_sec=0.1)
        assert len(events) == after  # deactivated: no idle call left behind
    finally:
        hw.destroy_node()
        rclpy.try_shutdown(context=ctx)
    reads = [e[1] for e in events if e[0] == "read"][1:]  # the first is activate's zero
    between = [0] * (len(reads) - 1)
    phases = []
    for e in events:
        if e[0] != "idle":
            continue
        k = sum(1 for r in reads if r <= e[1]) - 1
        if 0 <= k < len(between):
            between[k] += 1
            phases.append((e[1] - reads[k]) * RATE_HZ)
    assert len(reads) >= 20  # 35 expected in 0.7 s
    # One idle per read interval, never two (a late one is not made up twice).
    assert max(between) == 1 and sum(between) >= 0.8 * len(between)
    # At its phase: 0.92 of 20 ms is 18.4 ms after the read (median; a stall moves a few).
    phases.sort()
    assert IDLE_PHASE - 0.15 < phases[len(phases) // 2] < IDLE_PHASE + 0.15
    given = [(e[1], e[3]) for e in events if e[0] == "idle" and e[1] > reads[0]]
    if sync == "sample_triggered":
        # No controller: after the first read the newest reading is never answered, so
        # an answer may still come before the next read: the plant goes to now only.
        assert all(nxt is None for _, nxt in given)
        return
    # Free-running only the cycle writes (after its read): the next read's instant is
    # given, 1 - IDLE_PHASE of a period on (1.6 ms), and the read comes at it, or a
    # wake-up later (median; within 1 ms but where a stall moved one). The median was
    # 2.9 ms once in a CI proof run on a loaded machine: 2.5 ms of margin, still far from
    # none (0) or a period (20 ms).
    known = [(t, nxt) for t, nxt in given if nxt is not None]
    assert len(known) >= 0.8 * len(given)  # not before the loop's timer exists
    ahead = sorted(nxt - t for t, nxt in known)
    assert ahead[len(ahead) // 2] == pytest.approx((1.0 - IDLE_PHASE) / RATE_HZ, abs=0.0025)
    late = sorted(min((r - nxt for r in reads if r >= nxt - 1e-4), default=1.0)
                  for _, nxt in known)
    assert -1e-4 <= late[len(late) // 2] < 0.001


def test_an_exception_in_the_idle_call_stops_the_motors():
    import rclpy
    from rclpy.parameter import Parameter

    from omni_polar_hw.hardware_node import OK, HardwareNode
    from omni_polar_hw.safety import Fault

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=59)
    hw = HardwareNode(context=ctx, parameter_overrides=[
        Parameter("backend", value="sim"), Parameter("exit_on_error", value=False)])
    try:
        assert hw.trigger_configure() == OK and hw.trigger_activate() == OK
        written = []
        write = hw.backend.write_outputs

        def logged(cmd):
            written.append(tuple(cmd.volts))
            write(cmd)

        def broken(next_read=None):
            raise ZeroDivisionError("a bug in the plant")

        hw.backend.write_outputs, hw.backend.idle = logged, broken
        hw._idle()  # as its timer calls it
        # Faulted like the loop: 0 V written, the fault latched, the loop stopped.
        assert written and written[-1] == (0.0, 0.0, 0.0)
        assert hw._timer is None and hw._idle_timers == []
        assert "idle call" in hw._fault_text and hw.gate.latched & Fault.BACKEND
    finally:
        hw.destroy_node()
        rclpy.try_shutdown(context=ctx)
