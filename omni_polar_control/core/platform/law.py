"""The platform controller: Eq. 26's polar backstepping on the rigid-body input map.

Per period (derivation and measurements in docs/theory.md, "Platform controller"):

1. the wheel-speed observer (`platform_observer.WheelObserver`) advances with
   the model's acceleration under the voltage that acted over the last period
   and corrects with the counted angle: speeds without count flicker, and
   ``d``, the acceleration the model did not explain;
2. the physical estimates (mass, yaw inertia, viscous and Coulomb friction)
   learn from ``M_w d`` (`platform_adaptation.ParameterEstimator`);
3. the state is predicted over the command delay with the voltages already
   sent, and ``feedforward_lead`` of a period more into the hold; the
   reference is carried as far along its derivatives;
4. the polar backstepping law of Eq. 26 with an integral of the pose error
   (`platform_integral.PoseIntegral`)::

       v    = -K_p Z_e - K_i int Z_e + z_d',     omega* = T v / R
       eta  = T^-1 (omega - omega*)
       a    = omega*' - T [ (T^-1)' (omega - omega*) + R Z_e + k1 eta + k2 tanh(eta / w) ]
       g U  = M_w(m^, I^) a + h(omega) + (d_emf + b^) omega* + tau_c^ tanh(omega_d / w_c)

   i.e. Eq. 26 with ``1/alpha`` replaced by the matrix ``M_w / g`` and
   ``beta/alpha`` by each wheel's damping and friction (``omega_d = T z_d' / R``:
   the reference's own wheel speeds);
5. the uniform voltage and ``omega*`` limits (`limits`) and the path's speed
   scale (`platform_speed.PathSpeed`).

While frozen (`ControllerBase.freeze`: the drives are off) the integral and
the estimates hold, and the observer is told that 0 V acts. The flag
``ALPHA_PROJECTED`` says that some physical estimate sat at its box.

Steps 1-5 up to the limited voltage are `_compute_voltage`; the path speed,
the integral's advance, the infeasibility flag and the output's arrays are
`_complete`, after the controller node wrote the voltage
(`ControllerBase.step_voltage`). The period's work is on tuples of Python
floats, with ``M_w^-1`` in closed form and kept while the estimates do not
change (`platform_model.InputMap.rows`): the step runs on the graph's
sample-to-voltage path, and numpy's per-call cost on 3-vectors is several
times the arithmetic (``benchmarks/bench_law.py`` prints the step's cost).
"""

import collections
import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from omni_polar_control.core.control.base import ControllerBase
from omni_polar_control.core.control.limits import uniform_factor
from omni_polar_control.core.kinematics import PolarFrame
from omni_polar_control.core.platform.adaptation import ParameterEstimator
from omni_polar_control.core.platform.backstep import Backstep, backstep
from omni_polar_control.core.platform.config import ESTIMATE_NAMES, PlatformLawConfig
from omni_polar_control.core.platform.integral import PoseIntegral
from omni_polar_control.core.platform.model import InputMap, mat_vec, smooth_sign
from omni_polar_control.core.platform.observer import WheelObserver, advance_pose, predict
from omni_polar_control.core.platform.speed import PathSpeed, position_gap
from omni_polar_control.core.types import ControllerKind, LimitFlags, ReferenceKind, floats3

_ZERO3 = (0.0, 0.0, 0.0)


class HalfStep(NamedTuple):
    """What `PlatformController._compute_voltage` leaves for `_complete` (3-vectors as tuples)."""

    z_measured: list
    """The measured pose [m, rad, rad]."""
    z_predicted: tuple
    """The pose predicted for when the voltage acts [m, rad, rad]."""
    z_d: tuple
    """The reference carried as far [m, rad, rad]."""
    law: Backstep
    """The backstepping law's evaluation (its voltage before the limit)."""
    voltage: tuple
    """The limited voltage [V] (0 V if frozen or not finite is what was queued)."""
    flags: int
    """`LimitFlags` bits so far."""
    voltage_factor: float
    """The voltage limit's factor in (0, 1]."""
    voltage_peak: float
    """``max |U_i|`` before the limit [V]."""
    ok: bool
    """True when every number out is finite."""
    frozen: bool
    """True while the drives are off."""


def platform_config(config):
    """Return the `PlatformLawConfig` of a `ControllerConfig` (its defaults when unset)."""
    pc = getattr(config, "platform", None)
    return (PlatformLawConfig() if pc is None else pc).validate()


class PlatformController(ControllerBase):
    """The practical controller of the real platform (see the module docstring).

    Parameters
    ----------
    config : ControllerConfig
        Geometry, voltage and ``omega*`` limits, small-r guard, speed-scale lag;
        the law's own settings are ``config.platform`` (a `PlatformLawConfig`,
        None = defaults). A soft start (``config.soft_start_time_s > 0``) is
        stretched when the way to go is long (`soft_start_duration`).
    """

    def __init__(self, config):
        self.kind = ControllerKind.PLATFORM
        self._config = None
        super().__init__(config)

    @property
    def config(self):
        """The `ControllerConfig` in use (the speed-scale lag as this law runs it).

        Setting it (``controller_node`` does, on a parameter change) applies new
        settings and keeps the estimates, the integral and the observer.
        """
        return self._config

    @config.setter
    def config(self, config):
        pc = platform_config(config)
        first = self._config is None
        self.pcfg = pc
        # The scale is smoothed by PathSpeed (it needs the published value), not the base.
        self._config = replace(config, speed_scale_time_constant=0.0)
        self._map = InputMap(pc.model, config.geometry)
        # g and d_emf [N·m/V, N·m·s/rad]: properties that compute, read three times a period.
        self.drive = (pc.model.drive_gain, pc.model.emf_damping)
        margin_v = config.speed_voltage_margin * config.voltage_limit_value
        if first:
            self._est = ParameterEstimator(pc.nominal(), pc.bounds(), pc.adaptation_rate,
                                           pc.adaptation_excitation, pc.adaptation_dead_zone,
                                           pc.leakage, pc.adapt, pc.trust_band,
                                           pc.trust_leakage)
            self._obs = WheelObserver(pc.observer_bandwidth)
            self._int = PoseIntegral(pc.integral_dead_zone, pc.hold_dead_zone,
                                     pc.integral_limit, pc.integral_leak_s, config.geometry.L,
                                     config.r_min)
            self._speed = PathSpeed(margin_v, config.speed_scale_time_constant,
                                    pc.speed_scale_max_decrease, pc.path_error_scale,
                                    pc.speed_scale_max_increase)
            return
        self._est.configure(pc.nominal(), pc.bounds(), pc.adaptation_rate,
                            pc.adaptation_excitation, pc.adaptation_dead_zone, pc.leakage,
                            pc.adapt, pc.trust_band, pc.trust_leakage)
        self._obs.set_bandwidth(pc.observer_bandwidth)
        self._int.configure(pc.integral_dead_zone, pc.hold_dead_zone, pc.integral_limit,
                            pc.integral_leak_s, config.geometry.L, config.r_min)
        self._speed.configure(margin_v, config.speed_scale_time_constant,
                              pc.speed_scale_max_decrease, pc.path_error_scale,
                              pc.speed_scale_max_increase)
        if len(self._sent) != pc.delay_periods + 1:
            self._sent = collections.deque([_ZERO3] * (pc.delay_periods + 1))

    # --- state ---------------------------------------------------------------------
    def _reset_state(self):
        self._est.reset()
        self._reset_integrators()

    def _reset_integrators(self):
        self._int.reset()
        self._speed.reset()
        self._obs.reset()
        # The voltages sent [V] (tuples of 3 floats), oldest (the one acting now) first.
        self._sent = collections.deque([_ZERO3] * (self.pcfg.delay_periods + 1))

    def _on_freeze(self):
        self._obs.hold()

    def soft_start_duration(self, z0, reference):
        """Return ``config.soft_start_time_s``, longer if the blend would be too fast.

        The quintic blend's peak rate is ``15/8`` of its mean: the duration is
        at least ``15/8`` of the way to go over ``platform.soft_start_speed``
        (the polar path length ``hypot(dr, max(r) dphi)`` [m]) and over
        ``platform.soft_start_yaw_rate`` (``|d theta|`` [rad]). A start a
        quarter turn and 0.3 m away then takes ~4 s, where 2 s ask more
        torque than 24 V give; a resume a few cm from the path keeps the
        configured time, so it ends with the reference's own start ramp. At most
        ``platform.soft_start_max_s``: farther starts (the paper's, 10 m out)
        saturate and the voltage limit slows them.
        """
        base = self.config.soft_start_time_s
        if base <= 0.0:
            return base
        gap = np.asarray(reference.z_d, dtype=float) - np.asarray(z0, dtype=float)
        reach = max(abs(float(z0[0])), abs(float(reference.z_d[0])))
        way = math.hypot(float(gap[0]), reach * float(gap[1]))
        pc = self.pcfg
        stretch = max(1.875 * way / pc.soft_start_speed,
                      1.875 * abs(float(gap[2])) / pc.soft_start_yaw_rate)
        return max(base, min(stretch, pc.soft_start_max_s))

    def estimates(self):
        """Return the estimates of `ESTIMATE_NAMES`.

        ``mass_hat`` [kg], ``yaw_inertia_hat`` [kg·m²], ``viscous_hat``
        [N·m·s/rad] and ``coulomb_hat`` [N·m].
        """
        return dict(zip(ESTIMATE_NAMES, self._est.value))

    def estimate_bounds(self):
        """Return ``{name: (low, high)}``: the projection box of each estimate."""
        return dict(zip(ESTIMATE_NAMES, self.pcfg.bounds()))

    # --- the model -----------------------------------------------------------------
    def _accel(self, omega, volts):
        """Return the model's wheel accelerations [rad/s²] at ``omega`` under ``volts``."""
        m, i_c, b, tau_c = self._est.value
        gain, emf = self.drive
        damping = emf + b
        u0, u1, u2 = volts
        w0, w1, w2 = omega
        s0, s1, s2 = smooth_sign(omega, self.pcfg.friction_width)
        h0, h1, h2 = self._map.velocity_torque_per_mass(omega)
        # Written out: this runs three times a period (the observer and the two predictions).
        tau = (gain * u0 - damping * w0 - tau_c * s0 - m * h0,
               gain * u1 - damping * w1 - tau_c * s1 - m * h1,
               gain * u2 - damping * w2 - tau_c * s2 - m * h2)
        return self._map.solve(tau, m, i_c)

    def _learn(self, a_model, dt):
        """Update the estimates from the observer's unexplained acceleration.

        Not while a wheel turns slower than ``adaptation_min_speed``: a wheel
        held by stiction takes whatever friction torque holds it, which no
        smooth friction model explains (and its torque reaches the others
        through the body).
        """
        omega, d = self._obs.omega, self._obs.d
        if min(abs(omega[0]), abs(omega[1]), abs(omega[2])) < self.pcfg.adaptation_min_speed:
            return False
        m, i_c = self._est.value[0], self._est.value[1]
        accel = (a_model[0] + d[0], a_model[1] + d[1], a_model[2] + d[2])
        y_m, y_i = self._map.regressors(accel, omega)
        # Rows: per wheel the torque each parameter takes per unit (friction takes it away).
        regressor = tuple(zip(y_m, y_i, omega, smooth_sign(omega, self.pcfg.friction_width)))
        t0, t1, t2 = mat_vec(self._map.rows(m, i_c)[0], d)
        return self._est.update(regressor, (-t0, -t1, -t2), dt)

    def _predict(self, z, dt):
        """Return the pose and wheel speeds predicted for when the next voltage acts.

        Also returns how far ahead that is [s]: the delay plus the lead.
        """
        pending = list(self._sent)[1:]  # sent, not yet acting: they act over the delay
        steps = [(u, dt) for u in pending]
        lead = self.pcfg.feedforward_lead * dt
        if lead > 0.0:  # into the hold of the voltage being computed: the last one again
            steps.append((pending[-1] if pending else self._sent[0], lead))
        obs = self._obs
        w = obs.omega
        (q0, q1, q2), (m0, m1, m2) = obs.q, obs.q_meas
        dq = (q0 - m0, q1 - m1, q2 - m2)
        for u, h in steps:
            w, (i0, i1, i2) = predict(w, self._accel, [u], h)
            dq = (dq[0] + i0, dq[1] + i1, dq[2] + i2)
        return advance_pose(z, self._map.twist(dq)), w, len(pending) * dt + lead

    # --- one period ----------------------------------------------------------------
    def _compute_voltage(self, z, omega, ref, dt):
        """Do steps 1-5 of the module doc up to the limited voltage (`_complete`: the rest)."""
        cfg = self.config
        frozen = self.frozen
        if frozen:  # the drives are off: 0 V acted and acts
            self._sent = collections.deque([_ZERO3] * len(self._sent))
        z_m = z  # lists of floats (ControllerBase): fresh ones each step
        a_model = self._accel(self._obs.omega, self._sent[0])
        self._obs.update(omega, a_model, dt)
        flags = 0
        if not frozen and dt > 0.0 and self._learn(a_model, dt):
            flags |= LimitFlags.ALPHA_PROJECTED.value
        z_p, w_p, horizon = self._predict(z_m, dt)
        (p0, p1, p2), (v0, v1, v2) = floats3(ref.z_d), floats3(ref.z_d_dot)
        a0, a1, a2 = floats3(ref.z_d_ddot)
        zd2 = (a0, a1, a2)
        # The reference carried over the horizon, to second order.
        half_h2 = 0.5 * horizon * horizon
        zd = (p0 + horizon * v0 + half_h2 * a0, p1 + horizon * v1 + half_h2 * a1,
              p2 + horizon * v2 + half_h2 * a2)
        zd1 = (v0 + horizon * a0, v1 + horizon * a1, v2 + horizon * a2)
        # At rest when no rate is nonzero (x != 0.0 is True for nan, as numpy's any).
        self._int.start_period(not (zd1[0] != 0.0 or zd1[1] != 0.0 or zd1[2] != 0.0
                                    or a0 != 0.0 or a1 != 0.0 or a2 != 0.0), dt)
        law = backstep(self, z_p, w_p, zd, zd1, zd2)
        flags |= law.flags
        u = law.voltage
        s_u, peak = uniform_factor(u, cfg.voltage_limit_value)
        if s_u < 1.0:
            u = (u[0] * s_u, u[1] * s_u, u[2] * s_u)
            flags |= LimitFlags.VOLTAGE_SATURATED.value
        # One test for every number out (nan or inf anywhere makes the sum non-finite).
        ok = math.isfinite(sum(u) + sum(law.omega_star) + sum(law.eta) + sum(law.pose_error))
        self._sent.append(_ZERO3 if frozen or not ok else u)
        self._sent.popleft()
        self._half = HalfStep(z_m, z_p, zd, law, u, flags, s_u, peak, ok, frozen)
        return u, ok

    def _complete(self, z, ref, dt):
        """Do the period's work after the voltage: flags, path speed, integral, arrays."""
        half, self._half = self._half, None
        law, flags, s_u = half.law, half.flags, half.voltage_factor
        s_w = law.omega_star_factor
        path = ref.kind is ReferenceKind.PATH_FOLLOWING
        if not ref.feasible or (not path and self._feedforward_infeasible(half.z_measured, ref)):
            flags |= LimitFlags.REFERENCE_INFEASIBLE.value
        speed_scale = self._speed.update(path, half.voltage_peak, s_u, s_w,
                                         position_gap(half.z_predicted, half.z_d), dt)
        if half.ok and not half.frozen and s_u == 1.0 and s_w == 1.0:
            self._int.advance(law.pose_error, half.z_predicted[0], dt)
        pose_error = np.array(z) - np.asarray(ref.z_d, dtype=float)
        return (np.array(half.voltage), np.array(law.omega_star), np.array(law.eta), pose_error,
                flags, speed_scale, half.ok)

    def _feedforward_infeasible(self, z, ref):
        """Return True if the reference's feed-forward asks more than the drives give.

        That is ``max |T z_d'| / R`` above the ``omega*`` limit or the steady
        speed ``U_max g / (d_emf + b^)``.
        """
        geo = self.config.geometry
        frame = PolarFrame(max(z[0], self.config.r_min), z[2] - z[1], geo.L)
        ff = max(abs(x) for x in frame.t(floats3(ref.z_d_dot))) / geo.R
        gain, emf = self.drive
        damping = emf + self._est.value[2]
        steady = (self.config.voltage_limit_value * gain / damping
                  if damping > 0.0 else math.inf)
        return ff > min(self.config.omega_star_limit_value, steady)
