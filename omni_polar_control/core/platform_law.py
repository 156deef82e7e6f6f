"""The platform controller: Eq. 26's polar backstepping on the rigid-body input map.

Per period (derivation and measurements in docs/theory.md, "Platform controller"):

1. the wheel-speed observer (`platform_observer.WheelObserver`) advances
   with the model's acceleration under the voltage that acted over the last
   period and corrects with the counted angle: speeds without count flicker,
   and ``d``, the acceleration the model did not explain;
2. the physical estimates (mass, yaw inertia, viscous and Coulomb friction)
   learn from ``M_w d`` (`platform_adaptation.ParameterEstimator`);
3. the state is predicted over the command delay with the voltages already
   sent (and ``feedforward_lead`` more, into the hold), the reference carried
   as far along its derivatives;
4. the polar backstepping law of Eq. 26 with an integral of the pose error::

       v    = -K_p Z_e - K_i int Z_e + z_d',     omega* = T v / R
       eta  = T^-1 (omega - omega*)
       a    = omega*' - T [ (T^-1)' (omega - omega*) + R Z_e + k1 eta + k2 tanh(eta / w) ]
       g U  = M_w(m^, I^) a + h(omega) + (d_emf + b^) omega* + tau_c^ tanh(omega* / w_f)

   i.e. Eq. 26 with ``1/alpha`` replaced by the matrix ``M_w / g`` and
   ``beta/alpha`` by the damping and friction of each wheel;
5. the uniform voltage and ``omega*`` limits (`limits`), and the path slows
   down at ``speed_voltage_margin`` of the voltage limit.

While frozen (`ControllerBase.freeze`: the drives are off) the integral and
the estimates hold, and the observer is told that 0 V acts.
"""

import collections
import math
from dataclasses import replace

import numpy as np

from omni_polar_control.core.kinematics import t_dot, t_inverse, t_inverse_dot, t_matrix
from omni_polar_control.core.limits import ControllerBase, uniform_factor
from omni_polar_control.core.platform_adaptation import ParameterEstimator
from omni_polar_control.core.platform_config import ESTIMATE_NAMES, PlatformLawConfig
from omni_polar_control.core.platform_model import InputMap, smooth_sign
from omni_polar_control.core.platform_observer import WheelObserver, predict
from omni_polar_control.core.platform_speed import (
    deceleration_voltage,
    feasible_ratio,
    feedforward_parts,
)
from omni_polar_control.core.types import ControllerKind, LimitFlags, ReferenceKind

#: [s] over which the hold tolerance grows once the reference stands still.
HOLD_RAMP_S = 0.5


SDOT = False
SDOWN = 1e9
MODE = 'total'
COMP_W = 0.2


def platform_config(config):
    """Return the `PlatformLawConfig` of a `ControllerConfig` (its defaults when unset)."""
    pc = getattr(config, "platform", None)
    return (PlatformLawConfig() if pc is None else pc).validate()


class PlatformController(ControllerBase):
    """The practical controller of the real platform (see the module docstring).

    Parameters
    ----------
    config : ControllerConfig
        Geometry, voltage and ``omega*`` limits, small-r guard; the law's own
        settings are ``config.platform`` (a `PlatformLawConfig`, None = defaults).
        A soft start (``config.soft_start_time_s > 0``) lasts at least
        ``config.platform.soft_start_min_s``.
    """

    def __init__(self, config):
        self.kind = ControllerKind.PLATFORM
        pc = platform_config(config)
        self.pcfg = pc
        self._map = InputMap(pc.model, config.geometry)
        self._est = ParameterEstimator(pc.nominal(), pc.bounds(), pc.adaptation_rate,
                                       pc.adaptation_excitation, pc.adaptation_dead_zone,
                                       pc.leakage, pc.adapt)
        self._obs = WheelObserver(pc.observer_bandwidth)
        # The speed scale is smoothed here (it needs the published value), not by the base.
        self._scale_tau = config.speed_scale_time_constant
        soft = config.soft_start_time_s
        if soft > 0.0:
            soft = max(soft, pc.soft_start_min_s)
        super().__init__(replace(config, soft_start_time_s=soft,
                                 speed_scale_time_constant=0.0))

    # --- state ---------------------------------------------------------------------
    def _reset_state(self):
        self._est.reset()
        self._reset_integrators()

    def _reset_integrators(self):
        self._integral = np.zeros(3)
        self._scale = 1.0
        self._scale_rate = 0.0
        self._rest_time = 0.0
        self._obs.reset()
        self._sent = collections.deque([np.zeros(3)] * (self.pcfg.delay_periods + 1))

    def _on_freeze(self):
        self._obs.hold()

    def estimates(self):
        """Return the physical estimates.

        ``mass_hat`` [kg], ``yaw_inertia_hat`` [kg·m²], ``viscous_hat`` [N·m·s/rad],
        ``coulomb_hat`` [N·m].
        """
        return dict(zip(ESTIMATE_NAMES, self._est.value.tolist()))

    def estimate_bounds(self):
        """Return ``{name: (low, high)}``: the projection box of each estimate."""
        return dict(zip(ESTIMATE_NAMES, self.pcfg.bounds()))

    # --- the model -----------------------------------------------------------------
    def _accel(self, omega, volts):
        """Return the model's wheel accelerations [rad/s²] at ``omega`` under ``volts``."""
        m, i_c, b, tau_c = self._est.value.tolist()
        model = self.pcfg.model
        tau = (model.drive_gain * volts - (model.emf_damping + b) * omega
               - tau_c * smooth_sign(omega, self.pcfg.friction_width)
               - m * self._map.velocity_torque_per_mass(omega))
        return np.linalg.solve(self._map.matrix(m, i_c), tau)

    def _learn(self, a_model, dt):
        """Update the estimates from the observer's unexplained acceleration.

        Not while a wheel turns slower than ``adaptation_min_speed``: a wheel
        held by stiction takes whatever friction torque holds it, which no
        smooth friction model explains (and its torque reaches the others
        through the body).
        """
        omega, d = self._obs.omega, self._obs.d
        if float(np.min(np.abs(omega))) < self.pcfg.adaptation_min_speed:
            self._est.at_bound[:] = False
            return False
        m, i_c, _, _ = self._est.value.tolist()
        accel = a_model + d
        y_m, y_i = self._map.regressors(accel, omega)
        sig = smooth_sign(omega, self.pcfg.friction_width)
        # Y p has the sign of the torque the parameters take: friction takes torque away.
        regressor = np.column_stack((y_m, y_i, omega, sig))
        error = -(self._map.matrix(m, i_c) @ d)
        return self._est.update(regressor, error, dt)

    # --- one period ----------------------------------------------------------------
    def _compute(self, z, omega, ref, dt):
        cfg, pc = self.config, self.pcfg
        frozen = self.frozen
        acted = np.zeros(3) if frozen else self._sent[0]
        a_model = self._accel(self._obs.omega, acted)
        self._obs.update(omega, a_model, dt)
        flags = 0
        if not frozen and dt > 0.0 and self._learn(a_model, dt):
            flags |= LimitFlags.ALPHA_PROJECTED.value
        # Predict over the delay (voltages already sent) and the lead (the last one again).
        pending = [] if frozen else list(self._sent)[1:]
        steps = [(u, dt) for u in pending]
        lead = pc.feedforward_lead * dt
        if lead > 0.0:
            steps.append((pending[-1] if pending else acted, lead))
        w_now = self._obs.omega
        w_p, dq = w_now, self._obs.q - self._obs.q_meas
        for u, h in steps:
            w_p, inc = predict(w_p, self._accel, [u], h)
            dq = dq + inc
        horizon = len(pending) * dt + lead
        z_p = self._advance_pose(z, dq)
        zd, zd1, zd2 = (np.asarray(a, dtype=float) for a in
                        (ref.z_d, ref.z_d_dot, ref.z_d_ddot))
        path = ref.kind is ReferenceKind.PATH_FOLLOWING
        # The path's own rate of change: a sample's z_d'' leaves the scale's rate out.
        sdot = self._scale_rate / self._scale if SDOT and path and self._scale > 0.01 else 0.0
        zd2_path = zd2
        zd2 = zd2 + sdot * zd1
        zd = zd + horizon * zd1 + 0.5 * horizon * horizon * zd2
        zd1 = zd1 + horizon * zd2
        # Holding a pose: the tolerance within which it stands silent, ramped in over
        # HOLD_RAMP_S so the error at the end of a move is not dropped in one period.
        at_rest = not (np.any(zd1) or np.any(zd2))
        self._rest_time = self._rest_time + dt if at_rest else 0.0
        hold = pc.hold_dead_zone * min(1.0, self._rest_time / HOLD_RAMP_S)
        u, w_star, eta, e, law_flags, s_w = self._law(z_p, w_p, zd, zd1, zd2, hold)
        flags |= law_flags
        u_lim = cfg.voltage_limit_value
        s_u, peak = uniform_factor(u.tolist(), u_lim)
        if s_u < 1.0:
            u = u * s_u
            flags |= LimitFlags.VOLTAGE_SATURATED.value
        if not ref.feasible or (ref.kind is not ReferenceKind.PATH_FOLLOWING
                                and self._feedforward_infeasible(z, ref)):
            flags |= LimitFlags.REFERENCE_INFEASIBLE.value
        s_path = None
        if path:
            if MODE == "total":
                u_free = u / s_u if s_u < 1.0 else u
                if sdot != 0.0:
                    u_free = u_free - deceleration_voltage(self._map, self._est.value.tolist(),
                                                           zd, sdot * zd1, cfg.r_min)
                pk = float(np.max(np.abs(u_free)))
                s_path = min(1.0, self._scale * pc.speed_voltage_margin * u_lim / pk) \
                    if pk > 0.0 else 1.0
            else:
                s_path = self._path_scale(zd, zd1, zd2_path, 0.0 if MODE == "ff" else sdot,
                                          (u / s_u if s_u < 1.0 else u) if MODE == "rest"
                                          else None)
            # Far from the reference point the path waits: 1 / (1 + (|p - p_d| / e0)^2).
            gap = self._position_gap(z_p, zd) / pc.path_error_scale
            s_path = min(s_path, 1.0 / (1.0 + gap * gap))
        speed_scale = self._speed(s_path, s_u, s_w, dt)
        ok = math.isfinite(float(np.sum(u) + np.sum(w_star) + np.sum(eta) + np.sum(e)))
        if ok and not frozen and s_u == 1.0 and s_w == 1.0:
            self._integrate(e, z_p[0], dt, at_rest, hold)
        self._sent.append(np.zeros(3) if frozen or not ok else u.copy())
        self._sent.popleft()
        pose_error = np.asarray(z, dtype=float) - np.asarray(ref.z_d, dtype=float)
        return u, w_star, eta, pose_error, flags, speed_scale, ok

    @staticmethod
    def _position_gap(z, zd):
        """Return ``|p - p_d|`` [m] of two polar poses."""
        r, phi, r_d, phi_d = float(z[0]), float(z[1]), float(zd[0]), float(zd[1])
        return math.sqrt(max(0.0, r * r + r_d * r_d - 2.0 * r * r_d * math.cos(phi - phi_d)))

    def _path_scale(self, zd, zd1, zd2, sdot, u):
        """Return the scale at which the path's voltage fits the margin.

        The sample moves at the last published scale; `platform_speed.feasible_ratio`
        says by what factor that may change, with the feed-forward of the path at
        that scale (``zd2`` without the scale's rate) plus what the law adds to it
        (``u`` less the feed-forward, taken as independent of the scale). The
        deceleration of a path that is slowing down (``sdot = s'/s``) is left out of
        both: counting it would slow the path further, a loop that runs away.
        """
        pc, cfg = self.pcfg, self.config
        a, b, c = feedforward_parts(self._map, self._est.value.tolist(), zd, zd1, zd2,
                                    pc.friction_width, cfg.r_min)
        slowing = deceleration_voltage(self._map, self._est.value.tolist(), zd, sdot * zd1,
                                       cfg.r_min)
        rest = 0.0 if u is None else u - (a + b + c) - slowing
        ratio = feasible_ratio((a, b, c + rest),
                               pc.speed_voltage_margin * cfg.voltage_limit_value)
        return min(1.0, self._scale * ratio) if math.isfinite(ratio) else 1.0

    def _speed(self, s_path, s_u, s_w, dt):
        """Return the published speed scale (smoothed by ``speed_scale_time_constant``).

        Path following (``s_path`` not None): the feed-forward's scale (and the
        ``omega*`` limit's share of the present one). Otherwise, as for the
        other laws, the fraction of the command that the limits left.
        """
        if s_path is not None:
            target = min(s_path, self._scale * s_w if s_w < 1.0 else 1.0)
        else:
            target = min(1.0, s_u, s_w)
        tau = self._scale_tau
        k = min(1.0, dt / tau) if tau > 0.0 else 1.0
        step = max(k * (target - self._scale), -SDOWN * dt)
        self._scale += step
        self._scale_rate = step / dt if dt > 0.0 else 0.0
        return self._scale

    def _feedforward_infeasible(self, z, ref):
        """Return True if the reference's feedforward is beyond the drives.

        That is: ``max |T z_d'| / R`` exceeds the ``omega*`` limit or the steady
        speed ``U_max g / (d_emf + b^)`` the drives reach.
        """
        geo, model = self.config.geometry, self.pcfg.model
        r = max(float(z[0]), self.config.r_min)
        t_m = t_matrix(r, float(z[2] - z[1]), geo.L)
        ff = float(np.max(np.abs(t_m @ np.asarray(ref.z_d_dot, dtype=float)))) / geo.R
        damping = model.emf_damping + float(self._est.value[2])
        steady = (self.config.voltage_limit_value * model.drive_gain / damping
                  if damping > 0.0 else math.inf)
        return ff > min(self.config.omega_star_limit_value, steady)

    def _advance_pose(self, z, dq):
        """Return the polar pose after the wheel-angle increments ``dq`` [rad]."""
        r, phi, th = (float(v) for v in z)
        bx, by, dth = self._map.twist(dq).tolist()   # body displacement (R P0^-1 dq)
        mid = th + 0.5 * dth
        c, s = math.cos(mid), math.sin(mid)
        x = r * math.cos(phi) + c * bx - s * by
        y = r * math.sin(phi) + s * bx + c * by
        r_new = math.hypot(x, y)
        phi_new = phi
        if r_new > 1e-9:
            a = math.atan2(y, x)
            phi_new = a + 2.0 * math.pi * round((phi - a) / (2.0 * math.pi))
        return np.array((r_new, phi_new, th + dth))

    def _rim(self, r):
        """Return the factors that turn ``[r, phi, theta]`` errors into rim lengths [m]."""
        return np.array((1.0, max(r, self.config.r_min, 1e-3), self.config.geometry.L))

    def _integrate(self, e, r, dt, at_rest, hold):
        """Integrate the pose error outside its dead zone, within its bound.

        Holding a pose (``at_rest``: the reference's rates are 0) the dead zone
        grows to the hold tolerance ``hold`` [m] and a component inside it
        decays with ``integral_leak_s``: a wheel held by stiction a few counts
        off would otherwise wind the integral up to the breakaway voltage and
        jump (or hold that voltage), and what the integral built up against
        friction on the way in is not needed to stand still.
        """
        pc = self.pcfg
        rim = self._rim(r)
        dz = max(pc.integral_dead_zone, hold) / rim
        outside = np.abs(e) - dz
        e_dz = np.sign(e) * np.maximum(outside, 0.0)
        lim = pc.integral_limit / rim
        integral = self._integral + dt * e_dz
        if at_rest and pc.integral_leak_s > 0.0:
            decay = math.exp(-dt / pc.integral_leak_s)
            integral = np.where(outside <= 0.0, integral * decay, integral)
        self._integral = np.clip(integral, -lim, lim)

    def _law(self, z, w, zd, zd1, zd2, hold):
        """Evaluate the backstepping law at the predicted state; return ``U`` and its parts.

        ``hold`` [m] > 0 (holding a pose): the pose error that the law feeds
        back is soft-thresholded by it (as a rim length), so a robot standing
        within it commands no voltage against the stiction that holds it.
        """
        cfg, pc = self.config, self.pcfg
        geo = cfg.geometry
        big_r, big_l = geo.R, geo.L
        r, phi, th = z.tolist()
        flags = 0
        rg = r
        if r < cfg.r_min:
            rg = cfg.r_min
            flags |= LimitFlags.SMALL_R_GUARD.value
        delta = th - phi
        t_m = t_matrix(rg, delta, big_l)
        t_i = t_inverse(rg, delta, big_l)
        kp, ki = np.asarray(pc.kp), np.asarray(pc.ki)
        e_raw = z - zd
        e = e_raw
        if hold > 0.0:
            dz = hold / self._rim(r)
            e = np.sign(e_raw) * np.maximum(np.abs(e_raw) - dz, 0.0)
        v = -kp * e - ki * self._integral + zd1
        w_star = t_m @ v / big_r
        s_w, _ = uniform_factor(w_star.tolist(), cfg.omega_star_limit_value)
        if s_w < 1.0:
            flags |= LimitFlags.OMEGA_STAR_LIMITED.value
        z_dot = t_i @ (big_r * w)
        e_dot = z_dot - zd1
        r_dot = z_dot[0] if r >= cfg.r_min else 0.0
        delta_dot = z_dot[2] - z_dot[1]
        v_dot = s_w * (-kp * e_dot - ki * e + zd2)
        v = s_w * v
        w_star = s_w * w_star
        w_star_dot = (t_dot(rg, delta, r_dot, delta_dot, big_l) @ v + t_m @ v_dot) / big_r
        w_tilde = w - w_star
        eta = t_i @ w_tilde
        inner = (t_inverse_dot(rg, delta, r_dot, delta_dot, big_l) @ w_tilde + big_r * e
                 + pc.k1 * eta + pc.k2 * np.tanh(eta / pc.robust_width))
        accel = w_star_dot - t_m @ inner
        m, i_c, b, tau_c = self._est.value.tolist()
        model = self.pcfg.model
        # Coulomb friction is compensated on the reference's own wheel speeds: feedback
        # (a pose error of a count, an integral) then never flips it, and at rest it is 0.
        w_ref = s_w * (t_m @ zd1) / big_r
        tau = (self._map.torque(accel, w, m, i_c) + (model.emf_damping + b) * w_star
               + tau_c * smooth_sign(w_ref, COMP_W))
        return tau / model.drive_gain, w_star, eta, e_raw, flags, s_w
