"""One experiment run of the trajectory node: its goal, progress and metrics (no ROS).

What the action ``~/run`` (``omni_polar_msgs/action/RunTrajectory``) of
`omni_polar_control.nodes.trajectory_action` runs and reports; the node only
converts messages to and from these.

`RunGoal` checks a goal and names the node parameters it sets: a named
scenario, or a curve with its mode, or neither (the node's current
reference), for ``duration_s`` of reference time (holds do not count: the
reference stands still while the controller holds 0 V).

`RunMetrics` takes every reference sample the node publishes and every
controller state of the run. Its errors are those of ``bag_report``'s
``rms_position_error_measured_m`` on a bag of the same run, computed the same
way: for each state with the law running (``STATUS_RUNNING``) and a pose, the
distance between the measured position (the pose its cycle stepped on) and
the latest published reference stamped at or before the state, carried to
the pose's stamp along its derivatives (`references.carry`); over the states
stamped ``settle_time_s`` or later after the first such state. Not the
state's own ``pose_error``: after a restart the controller soft-starts from
the robot's pose, and its error is against that blend, not the reference
(0.05 mm against 28 mm on a run measured here). The peak voltage is the
largest commanded |U| over every state of the run, as ``max_abs_voltage_v``
is the whole run's.
"""

import bisect
import math
from dataclasses import dataclass

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.reference.references import carry

#: The modes of a user curve (the trajectory node's ``mode`` parameter).
MODES = ("tracking", "path_following", "regulation")
#: Published reference samples kept to look a state's up in (seconds of them at 100 Hz).
REFERENCES_KEPT = 500


def position_error(z, z_d):
    """Return the distance [m] between the positions of two polar poses.

    Parameters
    ----------
    z, z_d : sequence of float
        Polar poses ``(r, phi, theta)`` [m, rad, rad] about the same pole;
        the heading does not count.

    Returns
    -------
    float
        ``|xy(z) - xy(z_d)|`` [m].
    """
    r, phi, r_d, phi_d = float(z[0]), float(z[1]), float(z_d[0]), float(z_d[1])
    return math.hypot(r * math.cos(phi) - r_d * math.cos(phi_d),
                      r * math.sin(phi) - r_d * math.sin(phi_d))


@dataclass(frozen=True)
class RunGoal:
    """A checked goal of one run.

    Attributes
    ----------
    scenario : str
        A named scenario, or "" (then ``curve`` and ``mode``).
    curve : str
        User curve ``r = f(phi)`` [m], or "" (with ``scenario`` "" too: the
        node's current reference).
    mode : str
        One of `MODES` for the curve.
    duration_s : float
        Reference time to run [s], > 0.
    settle_time_s : float
        Errors count from this long after the first running state [s], >= 0.
    """

    scenario: str
    curve: str
    mode: str
    duration_s: float
    settle_time_s: float

    @classmethod
    def from_fields(cls, scenario, curve, mode, duration_s, settle_time_s, scenarios=()):
        """Return the goal of the given fields, checked.

        Parameters
        ----------
        scenario, curve, mode : str
            As the attributes; ``mode`` "" is tracking.
        duration_s, settle_time_s : float
            [s].
        scenarios : collection of str
            The known scenario names.

        Raises
        ------
        ParameterError
            Naming the field and its value: an unknown scenario or mode, a
            scenario and a curve both given, a duration not > 0 or a settle
            time not in [0, duration).
        """
        scenario, curve, mode = str(scenario).strip(), str(curve).strip(), str(mode).strip()
        mode = mode or "tracking"
        if scenario and scenario not in scenarios:
            raise ParameterError("scenario", scenario,
                                 f"must be one of {', '.join(sorted(scenarios))}")
        if scenario and curve:
            raise ParameterError("curve", curve, "must be empty when a scenario is given")
        if mode not in MODES:
            raise ParameterError("mode", mode, f"must be one of {', '.join(MODES)}")
        duration = require_range("duration", duration_s, 0.0, 1e6, low_open=True)
        settle = require_range("settle_time", settle_time_s, 0.0, duration, high_open=True)
        return cls(scenario, curve, mode, duration, settle)

    def parameters(self):
        """Return the node parameters ``{name: value}`` this goal sets (none: keep them)."""
        if self.scenario:
            return {"scenario": self.scenario}
        if self.curve:
            return {"scenario": "", "curve": self.curve, "mode": self.mode}
        return {}

    def progress(self, reference_time_s):
        """Return the share [0, 1] of the run done at ``reference_time_s`` [s]."""
        return min(1.0, max(0.0, reference_time_s / self.duration_s))


@dataclass(frozen=True)
class RunSummary:
    """What a run measured (see the module doc).

    Attributes
    ----------
    rms_position_error, max_position_error : float
        [m] over the error window; NaN when it holds no state.
    peak_voltage : float
        Largest |U| commanded over the run [V]; NaN before any state.
    samples : int
        Running states in the error window.
    window_start, window_end : float
        Stamps [s] of its first and last state; NaN when it is empty.
    """

    rms_position_error: float
    max_position_error: float
    peak_voltage: float
    samples: int
    window_start: float
    window_end: float


class RunMetrics:
    """Accumulates a run's errors and voltages (see the module doc).

    Parameters
    ----------
    settle_time_s : float
        Errors count from this long [s] after the first running state's stamp.
    """

    def __init__(self, settle_time_s):
        self.settle_time_s = require_range("settle_time", settle_time_s, 0.0)
        self._ref_stamps, self._refs = [], []
        self._t0 = None
        self._sum_sq = 0.0
        self._max = 0.0
        self._n = 0
        self._peak = math.nan
        self._first = self._last = math.nan
        self.last_error = math.nan  # [m] of the latest running state with a pose

    def add_reference(self, stamp, z_d, z_d_dot, z_d_ddot):
        """Take one published reference sample, stamped ``stamp`` [s] (its header's).

        ``z_d``, ``z_d_dot``, ``z_d_ddot``: 3 floats each [m, rad, rad] and
        their rates [/s, /s^2]. Samples come in stamp order.
        """
        self._ref_stamps.append(float(stamp))
        self._refs.append((tuple(z_d), tuple(z_d_dot), tuple(z_d_ddot)))
        if len(self._refs) > 2 * REFERENCES_KEPT:
            del self._ref_stamps[:REFERENCES_KEPT], self._refs[:REFERENCES_KEPT]

    def reference_at(self, stamp, pose_stamp):
        """Return z_d of the latest sample stamped at or before ``stamp``, at ``pose_stamp``.

        Both [s]; None when no sample is that old.
        """
        i = bisect.bisect_right(self._ref_stamps, stamp) - 1
        if i < 0:
            return None
        z_d, z_d_dot, z_d_ddot = self._refs[i]
        return carry(z_d, z_d_dot, z_d_ddot, pose_stamp - self._ref_stamps[i])[0]

    def add_state(self, stamp, running, pose=None, voltage=()):
        """Take one controller state.

        Parameters
        ----------
        stamp : float
            Its stamp [s] (the start of its cycle).
        running : bool
            The law ran (``STATUS_RUNNING``); held and idle states count for
            the voltage only.
        pose : tuple or None
            ``(pose stamp [s], (r, phi, theta) [m, rad, rad])``: the measured
            pose its cycle stepped on; None when it carries none.
        voltage : sequence of float
            Its commanded voltages [V].
        """
        for u in voltage:
            u = abs(float(u))
            if math.isfinite(u) and not u <= self._peak:  # not <=: NaN peak is replaced
                self._peak = u
        if not running or pose is None:
            return
        z_d = self.reference_at(stamp, pose[0])
        err = math.nan if z_d is None else position_error(pose[1], z_d)
        if not math.isfinite(err):
            return
        self.last_error = err
        if self._t0 is None:
            self._t0 = stamp
        if stamp - self._t0 < self.settle_time_s:
            return
        self._sum_sq += err * err
        self._max = max(self._max, err)
        self._n += 1
        if self._n == 1:
            self._first = stamp
        self._last = stamp

    def summary(self):
        """Return the `RunSummary` of the states taken so far."""
        if self._n == 0:
            return RunSummary(math.nan, math.nan, self._peak, 0, math.nan, math.nan)
        return RunSummary(math.sqrt(self._sum_sq / self._n), self._max, self._peak, self._n,
                          self._first, self._last)
