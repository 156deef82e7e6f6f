"""The serialized form of the two messages on the sample path, packed and read by hand.

(And the two heaviest the nodes publish with each sample for monitoring,
``nav_msgs/Odometry`` and ``ControllerState``: packed only, `odometry_bytes`
and `controller_state_bytes`.)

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

import math
import struct

from omni_polar_control.nodes.conversions import (
    Answer,
    PoseSample,
    answer_from_msg,
    pose_sample_from_msg,
)
from omni_polar_control.nodes.conversions_fields import Stamp, stamp_fields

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


class _Cdr:
    """Plain little-endian CDR, built field by field (offsets from the body's start)."""

    def __init__(self):
        self.parts, self.n = [_HEAD], 0

    def align(self, size):
        pad = (-self.n) % size
        if pad:
            self.parts.append(b"\0" * pad)
            self.n += pad

    def put(self, fmt, *values, align):
        self.align(align)
        b = struct.pack("<" + fmt, *values)
        self.parts.append(b)
        self.n += len(b)

    def string(self, text):
        b = _frame_bytes(text)
        self.put("I", len(b), align=4)
        self.parts.append(b)
        self.n += len(b)

    def bytes(self):
        return b"".join(self.parts)


def odometry_bytes(t, pose, body_twist, covariance, frame_id="odom",
                   child_frame_id="base_link", twist_variance=1e-4):
    """Return the serialized ``nav_msgs/Odometry`` of `conversions.odometry_msg`'s arguments.

    The same bytes rclpy makes of that message (test_wire.py), for a fraction of
    the cost: built as an object and converted on publish it took ~300 us of each
    sample's CPU, with every sample starting cold.

    Parameters
    ----------
    t : float
        Stamp [s].
    pose : sequence of 3 float
        ``[x, y, theta]`` [m, m, rad].
    body_twist : sequence of 3 float
        ``[v_x, v_y, w]`` in base_link [m/s, m/s, rad/s].
    covariance : array_like, shape (3, 3)
        Of ``[x, y, theta]``: rows and columns 0, 1 and 5 of the pose's 6 x 6.
    """
    w = _Cdr()
    w.put("iI", *stamp_fields(t), align=4)
    w.string(frame_id)
    w.string(child_frame_id)
    c = [[float(v) for v in row] for row in covariance]
    theta = float(pose[2])
    z, n = 0.0, 1e-9  # the planar robot's z, roll and pitch: known, a tiny variance
    tv = float(twist_variance)
    # pose.pose (position x, y, z; orientation x, y, z, w), pose.covariance[36],
    # twist.twist (linear, angular), twist.covariance[36].
    w.put("85d",
        float(pose[0]), float(pose[1]), 0.0, 0.0, 0.0, math.sin(0.5 * theta),
        math.cos(0.5 * theta),
        c[0][0], c[0][1], z, z, z, c[0][2],
        c[1][0], c[1][1], z, z, z, c[1][2],
        z, z, n, z, z, z,
        z, z, z, n, z, z,
        z, z, z, z, n, z,
        c[2][0], c[2][1], z, z, z, c[2][2],
        float(body_twist[0]), float(body_twist[1]), 0.0, 0.0, 0.0, float(body_twist[2]),
        tv, z, z, z, z, z,
        z, tv, z, z, z, z,
        z, z, n, z, z, z,
        z, z, z, n, z, z,
        z, z, z, z, n, z,
        z, z, z, z, z, tv, align=8)
    return w.bytes()


def controller_state_bytes(t, controller, preset, status, out, compute_time, overruns, cycle,
                           frame_id="odom", hold_reason=0, pose=None, flags=None):
    """Return the serialized ``ControllerState`` of `conversions.controller_state_msg`'s arguments.

    The same bytes rclpy makes of that message (test_wire.py); built as an object
    and converted on publish it took ~270 us of the controller's CPU per sample.
    ``flags`` (int) replaces the output's flags when given (an input went stale);
    ``pose`` ``(stamp [s], z)`` the pose the cycle stepped on (None: a zero stamp).
    """
    w = _Cdr()
    w.put("iI", *stamp_fields(t), align=4)
    w.string(frame_id)
    w.string(controller)
    w.string(preset)
    w.put("B", int(status), align=1)
    if out is not None:
        names = list(out.estimates)
        values = [float(v) for v in out.estimates.values()]
        arrays = [float(v) for a in (out.pose_error, out.eta, out.omega_star, out.voltage)
                  for v in a]
        got_flags, speed = int(out.flags), float(out.speed_scale)
    else:
        names, values, arrays, got_flags, speed = [], [], [0.0] * 12, 0, 0.0
    w.put("12d", *arrays, align=8)
    w.put("I", len(names), align=4)
    for name in names:
        w.string(name)
    w.put("I", len(values), align=4)
    if values:
        w.put(f"{len(values)}d", *values, align=8)
    w.put("I", got_flags if flags is None else int(flags), align=4)
    w.put("dd", speed, float(compute_time), align=8)
    w.put("QQ", int(overruns), int(cycle), align=8)
    w.put("B", int(hold_reason), align=1)
    stamp, z = (stamp_fields(pose[0]), pose[1]) if pose is not None else ((0, 0), _ZERO3)
    w.put("iI", *stamp, align=4)
    w.put("3d", *(float(v) for v in z), align=8)
    return w.bytes()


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
