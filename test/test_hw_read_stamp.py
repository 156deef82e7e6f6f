"""A reading is stamped when its counters latch: `Backend.latch_fraction` of the read in.

Its answer counts as written when the outputs take it: `Backend.apply_fraction` of
the write in (the end of the answer's latency).

The hardware node in this process (no executor: its cycle is called by hand),
the sim backend's read slowed to 20 ms. Stamped after the read, as it once
was, a preemption inside the read made the stamp late for the counts (on a
loaded machine the law then carried its reference past the robot).
"""

import time

import pytest

pytestmark = pytest.mark.ros
READ_S = 0.02


@pytest.fixture
def node():
    import rclpy
    from rclpy.parameter import Parameter

    from omni_polar_hw.hardware_node import OK, HardwareNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=58)
    hw = HardwareNode(context=ctx, parameter_overrides=[Parameter("backend", value="sim")])
    assert hw.trigger_configure() == OK and hw.trigger_activate() == OK
    yield hw
    hw.trigger_deactivate()
    hw.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _stamp_within_read(hw, fraction):
    """Return (stamp - read start) / read duration of one cycle's wheel state."""
    read = hw.backend.read_counts

    def slow_read():
        time.sleep(READ_S)
        return read()

    hw.backend.read_counts = slow_read
    hw._latch = fraction  # what configure takes from the backend's latch_fraction
    sent = []
    hw.pub_state.publish = sent.append
    before = hw.get_clock().now().nanoseconds * 1e-9
    hw._cycle()
    after = hw.get_clock().now().nanoseconds * 1e-9
    st = sent[-1].header.stamp
    return (st.sec + st.nanosec * 1e-9 - before) / (after - before)


def test_a_register_read_is_stamped_as_it_begins(node):
    from omni_polar_hw.backends.sim import SimBackend

    assert node._latch == SimBackend.latch_fraction == 0.0
    # Before the 20 ms read: within the 1-2 ms of Python ahead of it.
    assert _stamp_within_read(node, 0.0) < 0.2


def test_a_request_to_a_board_is_stamped_half_way(node):
    from omni_polar_hw.backends.serial_bridge import SerialBackend

    assert SerialBackend.latch_fraction == 0.5
    # Half of the 20 ms read in: 10 ms after it began, give or take the Python around it.
    assert 0.35 < _stamp_within_read(node, 0.5) < 0.65


def _applied_within_write(hw, fraction):
    """Return (the write time the answer is booked at - write start) / write duration."""
    write = hw.backend.write_outputs

    def slow_write(cmd):
        time.sleep(READ_S)
        write(cmd)

    hw.backend.write_outputs = slow_write
    hw._apply = fraction  # what configure takes from the backend's apply_fraction
    before = time.monotonic()
    hw._write(hw.cfg.stage.zero())
    after = time.monotonic()
    return (hw._writes._last_write - before) / (after - before)


def test_each_backend_says_when_its_outputs_take_a_write():
    from omni_polar_hw.backends.pio import PioBackend
    from omni_polar_hw.backends.serial_bridge import SerialBackend
    from omni_polar_hw.backends.sim import SimBackend

    # The sim's plant takes the voltage from the instant write_outputs reads its clock;
    # a board sets its outputs on the request's arrival, then acknowledges; a card's
    # register write is done when the call returns.
    assert (SimBackend.apply_fraction, SerialBackend.apply_fraction,
            PioBackend.apply_fraction) == (0.0, 0.5, 1.0)


@pytest.mark.parametrize("fraction", [0.0, 0.5, 1.0])
def test_a_write_is_booked_when_the_outputs_take_it(node, fraction):
    # 20 ms of write: booked at the fraction of it, give or take the Python around it.
    assert abs(_applied_within_write(node, fraction) - fraction) < 0.15


def test_stamps_follow_use_sim_time_set_while_running(node):
    from rclpy.parameter import Parameter

    sent = []
    node.pub_state.publish = sent.append

    def stamp_s():
        node._cycle()
        st = sent[-1].header.stamp
        return st.sec + st.nanosec * 1e-9

    # The node keeps whether ROS time is active (conversions_fields.NodeClock): it must see
    # the switch. With no /clock message yet, ROS time reads 0.
    assert abs(stamp_s() - time.time()) < 1.0
    assert node.set_parameters([Parameter("use_sim_time", value=True)])[0].successful
    assert stamp_s() == 0.0
    assert node.set_parameters([Parameter("use_sim_time", value=False)])[0].successful
    assert abs(stamp_s() - time.time()) < 1.0
