"""The hardware node's cycle bookkeeping and the messages it fills.

`CycleStats` counts cycles, overruns, counter jumps and backend errors and
measures the achieved loop rate; the ``fill_*`` functions copy one cycle's
data into ``WheelState`` / ``nav_msgs/Odometry`` messages, and
`diagnostic_status` condenses the node's state into one
``diagnostic_msgs/DiagnosticStatus``. Kept apart from the rclpy node so the
node reads as its lifecycle and wiring only.
"""

import math
import time

from omni_polar_control.nodes.conversions_fields import set_stamp
from omni_polar_hw.safety import Fault


class CycleStats:
    """Counters of the fixed-rate loop and its achieved rate.

    Attributes
    ----------
    counts : dict of str to int
        ``cycles``, ``overruns``, ``jumps`` and ``backend_errors`` so far
        (``cycles`` restarts at each activation).
    rate : float
        Cycles per second [Hz] over the last `measure_rate` window.
    """

    def __init__(self):
        self.counts = {"cycles": 0, "overruns": 0, "jumps": 0, "backend_errors": 0}
        self.rate = 0.0
        self._last_t = None
        self._window = (time.monotonic(), 0)

    def restart(self):
        """Start a new run: cycle count 0, the next cycle gets the nominal period."""
        self.counts["cycles"] = 0
        self._last_t = None

    def tick(self, now, period):
        """Time one cycle.

        Parameters
        ----------
        now : float
            Monotonic time [s] at the start of the cycle.
        period : float
            Nominal period [s], ``1 / rate_hz``.

        Returns
        -------
        dt : float
            Time [s] since the previous cycle (``period`` for the first one).
        fault : Fault
            ``Fault.OVERRUN`` when the cycle started more than one whole
            period late (``dt > 2 period``), else ``Fault.NONE``.
        """
        dt = period if self._last_t is None else now - self._last_t
        self._last_t = now
        if dt > 2.0 * period:
            self.counts["overruns"] += 1
            return dt, Fault.OVERRUN
        return dt, Fault.NONE

    def measure_rate(self, now):
        """Update and return `rate` [Hz] over the cycles since the last call at ``now`` [s]."""
        t0, c0 = self._window
        c = self.counts["cycles"]
        if now > t0 and c >= c0:
            self.rate = (c - c0) / (now - t0)
        self._window = (now, c)
        return self.rate


def fill_wheel_state(msg, stamp, frame_id, cycle, reading, command, faults, tracker=None):
    """Fill a ``WheelState`` with one cycle's data and return it.

    Parameters
    ----------
    msg : omni_polar_msgs.msg.WheelState
        Message to fill (modified in place).
    stamp : builtin_interfaces.msg.Time or conversions.Stamp
        Time the counters were read.
    frame_id : str
        Header frame.
    cycle : int
        Cycle number since activation.
    reading : omni_polar_hw.encoders.EncoderReading
        Decoded counters: raw and unwrapped counts, angles [rad], rates [rad/s], shape (3,).
    command : omni_polar_hw.outputs.DacCommand
        What the DAC holds (the last write); ``command.volts`` [V], shape (3,).
    faults : Fault
        Fault bits of this cycle.
    tracker : omni_polar_hw.sample_sync.AnswerTracker or None
        Source of the last answer written since the previous wheel state (taken:
        the next message reports the next one) and of the missed / stale counts.

    Returns
    -------
    omni_polar_msgs.msg.WheelState
        ``msg``.
    """
    set_stamp(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    msg.cycle = cycle
    msg.raw_counts = reading.raw
    msg.counts = reading.counts
    msg.angle = reading.angle
    msg.velocity = reading.velocity
    msg.applied_voltage = command.volts
    msg.faults = int(faults)
    if tracker is not None:
        msg.answered_cycle, msg.answer_latency = tracker.take_answer()
        msg.missed_samples = tracker.counts["missed"]
        msg.stale_commands = tracker.counts["stale"]
    else:
        msg.answer_latency = math.nan
    return msg


def fill_true_pose(msg, stamp, pose, velocity=None, frame_id="odom", child_frame_id="base_link"):
    """Fill an ``Odometry`` (odom -> base_link) with the simulated true pose.

    Parameters
    ----------
    msg : nav_msgs.msg.Odometry
        Message to fill (modified in place).
    stamp : builtin_interfaces.msg.Time or conversions.Stamp
        Time of the pose.
    pose : tuple of float
        ``(x [m], y [m], theta [rad])`` in odom.
    velocity : array_like, shape (3,), optional
        World-frame rates ``(xdot [m/s], ydot [m/s], thetadot [rad/s])``;
        written as the base_link twist (REP-105) when given.
    frame_id, child_frame_id : str
        Header frame (odom) and child frame (base_link): the hardware node's
        ``odom_frame`` and ``frame_id`` (a robot's namespace prefixes them).

    Returns
    -------
    nav_msgs.msg.Odometry
        ``msg``.
    """
    x, y, th = pose
    set_stamp(msg.header.stamp, stamp)
    msg.header.frame_id = frame_id
    msg.child_frame_id = child_frame_id
    msg.pose.pose.position.x = x
    msg.pose.pose.position.y = y
    msg.pose.pose.orientation.z = math.sin(th / 2.0)
    msg.pose.pose.orientation.w = math.cos(th / 2.0)
    if velocity is not None:  # world-frame rates -> base_link twist
        c, s = math.cos(th), math.sin(th)
        msg.twist.twist.linear.x = c * velocity[0] + s * velocity[1]
        msg.twist.twist.linear.y = -s * velocity[0] + c * velocity[1]
        msg.twist.twist.angular.z = float(velocity[2])
    return msg


def fill_mocap_pose(msg, stamp_ns, frame_id, position, quaternion):
    """Fill a ``geometry_msgs/PoseStamped`` with one emulated motion-capture sample.

    Parameters
    ----------
    msg : geometry_msgs.msg.PoseStamped
        Message to fill (modified in place).
    stamp_ns : int
        Capture instant [ns] (the stamps' clock).
    frame_id : str
        The motion-capture world frame.
    position : sequence of 3 float
        ``(x, y, z)`` of the marker set [m].
    quaternion : sequence of 4 float
        ``(x, y, z, w)`` of the marker set.

    Returns
    -------
    geometry_msgs.msg.PoseStamped
        ``msg``.
    """
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.frame_id = frame_id
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z = (float(v) for v in position)
    q.x, q.y, q.z, q.w = (float(v) for v in quaternion)
    return msg


def diagnostic_status(state, cfg, stats, estopped, gate, fault_text, backend, tracker=None,
                      link=None):
    """Condense the hardware node's state into one diagnostic status.

    Parameters
    ----------
    state : str
        Lifecycle state label (``"active"``, ...).
    cfg : omni_polar_hw.node_config.NodeConfig or None
        The configuration, None before configure.
    stats : CycleStats
        Loop counters; ``stats.rate`` is reported as the achieved rate [Hz].
    estopped : bool
        Whether the e-stop is latched.
    gate : omni_polar_hw.safety.CommandGate or None
        The command gate (its counters and latched faults), None before configure.
    fault_text : str
        Text of the last fault, "" if none.
    backend : omni_polar_hw.backends.base.Backend or None
        The open backend (its health), None when closed.
    tracker : omni_polar_hw.sample_sync.AnswerTracker or None
        The sample clock's counts (missed samples, stale commands) and the
        read→write latency p50 / p99 / max [ms] of its recent answers.
    link : omni_polar_hw.reconnect.Reconnector or None
        The board link's reconnect state (serial backend with reconnect).

    Returns
    -------
    diagnostic_msgs.msg.DiagnosticStatus
        ERROR on a fault (a board fault being mended: named in the text), WARN on
        a latched e-stop or within a while of a board fault mended, else OK.
    """
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    st = DiagnosticStatus()
    st.name = "hardware_node: hardware"
    st.hardware_id = cfg.backend.value if cfg else "none"
    level, text = DiagnosticStatus.OK, "ok"
    vals = {"state": state,
            "rate_hz_target": f"{cfg.rate_hz if cfg else 0.0:.1f}",
            "rate_hz_achieved": f"{stats.rate:.1f}", "estop": str(estopped)}
    vals.update({k: str(v) for k, v in stats.counts.items()})
    if tracker is not None:
        vals["sync"] = tracker.mode.value
        c = tracker.counts
        vals.update(missed_samples=str(c["missed"]), stale_commands=str(c["stale"]),
                    answered_samples=str(c["answered"]))
        vals.update(tracker.latency_summary())
    if gate is not None:
        vals.update({k: str(v) for k, v in gate.counts.items()})
        vals["latched_faults"] = str(gate.latched)
        # Arrival minus stamp of the last command: the clock offset to the controller's host.
        vals["command_stamp_gap_s"] = f"{getattr(gate, 'last_stamp_gap', math.nan):+.3f}"
        if gate.latched:
            level, text = DiagnosticStatus.ERROR, fault_text or "fault latched"
    if fault_text and level == DiagnosticStatus.OK:
        level, text = DiagnosticStatus.ERROR, fault_text
    if backend is not None:
        h = backend.health()
        vals["backend_status"] = h.status.value
        vals["backend_message"] = h.message
        vals["backend_errors"] = str(h.errors)
        vals.update({f"backend_{k}": v for k, v in (h.details or {}).items()})
    if link is not None:
        vals.update(link=link.state.value, link_attempts=str(link.attempts),
                    link_recoveries=str(link.recoveries))
        note = link.note(time.monotonic())
        if note and level == DiagnosticStatus.OK:
            level, text = DiagnosticStatus.WARN, note
    if level == DiagnosticStatus.OK and estopped:
        level, text = DiagnosticStatus.WARN, "e-stop latched"
    st.level, st.message = level, text
    st.values = [KeyValue(key=k, value=v) for k, v in vals.items()]
    return st
