"""Safe excitation for identifying a robot: a known signal on a weak position hold.

`ExcitationController` drives the three wheels with an identification signal
(`ExcitationSignal`) added to a weak loop that keeps the robot near where it
started, and bounds what comes out. It has the controllers' interface
(``reset``, ``step(measurement, reference, dt) -> ControlOutput``,
``last_fault``), so ``controller_node`` runs it like a law (``controller:
excite``) and every watchdog, timeout and e-stop of the graph stays in force;
the reference is not used. The injected part of each command is kept apart
(`ExcitationController.injected`) and published on its own, so the fit can
use it as an instrument (docs/identification.md).

The signal, in wheel space, is a sum of three channels that move the body in
three independent ways: ``rotation`` (all wheels alike: the robot spins in
place, so it stays put however slow the channel is) and two translations
(``s(0)`` and ``c(0)`` of `kinematics`, scaled to a largest entry of 1)::

    U_inj(t) = e(t) [A_rot x_rot(t) (1, 1, 1) + g A_tr (x_x(t) s^ + x_y(t) c^)]

``e(t)`` ramps in over ``ramp_s`` and out at ``duration_s``; ``g`` (the edge
gate) fades the translations out in the outer 30 % of ``radius_m``.
``multisine``: each ``x`` is a random-phase sum of cosines of period
``period_s``, normalised to a peak of 1, on disjoint harmonics (rotation
1-6, x odd 7-39, y even 8-40: the channels are orthogonal over a period,
the rotation slow enough to show the time constant of the drives).
``prbs``: random-dwell steps with every step a direction reversal: rotation
levels +-1 or +-0.5 held 1.5-3.5 s, translations +-1 held 0.15-0.6 s.
Every channel reverses direction, so Coulomb friction (which follows the
sign of the speed) and a constant disturbance can be told apart.

Before the signal, with ``amplitude.adaptive`` (the default), a break-away
staircase per wheel and direction and a few probes size the amplitude of
each wheel and direction (`adaptive`: the signal's clock starts after them,
each wheel's injected voltage is scaled for its sign; the hold is off on
the staircase).

The hold: with ``d`` the displacement from the start position (from the
polar pose ``x = r cos phi``, ``y = r sin phi``), the wanted body velocity is
``v_d = -k_p d / max(1 - (|d| / radius)^2, 0.2)`` (stiffer towards the edge,
at most 0.1 m/s), as wheel speeds ``omega_d = P(0) Rot(-theta) v_d / R``;
``U_hold = k_v (omega_d - (omega - mean(omega)))``: a weak speed loop on
the translation only (the heading is free; the rotation channel has zero
mean). Then the bounds, in this order: a wheel faster than 70 % of
``wheel_speed_limit`` gets less voltage in its direction of motion, none at
95 % (``OMEGA_STAR_LIMITED``), and each wheel is clipped to
``voltage_limit_v`` (``VOLTAGE_SATURATED``).
"""

import math
from dataclasses import dataclass

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_range
from omni_polar_control.core.identification import adaptive
from omni_polar_control.core.identification.excite_signal import ExcitationSignal
from omni_polar_control.core.kinematics import Geometry, sc_vectors
from omni_polar_control.core.params.param_table import Param
from omni_polar_control.core.types import ControlOutput, LimitFlags, zero_output

SIGNALS = ("multisine", "prbs")
EDGE_SHARE = 0.3          # the translations fade out over the outer 30 % of the radius
HOLD_SPEED_MAX = 0.1      # [m/s] the hold never asks for more
GOVERNOR = (0.7, 0.95)    # share of the speed limit where the governor starts, and stops U


@dataclass(frozen=True)
class ExcitationConfig:
    """Bounds and shape of the excitation (defaults: the safe ones).

    Attributes
    ----------
    voltage_limit_v : float
        Bound on every wheel's voltage [V], > 0. Default 12.
    wheel_speed_limit : float
        Wheel speed the governor keeps under [rad/s], > 0. Default 10.
    radius_m : float
        Distance from the start the robot is kept within [m], > 0. Default 0.5.
    duration_s : float
        Length of the signal [s] (ramps included); then the hold alone. Default 60.
    signal : str
        ``multisine`` or ``prbs``.
    rotation_amplitude_v, translation_amplitude_v : float
        Peak of the rotation channel and of each translation channel [V], >= 0.
    period_s : float
        Multisine period [s]: its lowest frequency is ``1 / period_s``.
    ramp_s : float
        Fade-in and fade-out time [s].
    hold_position_gain : float
        ``k_p`` [1/s] of the hold.
    hold_speed_gain : float
        ``k_v`` [V s/rad] of the hold.
    seed : int
        Seed of the phases (multisine) or the dwell times (prbs).
    amplitude : adaptive.AmplitudeConfig
        The break-away staircase and the amplitude probes before the signal
        (`adaptive`; its ``adaptive`` False: the fixed amplitudes above).
    """

    voltage_limit_v: float = 12.0
    wheel_speed_limit: float = 10.0
    radius_m: float = 0.5
    duration_s: float = 60.0
    signal: str = "prbs"
    rotation_amplitude_v: float = 7.0
    translation_amplitude_v: float = 4.0
    period_s: float = 20.0
    ramp_s: float = 2.0
    hold_position_gain: float = 1.0
    hold_speed_gain: float = 0.3
    seed: int = 0
    amplitude: adaptive.AmplitudeConfig = adaptive.AmplitudeConfig()

    def __post_init__(self):
        for name in ("voltage_limit_v", "wheel_speed_limit", "radius_m", "duration_s",
                     "period_s"):
            require_range(name, getattr(self, name), 0.0, low_open=True)
        for name in ("rotation_amplitude_v", "translation_amplitude_v", "ramp_s",
                     "hold_position_gain", "hold_speed_gain"):
            require_range(name, getattr(self, name), 0.0)
        if self.signal not in SIGNALS:
            raise ParameterError("signal", self.signal, f"must be one of {', '.join(SIGNALS)}")
        if self.rotation_amplitude_v + self.translation_amplitude_v <= 0.0:
            raise ParameterError("rotation_amplitude_v", self.rotation_amplitude_v,
                                 "and translation_amplitude_v must not both be 0")
        if 2.0 * self.ramp_s >= self.duration_s:
            raise ParameterError("ramp_s", self.ramp_s, "must be < duration_s / 2")


#: The node parameters of the excitation (``controller_node``, ``controller: excite``).
PARAMS = (
    Param("excite.voltage_limit_v", 12.0, "bound on each wheel's voltage", "V", 0.1, 48.0, True),
    Param("excite.wheel_speed_limit", 10.0, "wheel speed the excitation keeps under", "rad/s",
          0.1, 200.0, True),
    Param("excite.radius_m", 0.5, "distance from the start the robot is kept within", "m",
          0.01, 100.0, True),
    Param("excite.duration_s", 60.0, "length of the signal (after the staircase and probes); "
          "then the hold alone", "s",
          1.0, 3600.0, True),
    Param("excite.signal", "prbs", "identification signal", "-", read_only=True,
          choices=SIGNALS),
    Param("excite.rotation_amplitude_v", 7.0, "peak of the rotation channel", "V", 0.0, 48.0,
          True),
    Param("excite.translation_amplitude_v", 4.0, "peak of each translation channel", "V",
          0.0, 48.0, True),
    Param("excite.period_s", 20.0, "multisine period (lowest frequency 1/period)", "s",
          1.0, 600.0, True),
    Param("excite.ramp_s", 2.0, "fade-in and fade-out time", "s", 0.0, 60.0, True),
    Param("excite.hold_position_gain", 1.0, "position gain k_p of the hold", "1/s", 0.0, 100.0,
          True),
    Param("excite.hold_speed_gain", 0.3, "speed gain k_v of the hold", "V s/rad", 0.0, 100.0,
          True),
    Param("excite.seed", 0, "seed of the signal", "-", 0, 2**31 - 1, True),
) + adaptive.PARAMS


def config_from_values(values):
    """Return the `ExcitationConfig` of node parameter ``values`` ({``excite.*``: value})."""
    own = PARAMS[:len(PARAMS) - len(adaptive.PARAMS)]
    return ExcitationConfig(**{p.name.partition(".")[2]: values[p.name] for p in own},
                            amplitude=adaptive.config_from_values(values))


class ExcitationController:
    """Hold plus injected signal, bounded (see the module docstring).

    Parameters
    ----------
    config : ExcitationConfig
    geometry : Geometry
        L, R [m] of the robot (the hold's wheel speeds).
    """

    kind_name = "excite"

    def __init__(self, config, geometry=None):
        if not isinstance(config, ExcitationConfig):
            raise ParameterError("config", config, "must be an ExcitationConfig")
        self.config = config
        self.geometry = geometry if geometry is not None else Geometry()
        self.signal = ExcitationSignal(config)
        s, c = sc_vectors(0.0)
        self._p0 = np.array([s, c, [self.geometry.L] * 3]).T  # P(0), rows per wheel
        c = config
        self._origin = None  # (x0, y0, theta0, t0) of the start
        self.injected = np.zeros(3)
        self.last_fault = None
        self.fault_count = 0
        self._status = (0.0, 0.0, 0.0)
        ref = c.rotation_amplitude_v if config.rotation_amplitude_v > 0.0 \
            else config.translation_amplitude_v
        self.search = adaptive.AmplitudeSearch(
            config.amplitude, config.voltage_limit_v, config.wheel_speed_limit, ref) \
            if config.amplitude.adaptive else None

    def plan(self):
        """Return the search's `adaptive.AmplitudeSearch.plan` (None: fixed amplitudes)."""
        return None if self.search is None else self.search.plan()

    def estimates(self):
        """Return the excitation's state for ``controller_state`` (time, distance, gate)."""
        t, dist, gate = self._status
        return {"excite_time_s": t, "excite_distance_m": dist, "excite_gate": gate}

    def reset(self, measurement, keep_estimates=False):
        """Take the measured pose as the start (kept, with the signal's clock, if asked)."""
        if keep_estimates and self._origin is not None:
            return
        r, phi, theta = (float(v) for v in measurement.z)
        self._origin = (r * math.cos(phi), r * math.sin(phi), theta, float(measurement.t))

    def step(self, measurement, reference, dt):
        """Return the bounded command for ``measurement`` (``reference`` is not used).

        Returns
        -------
        ControlOutput
            ``voltage`` the command, ``omega_star`` the hold's wheel speeds,
            ``pose_error`` the displacement ``(x - x0, y - y0, theta - theta0)``
            [m, m, rad], ``estimates`` the excitation's time, distance, gate.
        """
        self.last_fault = None
        z = np.asarray(measurement.z, dtype=float)
        omega = np.asarray(measurement.omega, dtype=float)
        if z.shape != (3,) or omega.shape != (3,) or not (
                np.all(np.isfinite(z)) and np.all(np.isfinite(omega))
                and math.isfinite(measurement.t)):
            self.last_fault = "non-finite or malformed measurement"
            self.fault_count += 1
            self.injected = np.zeros(3)
            return zero_output()
        if self._origin is None:
            self.reset(measurement)
        c = self.config
        x0, y0, th0, t0 = self._origin
        t = float(measurement.t) - t0
        d = np.array([z[0] * math.cos(z[1]) - x0, z[0] * math.sin(z[1]) - y0])
        dist = float(np.hypot(*d))
        gate = min(max((c.radius_m - dist) / (EDGE_SHARE * c.radius_m), 0.0), 1.0)
        search, hold = self.search, c.hold_speed_gain
        if search is not None and not search.done:   # the staircase and the probes first
            self.injected = search.step(t, omega)
            hold *= search.hold_on()
        else:
            inj = self.signal.volts(t - (search.finished_at if search else 0.0), gate)
            self.injected = inj if search is None else search.scaled(inj)
        k = c.hold_position_gain / max(1.0 - (dist / c.radius_m) ** 2, 0.2)
        v_d = -k * d
        speed = float(np.hypot(*v_d))
        if speed > HOLD_SPEED_MAX:
            v_d *= HOLD_SPEED_MAX / speed
        ct, st = math.cos(z[2]), math.sin(z[2])
        v_body = np.array([ct * v_d[0] + st * v_d[1], -st * v_d[0] + ct * v_d[1], 0.0])
        omega_d = self._p0 @ v_body / self.geometry.R
        u = self.injected + hold * (omega_d - (omega - omega.mean()))
        u, flags = _bounded(u, omega, c)
        self._status = (t, dist, gate)
        return ControlOutput(u, omega_d, np.zeros(3), np.array([d[0], d[1], z[2] - th0]),
                             self.estimates(), LimitFlags(flags), 1.0)


def _bounded(u, omega, c):
    """Apply the speed governor and the voltage clip; return ``(u, flags)``."""
    flags = 0
    lo, hi = GOVERNOR[0] * c.wheel_speed_limit, GOVERNOR[1] * c.wheel_speed_limit
    u = u.copy()
    for i in range(3):
        w = abs(omega[i])
        if w > lo and u[i] * omega[i] > 0.0:
            u[i] *= min(max((hi - w) / (hi - lo), 0.0), 1.0)
            flags |= LimitFlags.OMEGA_STAR_LIMITED.value
    lim = c.voltage_limit_v
    if np.any(np.abs(u) > lim):
        u = np.clip(u, -lim, lim)
        flags |= LimitFlags.VOLTAGE_SATURATED.value
    return u, flags
