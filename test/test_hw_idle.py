"""The backend's idle call runs between reads, at its phase of the period after one.

The sim backend integrates its plant there, so the read on the sample's path
integrates only the rest of the period. The hardware node at 50 Hz on the
sim backend, spun by an executor of its own context for 0.7 s.
"""

import time

import pytest

pytestmark = pytest.mark.ros
RATE_HZ = 50.0


def test_idle_runs_once_between_reads_at_its_phase():
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from omni_polar_hw.hardware_node import IDLE_PHASE, OK, HardwareNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=59)
    hw = HardwareNode(context=ctx, parameter_overrides=[
        Parameter("backend", value="sim"), Parameter("rate_hz", value=RATE_HZ)])
    events = []
    try:
        assert hw.trigger_configure() == OK
        backend = hw.backend
        read, idle = backend.read_counts, backend.idle

        def logged_read():
            events.append(("read", time.monotonic()))
            return read()

        def logged_idle():
            events.append(("idle", time.monotonic(), backend.t))
            idle()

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
            written.append(tuple(cmd.volts.tolist()))
            write(cmd)

        def broken():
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
