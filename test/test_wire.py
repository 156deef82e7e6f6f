"""The sample path's two messages packed and read by hand (nodes/wire.py), against rclpy.

(And the monitoring's ``nav_msgs/Odometry`` and ``ControllerState``, packed only.)

Both ways: bytes `wire` packs deserialize with ``rclpy.serialization`` into the
message the conversions would have built, and bytes rclpy serializes read back
as the conversions read the message. The frame_id's length moves every field
after it (CDR aligns each to its size), so lengths 0 to 17 are all tried.
And the guard: the fields wire.py declares are the generated classes' (checked at
import), and a declaration that differs from a class's list is refused.
"""

import math
import random
import struct
import types

import pytest

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def ros():
    """Return rclpy's serialization and the message types (imported here: ROS only)."""
    from builtin_interfaces.msg import Time
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message

    from omni_polar_control.nodes import conversions, wire
    from omni_polar_msgs.msg import ControllerState, PolarPose, WheelVoltages

    return types.SimpleNamespace(Time=Time, ser=serialize_message, de=deserialize_message,
                                 conv=conversions, wire=wire, PolarPose=PolarPose,
                                 WheelVoltages=WheelVoltages, Odometry=Odometry,
                                 ControllerState=ControllerState)


FRAMES = ["", "o", "od", "odm", "odom", "robot_1/odom", "base_link", "a" * 17]


def _vec(rng, n=3):
    return tuple(rng.uniform(-1e3, 1e3) for _ in range(n))


def _stamp(ros, rng):
    return ros.Time(sec=rng.randrange(0, 2**31), nanosec=rng.randrange(0, 10**9))


@pytest.mark.parametrize("frame", FRAMES)
def test_pose_bytes_are_the_message_rclpy_serializes(ros, frame):
    rng = random.Random(len(frame))
    for carried in (True, False):
        st, z, rates, xy = _stamp(ros, rng), _vec(rng), _vec(rng), _vec(rng, 2)
        vel = _vec(rng) if carried else None
        cycle, faults = rng.randrange(0, 2**64), rng.randrange(1, 2**32)
        data = ros.wire.pose_bytes(st, frame, cycle, z, rates, xy, vel, faults)
        msg = ros.conv.polar_pose_msg(0.0, z, rates, xy, frame, cycle, st, vel, faults)
        # Equal but for the padding bytes, which rclpy leaves as they were in its buffer.
        assert len(data) == len(ros.ser(msg))
        assert ros.de(data, ros.PolarPose) == msg


@pytest.mark.parametrize("frame", FRAMES)
def test_odometry_bytes_are_the_message_rclpy_serializes(ros, frame):
    # Both frame names move what follows them: each length against a few of the other.
    rng = random.Random(100 + len(frame))
    for child in ("", "b", "base_link", "robot_1/base_link_xy"):
        t = rng.uniform(0.0, 2e9)
        pose, twist = _vec(rng), _vec(rng)
        a = [_vec(rng) for _ in range(3)]
        cov = [[sum(a[i][k] * a[j][k] for k in range(3)) for j in range(3)] for i in range(3)]
        data = ros.wire.odometry_bytes(t, pose, twist, cov, frame, child, 2e-4)
        msg = ros.conv.odometry_msg(t, pose, None, twist, cov, frame, child, 2e-4)
        assert len(data) == len(ros.ser(msg))
        assert ros.de(data, ros.Odometry) == msg


@pytest.mark.parametrize("frame", FRAMES)
def test_controller_state_bytes_are_the_message_rclpy_serializes(ros, frame):
    # Every string and the estimates' count move what follows: lengths 0-17 of each in
    # turn, estimates from none to three, the output absent (zeros), the flags replaced.
    rng = random.Random(200 + len(frame))
    names = ["mass_hat", "j", "coulomb_hat_long_n", "ab"]
    for k in range(6):
        controller, preset = "x" * rng.randrange(18), "p" * rng.randrange(18)
        est = {n: rng.uniform(-10, 10) for n in names[:k % 4]}
        out = None if k == 5 else types.SimpleNamespace(
            pose_error=_vec(rng), eta=_vec(rng), omega_star=_vec(rng), voltage=_vec(rng),
            estimates=est, flags=rng.randrange(2**32), speed_scale=rng.random())
        pose = None if k % 3 == 0 else (rng.uniform(0.0, 2e9), _vec(rng))
        args = (rng.uniform(0.0, 2e9), controller, preset, rng.randrange(4), out,
                rng.random(), rng.randrange(2**64), rng.randrange(2**64), frame,
                rng.randrange(7), pose)
        msg = ros.conv.controller_state_msg(*args)
        flags = 128 if k in (1, 5) else None
        if flags is not None:
            msg.flags = flags
        data = ros.wire.controller_state_bytes(*args, flags=flags)
        assert len(data) == len(ros.ser(msg))
        assert ros.de(data, ros.ControllerState) == msg


def test_the_pose_a_controller_state_carries_reads_back_or_is_none(ros):
    # What the trajectory rejoins on: the pose and its stamp, through the bytes.
    z = (0.25, -7.5, 1.5)
    data = ros.wire.controller_state_bytes(5.0, "adaptive", "practical", 1, None, 1e-4, 0,
                                           3, "odom", 0, (1234.5, z))
    msg = ros.de(data, ros.ControllerState)
    t, got = ros.conv.state_pose_from_msg(msg, "odom")
    assert t == pytest.approx(1234.5, abs=1e-9) and got == z
    assert ros.conv.state_pose_from_msg(msg, "robot_1/odom") is None  # another frame
    msg.pose[1] = math.nan
    assert ros.conv.state_pose_from_msg(msg, "odom") is None
    none_yet = ros.wire.controller_state_bytes(5.0, "adaptive", "practical", 1, None, 1e-4,
                                               0, 3, "odom", 0, None)
    msg = ros.de(none_yet, ros.ControllerState)
    assert (msg.pose_stamp.sec, msg.pose_stamp.nanosec) == (0, 0)
    assert ros.conv.state_pose_from_msg(msg, "odom") is None


@pytest.mark.parametrize("frame", FRAMES)
def test_pose_read_from_bytes_is_the_conversion_of_the_message(ros, frame):
    rng = random.Random(100 + len(frame))
    for carried in (True, False):
        st = _stamp(ros, rng)
        msg = ros.conv.polar_pose_msg(0.0, _vec(rng), _vec(rng), _vec(rng, 2), frame,
                                      rng.randrange(0, 2**64), st,
                                      _vec(rng) if carried else None, rng.randrange(0, 2**32))
        got = ros.wire.pose_sample(ros.ser(msg))
        want = ros.conv.pose_sample_from_msg(msg)
        assert got is not None
        assert got._replace(stamp=None) == want._replace(stamp=None)
        assert (got.stamp.sec, got.stamp.nanosec) == (st.sec, st.nanosec)


@pytest.mark.parametrize("frame", FRAMES)
def test_command_bytes_are_the_message_rclpy_serializes(ros, frame):
    rng = random.Random(200 + len(frame))
    for reading in (_stamp(ros, rng), None):
        t = rng.uniform(0.0, 2e9)
        volts, cycle = _vec(rng), rng.randrange(0, 2**64)
        data = ros.wire.command_bytes(t, volts, frame, reading, cycle)
        msg = ros.conv.wheel_voltages_msg(t, volts, frame, reading, cycle)
        assert len(data) == len(ros.ser(msg))
        assert ros.de(data, ros.WheelVoltages) == msg
        # And read back as the hardware reads the message.
        assert ros.wire.answer(data) == ros.conv.answer_from_msg(msg)
        assert ros.wire.answer(ros.ser(msg)) == ros.conv.answer_from_msg(msg)


def test_a_reading_stamp_read_from_bytes_goes_into_the_command(ros):
    w, c = ros.wire, ros.conv
    st = ros.Time(sec=1_700_000_000, nanosec=123_456_789)
    sample = w.pose_sample(w.pose_bytes(st, "odom", 7, (1.0, 0.0, 0.0), (0.0,) * 3,
                                        (1.0, 0.0), (0.5, 0.5, 0.5), 0))
    data = w.command_bytes(2.0, (1.0, 2.0, 3.0), "base_link", sample.stamp, sample.cycle)
    msg = ros.de(data, ros.WheelVoltages)
    assert msg.reading_stamp == st and msg.reading_cycle == 7
    assert c.wheel_voltages_msg(2.0, (1.0, 2.0, 3.0), "base_link", sample.stamp, 7) == msg


def test_a_zero_command_stamp_reads_as_none_and_non_finite_values_pass_through(ros):
    # The hardware refuses a non-finite voltage itself (the gate): the reader passes it on.
    data = ros.wire.command_bytes(0.0, (math.nan, math.inf, -1.0), "base_link", None, 3)
    got = ros.wire.answer(data)
    assert got.stamp_s is None and got.reading_cycle == 3
    assert math.isnan(got.voltage[0]) and got.voltage[1:] == [math.inf, -1.0]


def test_other_forms_are_left_to_rclpy(ros):
    w, c = ros.wire, ros.conv
    msg = c.wheel_voltages_msg(1.0, (1.0, 2.0), "base_link", None, 4)  # two voltages
    data = ros.ser(msg)
    assert w.answer(data) is None
    assert w.answer_of(data, ros.WheelVoltages) == c.answer_from_msg(msg)
    pose = c.polar_pose_msg(1.0, (1.0, 2.0, 3.0), (0.0,) * 3, (0.0, 0.0), "odom", 5)
    good = ros.ser(pose)
    big_endian = b"\x00\x00" + good[2:]  # CDR_BE: not read by hand
    assert w.pose_sample(big_endian) is None
    assert w.pose_sample(good[:40]) is None  # cut short
    assert w.pose_sample_of(good[:40], ros.PolarPose) is None  # nor by rclpy: refused
    assert w.answer_of(b"\x00\x01\x00\x00\xff", ros.WheelVoltages) is None
    # A message object goes through the conversions.
    assert w.pose_sample_of(pose, ros.PolarPose) == c.pose_sample_from_msg(pose)


def _fake_class(module, name, fields):
    """Return a stand-in for a generated message class (one whose ``.msg`` was edited)."""
    return type(name, (), {"__module__": module,
                           "get_fields_and_field_types": staticmethod(lambda: dict(fields))})


def test_the_declared_layouts_are_the_generated_classes_fields(ros):
    from omni_polar_control.nodes.cdr import message_fields

    w = ros.wire
    for cls, declared in ((ros.PolarPose, w.POLAR_POSE), (ros.WheelVoltages, w.WHEEL_VOLTAGES),
                          (ros.Odometry, w.ODOMETRY), (ros.ControllerState, w.CONTROLLER_STATE)):
        assert message_fields(cls) == list(declared), cls.__name__
    # Nested messages are flattened: the header's stamp and frame, the odometry's pose.
    assert message_fields(ros.Odometry)[:5] == [
        ("header.stamp.sec", "int32"), ("header.stamp.nanosec", "uint32"),
        ("header.frame_id", "string"), ("child_frame_id", "string"),
        ("pose.pose.position.x", "double")]


@pytest.mark.parametrize("edit", ["retype", "rename", "insert", "drop", "reorder"])
def test_a_message_whose_fields_differ_from_the_declaration_is_refused(ros, edit):
    from omni_polar_control.nodes.cdr import WireLayoutError

    fields = dict(ros.PolarPose.get_fields_and_field_types())
    items = list(fields.items())
    if edit == "retype":
        fields["wheel_faults"] = "uint64"
    elif edit == "rename":
        items[2] = ("range", items[2][1])
        fields = dict(items)
    elif edit == "insert":
        items.insert(3, ("quality", "float"))
        fields = dict(items)
    elif edit == "drop":
        del fields["has_wheel_state"]
    else:
        items[2], items[3] = items[3], items[2]
        fields = dict(items)
    fake = _fake_class("omni_polar_msgs.msg", "PolarPose", fields)
    with pytest.raises(WireLayoutError, match="omni_polar_msgs/PolarPose: field") as err:
        ros.wire._checked(fake, ros.wire.POLAR_POSE)
    assert err.value.declared == list(ros.wire.POLAR_POSE)
    assert err.value.declared != err.value.actual
    # Unedited, the same path passes and gives the layout the writers use.
    same = _fake_class("omni_polar_msgs.msg", "PolarPose",
                       ros.PolarPose.get_fields_and_field_types())
    assert ros.wire._checked(same, ros.wire.POLAR_POSE).fields == ros.wire.POLAR_POSE


def test_a_field_type_the_writer_does_not_know_is_refused(ros):
    from omni_polar_control.nodes.cdr import Layout, WireLayoutError

    with pytest.raises(WireLayoutError, match="names"):
        Layout([("header.stamp.sec", "int32"), ("names", "string[2]")])
    with pytest.raises(WireLayoutError, match="wstring"):
        Layout([("label", "wstring")])


def test_a_run_is_padded_as_cdr_aligns_each_field(ros):
    from omni_polar_control.nodes.cdr import Layout

    # A byte then a double: two runs (the double's padding depends on where the byte
    # landed); a double then a byte then a uint32: one run, 3 bytes between.
    layout = Layout([("a", "uint8"), ("b", "double"), ("c", "uint8"), ("d", "uint32")])
    assert [(k, a, s.format) for k, a, s in layout.segments] == [
        ("run", 1, "<B"), ("run", 8, "<dBxxxI")]
    data = layout.pack(((7,), (2.5, 9, 11)))
    assert data[4:] == bytes([7]) + bytes(7) + struct.pack("<dB3xI", 2.5, 9, 11)
    assert layout.unpack(data) == [(7,), (2.5, 9, 11)]
    assert layout.unpack(data[:-1]) is None  # cut short
