"""Identification from one recorded run: the data, its checks and the window equations.

A `Recording` is what a bag of an excitation run holds, as arrays: the wheel
angles at the reading stamps, the voltages applied between readings, and the
injected part of them. `check_recording` refuses what cannot be identified
from, with a `RecordingError` naming the problem.

The fit does not differentiate the encoder angles. It integrates the wheel
equation against a hat function ``phi`` (0 at ``t_{k-m}``, 1 at ``t_k``, 0 at
``t_{k+m}``, linear in between: a modulating function), which moves the
derivative onto ``phi``::

    int omega' phi dt = (q_{k+m} - q_k) / T_R - (q_k - q_{k-m}) / T_L      (exact)

with ``T_L``, ``T_R`` the two halves' lengths from the stamps, so uneven
sampling costs nothing. On the right-hand side a voltage held over each
interval (zero-order hold, switching ``latency`` after the reading) gives
``int U phi dt`` exactly; a term held constant over the window (a friction
sign) gives ``sign int phi dt``; a speed term uses the interval's mean speed
``Delta q / h`` (error of order ``h^2 omega''``). Each window is one linear
equation in the parameters (`Windows`);
`omni_polar_control.core.identification.stats` solves them.
"""

from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import OmniPolarError

MIN_DURATION_S = 10.0   # shortest recording identified from
MIN_SAMPLES = 200
SATURATED_SHARE = 0.9   # a wheel at its peak voltage this often is "saturated throughout"
LONG_INTERVAL = 1.8     # an interval longer than this many periods: a stall, left out


class RecordingError(OmniPolarError):
    """A recording the parameters cannot be identified from.

    Parameters
    ----------
    problem : str
        What is wrong, in a few words (``"too short"``, ``"no motion"``, ...).
    detail : str
        The numbers that show it and what to do.
    """

    def __init__(self, problem, detail):
        self.problem = problem
        self.detail = detail
        super().__init__(f"{problem}: {detail}")


@dataclass(frozen=True)
class Recording:
    """One run's wheel data.

    Attributes
    ----------
    t : numpy.ndarray, shape (N,)
        Reading stamps [s], increasing.
    angle : numpy.ndarray, shape (N, 3)
        Wheel angles at the readings [rad] (from the encoder counts).
    volts : numpy.ndarray, shape (N, 3)
        ``volts[k]``: the voltage applied [V] when reading ``k`` was published
        (``wheel_states.applied_voltage``); see ``shift`` of `Windows`.
    injected : numpy.ndarray, shape (N, 3), or None
        The injected part of ``volts[k]`` [V] (NaN where unknown).
    latency : numpy.ndarray, shape (N,), or None
        ``latency[k]``: after reading ``k - 1``, how long the previous voltage
        still held [s] (``wheel_states.answer_latency``; NaN = 0).
    valid : numpy.ndarray of bool, shape (N,), or None
        False for readings with a counter fault (their windows are left out).
    plan : dict or None
        What the excitation's staircase and probes did
        (`omni_polar_control.core.identification.plan_report`), if recorded.
    """

    t: np.ndarray
    angle: np.ndarray
    volts: np.ndarray
    injected: np.ndarray | None = None
    latency: np.ndarray | None = None
    valid: np.ndarray | None = None
    plan: dict | None = None

    def __post_init__(self):
        n = np.shape(self.t)[0] if np.ndim(self.t) == 1 else -1
        for name in ("angle", "volts", "injected"):
            v = getattr(self, name)
            if v is not None and np.shape(v) != (n, 3):
                raise RecordingError("malformed", f"{name} must have shape ({n}, 3), "
                                     f"got {np.shape(v)}")
        for name in ("latency", "valid"):
            v = getattr(self, name)
            if v is not None and np.shape(v) != (n,):
                raise RecordingError("malformed", f"{name} must have shape ({n},)")

    @property
    def duration(self):
        """Time from the first reading to the last [s]."""
        return float(self.t[-1] - self.t[0]) if len(self.t) > 1 else 0.0

    def part(self, start, stop):
        """Return the readings ``start:stop`` as a new `Recording`."""
        def cut(v):
            return None if v is None else v[start:stop]

        return Recording(self.t[start:stop], self.angle[start:stop], self.volts[start:stop],
                         cut(self.injected), cut(self.latency), cut(self.valid), self.plan)


def check_recording(rec, min_duration_s=MIN_DURATION_S):
    """Raise `RecordingError` if ``rec`` cannot be identified from; return ``rec``.

    Too short (under ``min_duration_s`` or `MIN_SAMPLES` readings), stamps not
    increasing, non-finite data, saturated throughout (a wheel at its peak
    voltage in more than 90 % of the readings: the data then show the limit,
    not the drive), no voltage, or no motion (a wheel that turned less than
    50 encoder counts' worth).
    """
    n = len(rec.t)
    if n < MIN_SAMPLES or rec.duration < min_duration_s:
        raise RecordingError("too short", f"{n} readings over {rec.duration:.1f} s; need "
                             f">= {MIN_SAMPLES} over >= {min_duration_s:.0f} s of excitation")
    if not np.all(np.diff(rec.t) > 0.0):
        raise RecordingError("stamps", "reading stamps must increase")
    if not (np.all(np.isfinite(rec.angle)) and np.all(np.isfinite(rec.volts))):
        raise RecordingError("non-finite", "angles or voltages contain NaN or inf")
    peak = np.max(np.abs(rec.volts), axis=0)
    for i in range(3):
        if peak[i] <= 1e-6:
            raise RecordingError("no voltage", f"wheel {i + 1} got 0 V throughout")
        at_peak = np.mean(np.abs(rec.volts[:, i]) >= 0.99 * peak[i])
        if at_peak > SATURATED_SHARE:
            raise RecordingError(
                "saturated throughout", f"wheel {i + 1} is at +-{peak[i]:.2f} V in "
                f"{100 * at_peak:.0f} % of the readings: lower the excitation's amplitude")
    quantum = count_quantum(rec.angle)
    span = np.ptp(rec.angle, axis=0)
    for i in range(3):
        if span[i] < 50.0 * quantum[i]:
            raise RecordingError("no motion", f"wheel {i + 1} turned {span[i]:.4g} rad "
                                 "(under 50 counts): was the robot driven, or e-stopped?")
    return rec


def count_quantum(angle):
    """Return each wheel's smallest angle step [rad], shape (3,) (the encoder count)."""
    d = np.abs(np.diff(angle, axis=0))
    out = np.empty(3)
    for i in range(3):
        pos = d[:, i][d[:, i] > 1e-12]
        out[i] = float(np.min(pos)) if pos.size else 1e-6
    return out


class Windows:
    """The window equations of a recording (see the module docstring).

    Parameters
    ----------
    rec : Recording
    m : int
        Half-width of the hat in readings, >= 1.
    shift : int
        0: ``volts[k]`` was applied over the interval ending at reading ``k``
        (sample-triggered: the answer to ``k - 1`` written after it);
        1: over the interval starting at ``k`` (written in the cycle of ``k``).
    v_min : float or None
        A wheel counts as moving in a window when every interval's mean
        speed is above this [rad/s] with one sign; None = 3 counts a reading.

    Attributes
    ----------
    k : numpy.ndarray of int, shape (n,)
        Centre reading of each window.
    y : (n, 3)   ``int omega' phi`` per wheel [rad/s].
    speed : (n, 3)   ``int omega phi`` [rad].
    volts, injected : (n, 3)   ``int U phi``, ``int U_inj phi`` [V s].
    phi : (n,)   ``int phi`` [s].
    sign, moving : (n, 3)   the wheel's direction, and whether it moved throughout.
    speed_lag : (n, 3)   ``speed`` of the window ``2 m + 1`` readings earlier (an instrument).
    """

    def __init__(self, rec, m, shift=0, v_min=None):
        if int(m) < 1 or shift not in (0, 1):
            raise OmniPolarError(f"Windows: m must be >= 1 and shift 0 or 1, got {m}, {shift}")
        self.rec, self.m, self.shift = rec, int(m), shift
        t, q = rec.t, rec.angle
        h = np.diff(t)                                  # interval j + 1 is (t_j, t_j+1]
        self.v_int = np.diff(q, axis=0) / h[:, None]    # mean speed of each interval
        if v_min is None:
            v_min = 3.0 * float(np.max(count_quantum(q))) / float(np.median(h))
        self.v_min = v_min
        m = self.m
        lo = m + (2 * m + 1)  # room for the lagged window too
        k = np.arange(lo, len(t) - m)
        self._phi_weights(t, k)
        self.k = k
        self.y = (q[k + m] - q[k]) / (t[k + m] - t[k])[:, None] \
            - (q[k] - q[k - m]) / (t[k] - t[k - m])[:, None]
        self.speed = self.integrate(self.v_int)
        self.volts = self._volts_integral(rec.volts)
        inj = rec.injected
        self.injected = None if inj is None or not np.any(np.isfinite(inj)) \
            else self._volts_integral(np.nan_to_num(inj))
        self.phi = self.w.sum(axis=1)
        self.speed_lag = self.integrate(self.v_int, lag=2 * m + 1)
        self.sign, self.moving = self._directions(k)
        # Left out: windows with a faulty reading, or an interval over 1.8 periods (a stall:
        # the sim backend caps its step then, so the stamps and the plant part company).
        bad_reading = np.zeros(len(t), dtype=bool) if rec.valid is None else ~rec.valid
        bad_reading[1:] |= h > LONG_INTERVAL * np.median(h)
        bad = np.concatenate([[0], np.cumsum(bad_reading)])
        self.ok = bad[k + m + 1] - bad[k - lo] == 0

    # --- weights of the hat on each interval ------------------------------------------
    def _phi_weights(self, t, k):
        """Interval weights ``int_interval phi dt`` (n, 2m) and ``phi`` at their ends."""
        m = self.m
        offs = np.arange(-m + 1, m + 1)                 # interval ending at reading k + o
        j_end = k[:, None] + offs[None, :]
        t_l, t_c, t_r = t[k - m], t[k], t[k + m]

        def phi(tt):
            left = (tt - t_l[:, None]) / (t_c - t_l)[:, None]
            right = (t_r[:, None] - tt) / (t_r - t_c)[:, None]
            return np.where(tt <= t_c[:, None], left, right)

        self.phi_start, self.phi_end = phi(t[j_end - 1]), phi(t[j_end])
        self.h = t[j_end] - t[j_end - 1]
        self.j_end = j_end
        self.w = 0.5 * self.h * (self.phi_start + self.phi_end)

    def integrate(self, per_interval, lag=0):
        """Return ``int g phi dt`` for ``g`` constant on each interval.

        Parameters
        ----------
        per_interval : numpy.ndarray, shape (N - 1, ...)
            Value on each interval (row ``j`` on ``(t_j, t_j+1]``).
        lag : int
            Evaluate on the window this many readings earlier (weights of this one).
        """
        vals = per_interval[self.j_end - 1 - lag]
        w = self.w.reshape(self.w.shape + (1,) * (vals.ndim - 2))
        return (vals * w).sum(axis=1)

    def _volts_integral(self, volts):
        """``int U phi dt`` with the hold, the shift and the switching latency."""
        n = len(volts)
        idx = np.arange(1, n) - self.shift          # the voltage of interval j -> j + 1
        held = volts[np.clip(idx, 0, n - 1)]
        prev = volts[np.clip(idx - 1, 0, n - 1)]
        total = self.integrate(held)
        lat = self.rec.latency
        if lat is None or self.shift != 0:
            return total
        lam = np.nan_to_num(lat[1:], nan=0.0)[self.j_end - 1]
        lam = np.clip(lam, 0.0, self.h)
        phi_a = self.phi_start + (self.phi_end - self.phi_start) * lam / self.h
        part = 0.5 * lam * (self.phi_start + phi_a)   # int phi over the still-held part
        d = (prev - held)[self.j_end - 1]
        return total + (d * part[..., None]).sum(axis=1)

    def _directions(self, k):
        """Each wheel's sign and whether it moved one way over the window and the lagged one."""
        m = self.m
        pos = self.v_int > self.v_min
        neg = self.v_int < -self.v_min
        cp = np.vstack([np.zeros((1, 3)), np.cumsum(pos, axis=0)])
        cn = np.vstack([np.zeros((1, 3)), np.cumsum(neg, axis=0)])
        first, last = k - m - (2 * m + 1), k + m        # intervals first..last-1 (0-based)
        span = last - first
        all_pos = cp[last] - cp[first] == span[:, None]
        all_neg = cn[last] - cn[first] == span[:, None]
        return np.where(all_pos, 1.0, np.where(all_neg, -1.0, 0.0)), all_pos | all_neg
