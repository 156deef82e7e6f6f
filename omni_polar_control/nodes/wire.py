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

One writer and one reader for all four: each message's fields are declared
here, flattened in the order of its ``.msg`` (`POLAR_POSE`, `WHEEL_VOLTAGES`,
`ODOMETRY`, `CONTROLLER_STATE`), and `Layout` compiles them into runs of fixed
fields (one ``struct`` each, its padding worked out once) and the variable
fields between them. At import each declaration is checked against the
generated message class's field list (`check_layout`): a ``.msg`` edit fails
when a node starts, not as wrong bytes on the wire.
"""

import math

from omni_polar_control.nodes.cdr import Layout, check_layout, message_fields
from omni_polar_control.nodes.conversions import (
    Answer,
    PoseSample,
    answer_from_msg,
    pose_sample_from_msg,
)
from omni_polar_control.nodes.conversions_fields import Stamp, stamp_fields

_ZERO3 = (0.0, 0.0, 0.0)


def _header(name):
    return ((f"{name}.stamp.sec", "int32"), (f"{name}.stamp.nanosec", "uint32"),
            (f"{name}.frame_id", "string"))


def _time(name):
    return ((f"{name}.sec", "int32"), (f"{name}.nanosec", "uint32"))


def _doubles(prefix, *names):
    return tuple((f"{prefix}{n}", "double") for n in names)


# Each message's fields, flattened (a nested message's by dotted name), in .msg order.
POLAR_POSE = _header("header") + (("cycle", "uint64"),) + _doubles(
    "", "r", "phi", "theta", "r_dot", "phi_dot", "theta_dot", "x", "y") + (
    ("has_wheel_state", "boolean"), ("wheel_velocity", "double[3]"),
    ("wheel_faults", "uint32"))
WHEEL_VOLTAGES = _header("header") + (("voltage", "sequence<double>"),) + _time(
    "reading_stamp") + (("reading_cycle", "uint64"),)
ODOMETRY = _header("header") + (("child_frame_id", "string"),) + _doubles(
    "pose.pose.position.", "x", "y", "z") + _doubles(
    "pose.pose.orientation.", "x", "y", "z", "w") + (("pose.covariance", "double[36]"),) + (
    _doubles("twist.twist.linear.", "x", "y", "z")) + _doubles(
    "twist.twist.angular.", "x", "y", "z") + (("twist.covariance", "double[36]"),)
CONTROLLER_STATE = _header("header") + (
    ("controller", "string"), ("preset", "string"), ("status", "uint8"),
    ("pose_error", "double[3]"), ("eta", "double[3]"), ("omega_star", "double[3]"),
    ("voltage", "double[3]"), ("estimate_names", "sequence<string>"),
    ("estimate_values", "sequence<double>"), ("flags", "uint32"), ("speed_scale", "double"),
    ("compute_time", "double"), ("overruns", "uint64"), ("cycle", "uint64"),
    ("hold_reason", "uint8")) + _time("pose_stamp") + (("pose", "double[3]"),)


def _checked(msg_class, declared):
    """Return the `Layout` of ``declared``, once it is ``msg_class``'s field list."""
    name = f"{msg_class.__module__.split('.')[0]}/{msg_class.__name__}"
    check_layout(name, declared, message_fields(msg_class))
    return Layout(declared)


def _layouts():
    from nav_msgs.msg import Odometry

    from omni_polar_msgs.msg import ControllerState, PolarPose, WheelVoltages

    return (_checked(PolarPose, POLAR_POSE), _checked(WheelVoltages, WHEEL_VOLTAGES),
            _checked(Odometry, ODOMETRY), _checked(ControllerState, CONTROLLER_STATE))


_POSE, _COMMAND, _ODOMETRY, _STATE = _layouts()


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
    carried = wheel_velocity is not None
    w = wheel_velocity if carried else _ZERO3
    return _POSE.pack((
        (stamp.sec, stamp.nanosec), frame_id,
        (int(cycle), float(z[0]), float(z[1]), float(z[2]), float(z_dot[0]), float(z_dot[1]),
         float(z_dot[2]), float(xy[0]), float(xy[1]), carried, float(w[0]), float(w[1]),
         float(w[2]), int(wheel_faults) if carried else 0)))


def command_bytes(t, voltage, frame_id, reading_stamp=None, reading_cycle=0):
    """Return the serialized ``WheelVoltages`` of `conversions.wheel_voltages_msg`'s arguments.

    ``t`` [s] is the command's stamp, ``voltage`` its 3 values [V];
    ``reading_stamp`` (a ``builtin_interfaces/Time`` or `conversions.Stamp`; None: zero) and
    ``reading_cycle`` name the reading it answers.
    """
    rs = (0, 0) if reading_stamp is None else (reading_stamp.sec, reading_stamp.nanosec)
    return _COMMAND.pack((stamp_fields(t), frame_id,
                          (float(voltage[0]), float(voltage[1]), float(voltage[2])), rs,
                          (int(reading_cycle),)))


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
    c = [[float(v) for v in row] for row in covariance]
    theta = float(pose[2])
    z, n = 0.0, 1e-9  # the planar robot's z, roll and pitch: known, a tiny variance
    tv = float(twist_variance)
    # pose.pose (position x, y, z; orientation x, y, z, w), pose.covariance[36],
    # twist.twist (linear, angular), twist.covariance[36].
    return _ODOMETRY.pack((stamp_fields(t), frame_id, child_frame_id, (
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
        z, z, z, z, z, tv)))


def controller_state_bytes(t, controller, preset, status, out, compute_time, overruns, cycle,
                           frame_id="odom", hold_reason=0, pose=None, flags=None):
    """Return the serialized ``ControllerState`` of `conversions.controller_state_msg`'s arguments.

    The same bytes rclpy makes of that message (test_wire.py); built as an object
    and converted on publish it took ~270 us of the controller's CPU per sample.
    ``flags`` (int) replaces the output's flags when given (an input went stale);
    ``pose`` ``(stamp [s], z)`` the pose the cycle stepped on (None: a zero stamp).
    """
    if out is not None:
        names = list(out.estimates)
        values = [float(v) for v in out.estimates.values()]
        arrays = tuple(float(v) for a in (out.pose_error, out.eta, out.omega_star, out.voltage)
                       for v in a)
        got_flags, speed = int(out.flags), float(out.speed_scale)
    else:
        names, values, arrays, got_flags, speed = [], [], (0.0,) * 12, 0, 0.0
    stamp, z = (stamp_fields(pose[0]), pose[1]) if pose is not None else ((0, 0), _ZERO3)
    return _STATE.pack((
        stamp_fields(t), frame_id, controller, preset, (int(status),), arrays, names, values,
        (got_flags if flags is None else int(flags),),
        (speed, float(compute_time), int(overruns), int(cycle), int(hold_reason), *stamp,
         *(float(v) for v in z))))


def pose_sample(data):
    """Return the `conversions.PoseSample` of serialized ``PolarPose`` bytes, or None.

    None: not the form `pose_bytes` writes (the module doc), or too short.
    """
    got = _POSE.unpack(data)
    if got is None:
        return None
    (sec, nanosec), frame, rest = got
    (cycle, r, phi, theta, r_dot, phi_dot, theta_dot, _x, _y, carried, w0, w1, w2,
     faults) = rest
    return PoseSample(sec + nanosec * 1e-9, (r, phi, theta), (r_dot, phi_dot, theta_dot),
                      frame, cycle, Stamp(sec, nanosec), [w0, w1, w2] if carried else None,
                      faults)


def answer(data):
    """Return the `conversions.Answer` of serialized ``WheelVoltages`` bytes, or None.

    None: not the form `command_bytes` writes (3 voltages among them), or too short.
    """
    got = _COMMAND.unpack(data)
    if got is None or len(got[2]) != 3:
        return None
    (sec, nanosec), _frame, voltage, _reading_stamp, (reading_cycle,) = got
    return Answer(voltage, reading_cycle, sec + nanosec * 1e-9 if (sec or nanosec) else None)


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
