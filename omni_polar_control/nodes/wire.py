"""The serialized form of the two messages on the sample path, packed and read by hand.

Between processes a reading's answer crosses two messages: its pose
(``omni_polar_msgs/PolarPose``, the hardware process → the controller) and its
command (``WheelVoltages``, back). rclpy turns a message object into bytes field
by field through the generated Python classes (a numpy array for each fixed
array, a setter with checks for each field) and back the same way. On these
machines each sample starts with cold caches, and there building and
serializing one pose took ~300 us and deserializing one ~250 us, against ~50 and
~35 us for packing and unpacking the same bytes with `struct` here (the cost of
the sample path, docs/results.md). So the nodes publish these bytes
(``Publisher.publish`` takes a serialized message) and subscribe to the two
topics raw. Every other reader (``ros2 topic echo``, bags, the trajectory node)
gets the usual message: the bytes are those rmw serializes (test_wire.py
checks both ways against ``rclpy.serialization``).

The format is CDR as rmw_fastrtps writes a ROS 2 message: a 4-byte
encapsulation header (``00 01``: plain CDR, little-endian; then the options,
0), then the fields in order, each aligned to its own size counted from the
end of that header (8-byte numbers to 8); a string is a uint32 length that
counts its terminating NUL, the characters, the NUL; a variable-length array a
uint32 count, then its elements. The readers return None for bytes in any
other form (big-endian, XCDR2 from another middleware, another length of
``voltage``): the nodes then let rclpy deserialize them (`pose_sample_of`,
`answer_of`).
"""

import struct

from omni_polar_control.nodes.conversions import (
    Answer,
    PoseSample,
    Stamp,
    answer_from_msg,
    pose_sample_from_msg,
    stamp_fields,
)

_HEAD = b"\x00\x01\x00\x00"
_LE_PLAIN = b"\x00\x01"
_STAMP_AND_LENGTH = struct.Struct("<iII")  # header.stamp sec, nanosec; frame_id's length
# PolarPose after header.frame_id (from an 8-aligned offset): cycle, r, phi, theta, their
# rates, x, y, has_wheel_state, 7 bytes to align, wheel_velocity[3], wheel_faults.
_POSE_REST = struct.Struct("<Q8d?7x3dI")
# WheelVoltages after voltage's count (from an 8-aligned offset, 3 values): voltage[3],
# reading_stamp sec, nanosec, reading_cycle.
_COMMAND_REST = struct.Struct("<3diIQ")
_COUNT = struct.Struct("<I")
_ZERO3 = (0.0, 0.0, 0.0)


def _frame_bytes(frame_id):
    return frame_id.encode() + b"\0"


def _pad(end, align):
    """Zero bytes taking the data offset ``end`` to a multiple of ``align`` in the body."""
    return b"\0" * ((4 - end) % align)


def pose_bytes(stamp, frame_id, cycle, z, z_dot, xy, wheel_velocity=None, wheel_faults=0):
    """Return the serialized ``PolarPose`` of `conversions.polar_pose_msg`'s arguments.

    Parameters
    ----------
    stamp : builtin_interfaces/Time or conversions.Stamp
        Of the wheel state the pose was computed from (``header.stamp``).
    frame_id : str
    cycle : int
        That wheel state's cycle.
    z, z_dot : sequence of 3 float
        ``(r, phi, theta)`` [m, rad, rad] and their rates [m/s, rad/s, rad/s].
    xy : sequence of 2 float
        ``(x, y)`` [m].
    wheel_velocity : sequence of 3 float, optional
        The wheel state's speeds [rad/s]; with it ``has_wheel_state`` is true.
    wheel_faults : int
        Its ``WheelState.FAULT_*`` bits (with ``wheel_velocity``).
    """
    frame = _frame_bytes(frame_id)
    end = 16 + len(frame)
    carried = wheel_velocity is not None
    w = wheel_velocity if carried else _ZERO3
    return b"".join((
        _HEAD, _STAMP_AND_LENGTH.pack(stamp.sec, stamp.nanosec, len(frame)), frame,
        _pad(end, 8),
        _POSE_REST.pack(int(cycle), float(z[0]), float(z[1]), float(z[2]), float(z_dot[0]),
                        float(z_dot[1]), float(z_dot[2]), float(xy[0]), float(xy[1]), carried,
                        float(w[0]), float(w[1]), float(w[2]),
                        int(wheel_faults) if carried else 0)))


def command_bytes(t, voltage, frame_id, reading_stamp=None, reading_cycle=0):
    """Return the serialized ``WheelVoltages`` of `conversions.wheel_voltages_msg`'s arguments.

    ``t`` [s] is the command's stamp, ``voltage`` its 3 values [V];
    ``reading_stamp`` (a ``builtin_interfaces/Time`` or `conversions.Stamp`; None: zero) and
    ``reading_cycle`` name the reading it answers.
    """
    sec, nanosec = stamp_fields(t)
    frame = _frame_bytes(frame_id)
    end = 16 + len(frame)
    count = end + (4 - end) % 4  # voltage's count, 4-aligned; its values 8-aligned
    rs = (0, 0) if reading_stamp is None else (reading_stamp.sec, reading_stamp.nanosec)
    return b"".join((
        _HEAD, _STAMP_AND_LENGTH.pack(sec, nanosec, len(frame)), frame, _pad(end, 4),
        _COUNT.pack(3), _pad(count + 4, 8),
        _COMMAND_REST.pack(float(voltage[0]), float(voltage[1]), float(voltage[2]),
                           rs[0], rs[1], int(reading_cycle))))


def _frame_at(data):
    """Return ``(stamp sec, nanosec, frame_id, data offset after it)`` or None."""
    if data[:2] != _LE_PLAIN or len(data) < 16:
        return None
    sec, nanosec, n = _STAMP_AND_LENGTH.unpack_from(data, 4)
    end = 16 + n
    if n < 1 or len(data) < end or data[end - 1] != 0:
        return None
    return sec, nanosec, data[16:end - 1].decode(errors="replace"), end


def pose_sample(data):
    """Return the `conversions.PoseSample` of serialized ``PolarPose`` bytes, or None.

    None: not the form `pose_bytes` writes (the module doc), or too short.
    """
    head = _frame_at(data)
    if head is None:
        return None
    sec, nanosec, frame, end = head
    off = end + (4 - end) % 8
    if len(data) < off + _POSE_REST.size:
        return None
    (cycle, r, phi, theta, r_dot, phi_dot, theta_dot, _x, _y, carried, w0, w1, w2,
     faults) = _POSE_REST.unpack_from(data, off)
    return PoseSample(sec + nanosec * 1e-9, (r, phi, theta), (r_dot, phi_dot, theta_dot),
                      frame, cycle, Stamp(sec, nanosec), [w0, w1, w2] if carried else None,
                      faults)


def answer(data):
    """Return the `conversions.Answer` of serialized ``WheelVoltages`` bytes, or None.

    None: not the form `command_bytes` writes (3 voltages among them), or too short.
    """
    head = _frame_at(data)
    if head is None:
        return None
    sec, nanosec, _frame, end = head
    count = end + (4 - end) % 4
    if len(data) < count + 4 or _COUNT.unpack_from(data, count)[0] != 3:
        return None
    off = count + 4 + (4 - count - 4) % 8
    if len(data) < off + _COMMAND_REST.size:
        return None
    v0, v1, v2, _rsec, _rnanosec, reading_cycle = _COMMAND_REST.unpack_from(data, off)
    return Answer([v0, v1, v2], reading_cycle,
                  sec + nanosec * 1e-9 if (sec or nanosec) else None)


def pose_sample_of(data, msg_type):
    """Return the `conversions.PoseSample` of a pose subscription's bytes or message.

    Bytes in another form are deserialized by rclpy (as ``msg_type``); None if
    even that fails (the caller refuses the input, as an invalid one).
    """
    return _read(data, msg_type, pose_sample, pose_sample_from_msg)


def answer_of(data, msg_type):
    """Return the `conversions.Answer` of a command subscription's bytes or message (or None)."""
    return _read(data, msg_type, answer, answer_from_msg)


def _read(data, msg_type, from_bytes, from_msg):
    """``from_bytes(data)``, else rclpy's message of the bytes through ``from_msg``."""
    if not isinstance(data, bytes):
        return from_msg(data)
    got = from_bytes(data)
    if got is not None:
        return got
    from rclpy.serialization import deserialize_message

    try:
        msg = deserialize_message(data, msg_type)
    except Exception:  # noqa: BLE001 - rclpy raises its own errors for malformed bytes
        return None
    return from_msg(msg)
