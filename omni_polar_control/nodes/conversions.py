"""The one place where ROS messages meet the core's arrays (with `conversions_fields`).

Message modules are imported inside the functions, so importing this module
costs nothing and the core never depends on it. Each ``*_from_msg`` function
returns None for a message that must not be used (non-finite values, wrong
frame): the caller treats that like a missing input (0 V), never like data.
"""

import math
from typing import NamedTuple

import numpy as np

from omni_polar_control.core.types import LimitFlags, ReferenceKind, ReferenceSample, floats3
from omni_polar_control.nodes.conversions_fields import (
    NodeClock,  # noqa: F401 (re-exported: conv.NodeClock, a node's clock)
    quaternion_to_yaw,
    seconds_to_stamp,
    set_stamp,
    stamp_to_seconds,
    yaw_to_quaternion,
)


def _finite(*values):
    return all(np.all(np.isfinite(np.asarray(v, dtype=float))) for v in values)


def _all_finite(values):
    """Whether every float of the sequence ``values`` is finite (plain floats: no numpy)."""
    return all(map(math.isfinite, values))


# ------------------------------------------------------------------- wheel state
class WheelSample(NamedTuple):
    """A wheel state as one process hands it on, before its ``WheelState`` is built.

    The fields the odometry and the controller act on (``bringup
    --single-process`` and bringup's hardware process).
    """

    t: float                #: the reading's stamp [s]
    angle: tuple            #: 3 wheel angles [rad] (floats or an array)
    velocity: tuple         #: 3 wheel speeds [rad/s] (floats or an array)
    faults: int             #: ``WheelState.FAULT_*`` bits
    cycle: int              #: the reading's cycle
    stamp: object           #: the reading's ``builtin_interfaces/Time`` or `Stamp`


def wheel_sample_from_msg(msg):
    """Return the `WheelSample` of a ``WheelState``, or None if unusable (as below)."""
    got = wheel_state_from_msg(msg)
    return None if got is None else WheelSample(*got, msg.cycle, msg.header.stamp)


def wheel_state_from_msg(msg):
    """Return ``(t, angle (3,), velocity (3,), faults)`` or None if unusable."""
    angle = np.array(msg.angle, dtype=float)
    vel = np.array(msg.velocity, dtype=float)
    # On the sample path: the check on plain floats costs a third of numpy's on 3-vectors.
    if angle.shape != (3,) or vel.shape != (3,) or not _all_finite(angle.tolist()
                                                                  + vel.tolist()):
        return None
    return stamp_to_seconds(msg.header.stamp), angle, vel, int(msg.faults)


class Answer(NamedTuple):
    """A command as one process hands it to the hardware, before its message is built.

    The fields of ``WheelVoltages`` the hardware acts on (``bringup
    --single-process``: building the message first cost about 30 us on the path).
    """

    voltage: tuple          #: (3,) [V]
    reading_cycle: int      #: cycle of the reading answered (0: none)
    stamp_s: float          #: the command's own stamp [s] (header.stamp; None: zero)


def answer_from_msg(msg):
    """Return the `Answer` of a ``WheelVoltages`` (stamp_s None for a zero stamp)."""
    st = msg.header.stamp
    t = stamp_to_seconds(st) if (st.sec or st.nanosec) else None
    return Answer(list(msg.voltage), msg.reading_cycle, t)


def wheel_voltages_msg(t, voltage, frame_id="base_link", reading_stamp=None, reading_cycle=0):
    """Return ``omni_polar_msgs/WheelVoltages`` for ``voltage`` (3,) [V] at ``t`` [s].

    ``reading_stamp`` (a ``builtin_interfaces/Time`` or anything with its ``sec`` and
    ``nanosec``, copied) and ``reading_cycle`` name the ``wheel_states`` reading the
    command answers; cycle 0: none.
    """
    from omni_polar_msgs.msg import WheelVoltages

    msg = WheelVoltages(voltage=[float(v) for v in voltage], reading_cycle=int(reading_cycle))
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    if reading_stamp is not None:
        set_stamp(msg.reading_stamp, reading_stamp)
    return msg


# ------------------------------------------------------------------- polar pose
def polar_pose_msg(t, z, z_dot, xy, frame_id="odom", cycle=0, stamp=None,
                   wheel_velocity=None, wheel_faults=0):
    """Return ``omni_polar_msgs/PolarPose`` of ``z``, ``z_dot`` (3,), ``xy`` (2,).

    ``cycle`` and ``stamp`` (a ``builtin_interfaces/Time``, copied as it is
    instead of ``t``) are those of the wheel state the pose was computed from;
    with ``wheel_velocity`` (3,) [rad/s] and ``wheel_faults`` (its
    ``WheelState.FAULT_*`` bits) the message carries that wheel state too
    (``has_wheel_state``), so the controller steps on it alone.
    """
    from omni_polar_msgs.msg import PolarPose

    msg = PolarPose(r=float(z[0]), phi=float(z[1]), theta=float(z[2]),
                    r_dot=float(z_dot[0]), phi_dot=float(z_dot[1]),
                    theta_dot=float(z_dot[2]), x=float(xy[0]), y=float(xy[1]),
                    cycle=int(cycle))
    if wheel_velocity is not None:
        msg.has_wheel_state = True
        msg.wheel_velocity = [float(v) for v in wheel_velocity]
        msg.wheel_faults = int(wheel_faults)
    if stamp is None:
        msg.header.stamp = seconds_to_stamp(t)
    else:
        set_stamp(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    return msg


def _usable_pose(t, z, rates, frame, frame_id):
    r = z[0]
    if frame != frame_id or not _all_finite((*z, *rates)) or r < 0:
        return None
    return t, (float(z[0]), float(z[1]), float(z[2]))


class PoseSample(NamedTuple):
    """A pose as one process hands it on, before its ``PolarPose`` message is built.

    The fields the controller acts on (``bringup --single-process``: building the
    message and reading it back cost about 25 us on the path).
    """

    t: float                #: the reading's stamp [s]
    z: tuple                #: (r, phi, theta) [m, rad, rad]
    rates: tuple            #: their rates [m/s, rad/s, rad/s]
    frame_id: str           #: frame of the pose (the odometry's odom_frame)
    cycle: int              #: the reading's cycle
    stamp: object           #: the reading's ``builtin_interfaces/Time`` or `Stamp`
    wheel_velocity: object = None  #: (3,) the reading's wheel speeds [rad/s]; None: not carried
    wheel_faults: int = 0   #: the reading's ``WheelState.FAULT_*`` bits (with wheel_velocity)


def pose_sample_from_msg(msg):
    """Return the `PoseSample` of a ``PolarPose`` (its wheel state too, if it carries one)."""
    wheels = msg.wheel_velocity.tolist() if msg.has_wheel_state else None
    return PoseSample(stamp_to_seconds(msg.header.stamp), (msg.r, msg.phi, msg.theta),
                      (msg.r_dot, msg.phi_dot, msg.theta_dot), msg.header.frame_id,
                      msg.cycle, msg.header.stamp, wheels, int(msg.wheel_faults))


def wheels_of_pose(sample):
    """Return ``(t, velocity (3,))`` of the wheel state a `PoseSample` carries, or None.

    None as well when it carries one that is unusable (not three finite speeds):
    the controller then pairs the pose with the ``wheel_states`` topic's, which
    refuses that reading the usual way.
    """
    vel = sample.wheel_velocity
    if vel is None or len(vel) != 3 or not _all_finite(vel):
        return None
    return sample.t, (float(vel[0]), float(vel[1]), float(vel[2]))


def pose_from_sample(sample, frame_id="odom"):
    """Return ``(t, z)`` of a `PoseSample` (``z`` 3 floats), or None.

    None if non-finite, r < 0 or in another frame than ``frame_id``.
    """
    return _usable_pose(sample.t, sample.z, sample.rates, sample.frame_id, frame_id)


def transform_msg(t, pose, frame_id="odom", child_frame_id="base_link"):
    """Return the ``geometry_msgs/TransformStamped`` of ``child_frame_id`` in ``frame_id``.

    Parameters
    ----------
    t : float
        Stamp [s].
    pose : array_like, shape (3,)
        ``[x, y, theta]`` of the child in the parent [m, m, rad] (z = 0: planar).
    """
    from geometry_msgs.msg import TransformStamped

    msg = TransformStamped()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.transform.translation.x = float(pose[0])
    msg.transform.translation.y = float(pose[1])
    msg.transform.rotation = yaw_to_quaternion(float(pose[2]))
    return msg


def odometry_msg(t, pose, world_twist, body_twist, covariance, frame_id="odom",
                 child_frame_id="base_link", twist_variance=1e-4):
    """Return ``nav_msgs/Odometry`` (REP-105: pose in odom, twist in base_link).

    Parameters
    ----------
    pose : array_like, shape (3,)
        ``[x, y, theta]`` [m, m, rad].
    world_twist, body_twist : array_like, shape (3,)
        ``[v_x, v_y, w]`` in odom and in base_link [m/s, m/s, rad/s].
    covariance : array_like, shape (3, 3)
        Of ``[x, y, theta]``; placed in the 6x6 (x, y, z, roll, pitch, yaw).
        z, roll and pitch get a tiny variance (the robot is planar: known).
    """
    from nav_msgs.msg import Odometry

    del world_twist  # REP-105 wants the twist in the child frame
    msg = Odometry()
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = float(pose[0])
    msg.pose.pose.position.y = float(pose[1])
    msg.pose.pose.orientation = yaw_to_quaternion(float(pose[2]))
    cov = np.zeros((6, 6))
    idx = [0, 1, 5]
    c = np.asarray(covariance, dtype=float)
    for i in range(3):
        for j in range(3):
            cov[idx[i], idx[j]] = c[i, j]
    cov[2, 2] = cov[3, 3] = cov[4, 4] = 1e-9
    msg.pose.covariance = cov.ravel().tolist()
    msg.twist.twist.linear.x = float(body_twist[0])
    msg.twist.twist.linear.y = float(body_twist[1])
    msg.twist.twist.angular.z = float(body_twist[2])
    tw = np.diag([twist_variance, twist_variance, 1e-9, 1e-9, 1e-9, twist_variance])
    msg.twist.covariance = tw.ravel().tolist()
    return msg


def pose_correction_from_msg(msg, frame_id="odom"):
    """``PoseWithCovarianceStamped`` → ``(t, x, y, yaw, cov (3, 3))`` or None."""
    p = msg.pose.pose
    full = np.array(msg.pose.covariance, dtype=float).reshape(6, 6)
    cov = full[np.ix_([0, 1, 5], [0, 1, 5])]
    vals = [p.position.x, p.position.y, p.orientation.x, p.orientation.y,
            p.orientation.z, p.orientation.w]
    if msg.header.frame_id != frame_id or not _finite(vals, cov):
        return None
    return (stamp_to_seconds(msg.header.stamp), p.position.x, p.position.y,
            quaternion_to_yaw(p.orientation), cov)


# ------------------------------------------------------------------- reference
def reference_msg(t, sample, name, frame_id="odom"):
    """Return ``omni_polar_msgs/PolarReference`` of a `ReferenceSample` at ``t`` [s]."""
    from omni_polar_msgs.msg import PolarReference

    msg = PolarReference(kind=int(sample.kind), z_d=[float(v) for v in sample.z_d],
                         z_d_dot=[float(v) for v in sample.z_d_dot],
                         z_d_ddot=[float(v) for v in sample.z_d_ddot],
                         reference_time=float(sample.t),
                         path_parameter=float(sample.path_parameter),
                         feasible=bool(sample.feasible), name=name)
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    return msg


def reference_from_msg(msg, frame_id="odom"):
    """Return ``(t_stamp, ReferenceSample, name)`` or None if unusable.

    The sample's vectors are lists of floats: the controller carries them to
    each pose's instant on its sample path, where numpy's calls cost more.
    """
    if msg.header.frame_id != frame_id or not _finite(msg.z_d, msg.z_d_dot, msg.z_d_ddot,
                                                       msg.reference_time):
        return None
    try:
        kind = ReferenceKind(msg.kind)
    except ValueError:
        return None
    sample = ReferenceSample(float(msg.reference_time), floats3(msg.z_d),
                             floats3(msg.z_d_dot), floats3(msg.z_d_ddot), kind,
                             float(msg.path_parameter), bool(msg.feasible))
    return stamp_to_seconds(msg.header.stamp), sample, msg.name


# ------------------------------------------------------------- controller state
def controller_state_msg(t, controller, preset, status, out, compute_time, overruns, cycle,
                         frame_id="odom", hold_reason=0, pose=None):
    """Return ``omni_polar_msgs/ControllerState`` of a `ControlOutput` (or None → zeros).

    ``hold_reason`` is a `omni_polar_control.core.types.HoldReason` (its number);
    ``pose`` ``(stamp [s], z (3,) [m, rad, rad])`` the pose the cycle stepped on
    (None: none yet, a zero stamp).
    """
    from omni_polar_msgs.msg import ControllerState

    msg = ControllerState(controller=controller, preset=preset, status=int(status),
                          compute_time=float(compute_time), overruns=int(overruns),
                          cycle=int(cycle), hold_reason=int(hold_reason))
    msg.header.stamp = seconds_to_stamp(t)
    msg.header.frame_id = frame_id
    if out is not None:
        msg.pose_error = [float(v) for v in out.pose_error]
        msg.eta = [float(v) for v in out.eta]
        msg.omega_star = [float(v) for v in out.omega_star]
        msg.voltage = [float(v) for v in out.voltage]
        msg.estimate_names = list(out.estimates)
        msg.estimate_values = [float(v) for v in out.estimates.values()]
        msg.flags = int(out.flags)
        msg.speed_scale = float(out.speed_scale)
    if pose is not None:
        msg.pose_stamp = seconds_to_stamp(pose[0])
        msg.pose = [float(v) for v in pose[1]]
    return msg


def state_pose_from_msg(msg, frame_id):
    """Return ``(stamp [s], z)`` of the pose a ``ControllerState`` carries, or None.

    None: no pose yet (zero stamp), another frame than ``frame_id``, or a
    non-finite value.
    """
    stamp = msg.pose_stamp
    if (stamp.sec == 0 and stamp.nanosec == 0) or msg.header.frame_id != frame_id:
        return None
    z = tuple(float(v) for v in msg.pose)
    return (stamp_to_seconds(stamp), z) if _all_finite(z) else None


def flags_from_msg(msg):
    """Return the `LimitFlags` of a ``ControllerState``."""
    return LimitFlags(int(msg.flags))
