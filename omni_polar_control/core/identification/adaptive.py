"""Adaptive amplitude: a break-away staircase, then probes that size the excitation.

Before the identification signal (`AmplitudeSearch`, phases `Phase`):

1. **Staircase** (``STAIRCASE``, ``REST``), forward then backward: each wheel
   gets ``n * staircase_step_v`` (n = 1, 2, ...), each level held
   ``staircase_step_s``, no hold. The level at which a wheel turns faster than
   ``breakaway_speed`` the right way is its **break-away voltage** (one step
   resolution, and an upper bound: the true one lies up to a step below it, plus
   what the inertia costs to reach ``breakaway_speed``) -- the
   Coulomb friction as the voltage it takes at the wheel's own input; from then
   on that wheel gets 0 V while the others' staircases go on (a wheel can turn
   alone: the other two contacts then move along their free rollers). A wheel
   that has not moved at ``voltage_limit_v`` has none (NaN, bound
   ``excite.voltage_limit_v``). Then 0 V until every wheel is below
   ``breakaway_speed`` again (at least one step, at most ten).
2. **Probes** (``PROBE``): all wheels one way (the rotation pattern: the robot
   spins on the spot), wheel i at ``a_i`` [V], for ``probe_s``; forward and
   backward probes alternate (each one a reversal, as in the signal; the
   first, from rest, only sets the wheels turning and is not judged). The
   first ``a_i`` is the break-away plus ``rotation_amplitude_v`` (or the
   translation amplitude if the rotation one is 0), within ``voltage_limit_v``.
   After each probe, a wheel whose fastest speed that way is under
   ``target_share_low`` of ``wheel_speed_limit`` gets more
   (``a_b + (a - a_b) target / peak``, ``a_b`` the break-away, target the middle
   of the band: a drive's steady speed grows with the voltage above the
   break-away; at least one staircase step more), one above
   ``target_share_high`` less; one inside the band is settled (``REACHED``).
   The bounds stop it: at ``voltage_limit_v`` (``VOLTAGE_LIMIT``) or after
   ``amplitude_probes`` probes in that direction (``PROBE_LIMIT``, or ``ABOVE``
   for one still too fast).
3. ``DONE``: the signal runs with each wheel's injected voltage scaled, in each
   direction, by ``a_i / rotation_amplitude_v`` (`AmplitudeSearch.scaled`).

The governor and the voltage clip of the excitation act on every phase.
`AmplitudeSearch.plan` is what was done (break-away, amplitudes, shares,
outcomes); `omni_polar_control.core.identification.plan_report` turns it into
lines (which wheel a bound stopped short of the band) and reads it back.
"""

import enum
import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.params.param_table import Param

DIRECTIONS = ("forward", "backward")   # column 0: positive wheel speed, 1: negative
MAX_REST_STEPS = 10                    # a rest lasts at most this many staircase steps


class Phase(enum.Enum):
    """Where the search is."""

    STAIRCASE = "staircase"
    REST = "rest"
    PROBE = "probe"
    DONE = "done"


class Outcome(enum.Enum):
    """How a wheel's amplitude in one direction ended."""

    PENDING = "pending"
    REACHED = "reached"               # inside the target band
    VOLTAGE_LIMIT = "voltage_limit"   # short of the band at excite.voltage_limit_v
    PROBE_LIMIT = "probe_limit"       # short of the band after excite.amplitude_probes
    ABOVE = "above"                   # still above the band after excite.amplitude_probes


#: The outcome -> the parameter that bounded it (a shortfall names it).
BOUND_OF = {Outcome.VOLTAGE_LIMIT: "excite.voltage_limit_v",
            Outcome.PROBE_LIMIT: "excite.amplitude_probes"}


@dataclass(frozen=True)
class AmplitudeConfig:
    """The staircase and the probes (see the module docstring).

    Attributes
    ----------
    adaptive : bool
        False: no staircase, no probes; the fixed amplitudes. Default True.
    staircase_step_v : float
        Voltage step of the staircase [V], > 0. Default 0.5.
    staircase_step_s : float
        How long each level is held [s], > 0. Default 0.25.
    breakaway_speed : float
        Wheel speed that counts as moving [rad/s], > 0. Default 0.05 (two counts
        of a 24000-count encoder a reading at 100 Hz: a single count is no motion).
    probe_s : float
        Length of one probe [s], > 0. Default 2.5 (the signal's rotation dwells: 1.5-3.5).
    amplitude_probes : int
        Most probes per direction, >= 1. Default 4.
    target_share_low, target_share_high : float
        The band of the wheel speed limit each wheel's fastest speed should reach
        in each direction, ``0 < low < high <= 0.95``. Default 0.4, 0.7.
    """

    adaptive: bool = True
    staircase_step_v: float = 0.5
    staircase_step_s: float = 0.25
    breakaway_speed: float = 0.05
    probe_s: float = 2.5
    amplitude_probes: int = 4
    target_share_low: float = 0.4
    target_share_high: float = 0.7

    def __post_init__(self):
        for name in ("staircase_step_v", "staircase_step_s", "breakaway_speed", "probe_s"):
            require_range(name, getattr(self, name), 0.0, low_open=True)
        require_range("amplitude_probes", self.amplitude_probes, 1)
        require_range("target_share_high", self.target_share_high, 0.0, 0.95, low_open=True)
        if not 0.0 < self.target_share_low < self.target_share_high:
            raise ParameterError("target_share_low", self.target_share_low,
                                 f"must be in (0, target_share_high = {self.target_share_high})")


_DEFAULT = AmplitudeConfig()   # one default per value: the rows take the dataclass's

#: The node parameters of the search (``excite.*`` of `excitation.PARAMS`).
PARAMS = (
    Param("excite.adaptive", _DEFAULT.adaptive, "break-away staircase and amplitude "
          "probes before the signal (false: the fixed amplitudes)", "-", read_only=True),
    Param("excite.staircase_step_v", _DEFAULT.staircase_step_v,
          "voltage step of the break-away staircase", "V", 0.01, 12.0, True),
    Param("excite.staircase_step_s", _DEFAULT.staircase_step_s,
          "time each staircase level is held", "s", 0.01, 10.0, True),
    Param("excite.breakaway_speed", _DEFAULT.breakaway_speed, "wheel speed that counts as "
          "broken away (at least two encoder counts a reading)", "rad/s", 0.01, 100.0, True),
    Param("excite.probe_s", _DEFAULT.probe_s, "length of one amplitude probe", "s",
          0.1, 60.0, True),
    Param("excite.amplitude_probes", _DEFAULT.amplitude_probes,
          "most amplitude probes per direction", "-", 1, 100, True),
    Param("excite.target_share_low", _DEFAULT.target_share_low, "each wheel's speed reaches "
          "at least this share of excite.wheel_speed_limit each way", "-", 0.01, 0.9, True),
    Param("excite.target_share_high", _DEFAULT.target_share_high, "and at most this share",
          "-", 0.02, 0.95, True),
)


def config_from_values(values):
    """Return the `AmplitudeConfig` of node parameter ``values`` ({``excite.*``: value})."""
    return AmplitudeConfig(**{p.name.partition(".")[2]: values[p.name] for p in PARAMS})


class AmplitudeSearch:
    """The staircase and the probes of one excitation (see the module docstring).

    Parameters
    ----------
    config : AmplitudeConfig
    voltage_limit_v, wheel_speed_limit : float
        The excitation's bounds [V], [rad/s].
    reference_v : float
        The signal's nominal peak [V] the amplitudes scale (its rotation amplitude).
    """

    def __init__(self, config, voltage_limit_v, wheel_speed_limit, reference_v):
        if not isinstance(config, AmplitudeConfig):
            raise ParameterError("config", config, "must be an AmplitudeConfig")
        self.config = config
        self.limit_v, self.speed_limit, self.reference_v = (
            float(voltage_limit_v), float(wheel_speed_limit), float(reference_v))
        self.phase = Phase.STAIRCASE
        self.breakaway = np.full((3, 2), math.nan)   # [V], columns forward, backward
        self.amplitude = np.zeros((3, 2))            # [V]
        self.peak_share = np.full((3, 2), math.nan)  # fastest speed of the last probe / limit
        self.outcome = [[Outcome.PENDING] * 2 for _ in range(3)]
        self.probes = [0, 0]
        self.finished_at = None                      # [s] since the start
        self._test, self._level, self._since = 0, 1, None   # direction, level, its start
        self._rising = np.ones(3, dtype=bool)   # wheels whose staircase goes on
        self._dir, self._peak, self._warm = 0, np.zeros(3), True

    @property
    def done(self):
        """True once the signal may run."""
        return self.phase is Phase.DONE

    def hold_on(self):
        """Return whether the excitation's position hold acts now (not on the staircase)."""
        return self.phase is Phase.PROBE

    def step(self, t, omega):
        """Return the wheel voltages [V], shape (3,), at ``t`` [s] for speeds ``omega`` [rad/s]."""
        if self._since is None:
            self._since = t
        c, u = self.config, np.zeros(3)
        if self.phase is Phase.STAIRCASE:
            col = self._test
            sign = 1.0 - 2.0 * col
            level = min(self._level * c.staircase_step_v, self.limit_v)
            for i in np.flatnonzero(self._rising):
                if sign * omega[i] > c.breakaway_speed:
                    self.breakaway[i, col], self._rising[i] = level, False
            if t - self._since >= c.staircase_step_s:
                if level >= self.limit_v:
                    self._rising[:] = False   # no break-away within the voltage limit
                self._level, self._since = self._level + 1, t
                level = min(self._level * c.staircase_step_v, self.limit_v)
            if not self._rising.any():
                self._enter(Phase.REST, t)
            u = sign * level * self._rising
        elif self.phase is Phase.REST:
            waited = t - self._since
            still = np.all(np.abs(omega) < c.breakaway_speed)
            if waited >= c.staircase_step_s and (still or waited >= MAX_REST_STEPS
                                                 * c.staircase_step_s):
                self._test += 1
                if self._test < 2:
                    self._level, self._rising[:] = 1, True
                    self._enter(Phase.STAIRCASE, t)
                    return self.step(t, omega)
                self._start_probes(t)
        if self.phase is Phase.PROBE:
            u = self._probe(t, omega)
        if self.phase is Phase.DONE and self.finished_at is None:
            self.finished_at = t
        return u

    def _enter(self, phase, t):
        self.phase, self._since = phase, t

    def _start_probes(self, t):
        first = self.reference_v + np.nan_to_num(self.breakaway, nan=self.limit_v)
        self.amplitude = np.minimum(first, self.limit_v)
        self._dir, self._peak = 0, np.full(3, -math.inf)
        self._enter(Phase.PROBE, t)

    def _probe(self, t, omega):
        """One probe's voltages; at its end the update of the amplitudes."""
        col = self._dir
        sign = 1.0 - 2.0 * col
        if t - self._since < self.config.probe_s:
            self._peak = np.maximum(self._peak, sign * np.asarray(omega, dtype=float))
            return sign * self.amplitude[:, col]
        if self._warm:
            self._warm = False   # the first probe, from rest, only sets the wheels turning
        else:
            self._settle(col)
        if any(o is Outcome.PENDING for row in self.outcome for o in row):
            self._dir, self._peak = 1 - col, np.full(3, -math.inf)   # always a reversal
            self._since = t
            return self._probe(t, omega)
        self.phase = Phase.DONE
        return np.zeros(3)

    def _settle(self, col):
        """Judge the probe just ended in direction ``col``; raise or lower the pending ones."""
        c = self.config
        self.probes[col] += 1
        last = self.probes[col] >= c.amplitude_probes
        target = 0.5 * (c.target_share_low + c.target_share_high) * self.speed_limit
        for i in range(3):
            share = max(float(self._peak[i]), 0.0) / self.speed_limit
            self.peak_share[i, col] = share
            if self.outcome[i][col] is not Outcome.PENDING:
                continue
            a = float(self.amplitude[i, col])
            base = float(np.nan_to_num(self.breakaway[i, col], nan=0.0))
            base = min(base, a - c.staircase_step_v) if a > c.staircase_step_v else 0.0
            if c.target_share_low <= share <= c.target_share_high:
                self.outcome[i][col] = Outcome.REACHED
            elif share < c.target_share_low:
                if a >= self.limit_v - 1e-9:
                    self.outcome[i][col] = Outcome.VOLTAGE_LIMIT
                elif last:
                    self.outcome[i][col] = Outcome.PROBE_LIMIT
                else:
                    grown = base + (a - base) * target / max(share * self.speed_limit,
                                                             0.1 * target)
                    self.amplitude[i, col] = min(max(grown, a + c.staircase_step_v),
                                                 self.limit_v)
            elif last:
                self.outcome[i][col] = Outcome.ABOVE
            else:
                self.amplitude[i, col] = max(base + (a - base) * target / (share
                                             * self.speed_limit), 0.5 * a)

    def gains(self):
        """Return the signal's per-wheel gains (3, 2): ``a_i / reference_v`` each way."""
        return self.amplitude / self.reference_v

    def scaled(self, volts):
        """Return the injected ``volts`` (3,) with each wheel's gain for its sign."""
        v = np.asarray(volts, dtype=float)
        g = self.gains()
        return v * np.where(v >= 0.0, g[:, 0], g[:, 1])

    def plan(self):
        """Return what the search did, JSON-able (None for NaN)."""
        def rows(a):
            return [[None if not math.isfinite(x) else round(float(x), 6) for x in r] for r in a]

        c = self.config
        return {"phase": self.phase.value, "directions": list(DIRECTIONS),
                "breakaway_v": rows(self.breakaway), "amplitude_v": rows(self.amplitude),
                "peak_share": rows(self.peak_share),
                "outcome": [[o.value for o in r] for r in self.outcome],
                "probes": list(self.probes), "staircase_step_v": c.staircase_step_v,
                "target_share": [c.target_share_low, c.target_share_high],
                "voltage_limit_v": self.limit_v, "wheel_speed_limit": self.speed_limit,
                "reference_v": self.reference_v, "finished_at_s": self.finished_at}

