"""One rigid body on three motor-driven omni wheels, with axle friction and wheel slip.

State: the pose ``(x, y, theta)`` of ``base_link`` in ``odom``, the body twist
``nu = (u, v, r)`` in ``base_link``, the wheel angles q and speeds omega and,
with an armature inductance, the motor currents i.

Geometry (``kinematics.P``): ``P(theta) = P(0) diag(Rot(theta)^T, 1)``, so wheel
i's contact moves along its drive direction at ``p_i . nu``, ``p_i`` row i of
``P(0)``: the wheel sits at ``L (cos, sin)(2 pi i / 3)`` and drives along the
counter-clockwise tangent. Its rollers are free sideways, so the floor pushes
it only along that direction, with the traction ``F_i`` [N]: ``p_i^T F_i`` on
the body, ``-R F_i`` on the wheel. Newton-Euler about ``base_link``'s origin,
in ``base_link``, for mass m and yaw inertia ``I_c`` about the centre of mass
at ``rho = com_offset``::

    M nu' + c(nu) = P(0)^T F
    M = [[m, 0, -m rho_y], [0, m, m rho_x], [-m rho_y, m rho_x, I_c + m |rho|^2]]
    c = m r (-(v + r rho_x), u - r rho_y, rho_x u + rho_y v)       (nu . c = 0)
    J_i omega_i' = N k_t,i i_i - b_i omega_i - tau_f,i - R F_i
    L_a i_i'     = U_i - R_a i_i - N k_e,i omega_i             (L_a = 0: i_i algebraic)

with wheel i's constants the nominal ones times its factors
(`PlatformParams.wheel_factor`: ``wheel_spread`` on k_t, b and tau_c, and the
per-wheel ``*_factors``). ``tau_f,i = tau_c,i sign(omega_i)`` while the wheel
turns; at rest it is whatever holds the wheel, up to ``tau_c,i`` (stiction).
Gripping, the rim keeps up with the contact, ``R omega_i = p_i . nu``; with
all three gripping ``nu = R P(0)^-1 omega`` and eliminating F gives
``M_w omega' = tau - R P(0)^-T c``, ``M_w = diag(J_i) + R^2 P(0)^-T M P(0)^-1``.
The floor gives at most ``mu N_i`` (static loads, `PlatformParams.normal_loads`):
past that the wheel slips, ``F_i = mu N_i sigma_i`` with ``sigma_i`` the sign
of the slip speed ``R omega_i - p_i . nu``, and encoder and body part.

Modes. Each wheel grips or slips, and turns or sticks; each mode is solved
exactly (`rigid_body_modes`: ``mu = inf`` is the exact no-slip model). Modes
change at substep boundaries: a constraint whose force exceeds its bound is
released (the worst first); a slipping wheel whose slip speed, or a turning
wheel whose speed, changed sign grips or sticks again if the constraint force
fits its bound (a plastic impact onto the new mode), else goes on the other way.

Integration: RK4 on ``(omega, nu, i)`` over substeps of at most
``max_substep`` with U held; q with the same weights, the pose by the SE(2)
arc of the substep's body displacement (with no slip the pose is the dead
reckoning of the wheel angles). An inductance with ``L_a / R_a`` under a
tenth of the substep is taken as 0; a larger one shortens the substep to
``L_a / R_a``. The energy balance closes for ``k_t,i = k_e,i``; the optional
ledger counts any difference as ``conversion``. Backlash and DAC offset are
`omni_polar_control.plants.drivetrain`'s (around this plant).
"""

import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import sc_vectors
from omni_polar_control.core.odometry import arc_chord
from omni_polar_control.plants.base import Plant, PlantKind, PlantState, StepClock
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.plants.rigid_body_modes import LEDGER_TERMS, ContactModes, ledger_stage

MAX_SUBSTEP = 1e-3        # [s] longest integration substep
FAST_CURRENT_SHARE = 0.1  # L_a / R_a below this share of the substep: current taken as algebraic
_RK4 = ((0.5, 1.0), (0.5, 2.0), (1.0, 2.0), (0.0, 1.0))  # (next stage's offset, weight)


class RigidBodyPlant(Plant):
    """The coupled rigid-body plant (see the module docstring).

    Parameters
    ----------
    params : PlatformParams or None
        The platform; None = the defaults.
    initial_pose : tuple of 3 float
        ``(x, y, theta)`` [m, m, rad] at rest, time 0.
    seed : int
        Unused (the model has no random part); kept for the factory's signature.
    max_substep : float
        Longest substep [s], > 0.
    energy_ledger : bool
        Integrate the power terms (`energy_ledger`), for checks; costs time.
    """

    kind = PlantKind.RIGID_BODY

    def __init__(self, params=None, initial_pose=(0.0, 0.0, 0.0), seed=0, *,
                 max_substep=MAX_SUBSTEP, energy_ledger=False):
        p = self.params = params if params is not None else PlatformParams()
        if not isinstance(p, PlatformParams):
            raise ParameterError("params", params, "must be a PlatformParams")
        self._seed = seed
        h_max = require_range("max_substep", max_substep, 0.0, low_open=True)
        big_r, big_l = p.geometry.R, p.geometry.L
        s0, c0 = sc_vectors(0.0)
        self._p0 = tuple((s0[i], c0[i], big_l) for i in range(3))
        m = float(p.body_mass)
        rx, ry = (require_finite(f"com_offset[{i}]", v) for i, v in enumerate(p.com_offset))
        self._body = (m, rx, ry)
        self._mass = np.zeros((6, 6))
        self._mass[:3, :3] = np.diag([p.wheel_inertia * f for f in p.inertia_factors])
        self._mass[3:, 3:] = [[m, 0.0, -m * ry], [0.0, m, m * rx],
                              [-m * ry, m * rx, p.yaw_inertia + m * (rx * rx + ry * ry)]]
        mu = float(p.friction_coefficient)
        wf = p.wheel_factor
        self._modes = ContactModes(self._mass, self._p0, big_r,
                                   tuple(mu * n for n in p.normal_loads()),
                                   tuple(p.coulomb_friction * wf("coulomb", i) for i in range(3)))
        self._nkt = tuple(p.gear_ratio * p.torque_constant * wf("gain", i) for i in range(3))
        self._nke = tuple(p.gear_ratio * p.emf_constant * f for f in p.emf_factors)
        self._visc = tuple(p.viscous_friction * wf("viscous", i) for i in range(3))
        ra = self._ra = float(p.armature_resistance)
        self._damp = tuple(k * e / ra + b for k, e, b in zip(self._nkt, self._nke, self._visc))
        tau_e = p.armature_inductance / ra
        self._inductive = tau_e > 0.0 and tau_e >= FAST_CURRENT_SHARE * h_max
        self._h_max = min(h_max, tau_e) if self._inductive else h_max
        self._ledger = dict.fromkeys(LEDGER_TERMS, 0.0) if energy_ledger else None
        self.reset(initial_pose)

    # --- the Plant interface ------------------------------------------------------
    def reset(self, pose, t=0.0):
        """Put the body at rest at ``pose`` = ``(x, y, theta)`` [m, m, rad]; clock to ``t`` [s].

        The wheel angles restart at 0; every wheel grips, and sticks if ``tau_c > 0``.
        """
        self._x, self._y, self._th = (require_finite(f"pose[{i}]", v) for i, v in enumerate(pose))
        self._yv = [0.0] * 6            # (omega_1..3, u, v, r)
        self._cur = [0.0] * 3
        self._q = [0.0] * 3
        self._volts = (0.0, 0.0, 0.0)
        self._modes.reset()
        if self._ledger is not None:
            self._ledger = dict.fromkeys(LEDGER_TERMS, 0.0)
        self._clock = StepClock(require_finite("t", t))

    @property
    def t(self):
        """The plant's time [s]."""
        return self._clock.t

    def wheel_angles(self):
        """Return the wheel angles [rad], shape (3,)."""
        return np.array(self._q)

    def wheel_speeds(self):
        """Return the wheel speeds [rad/s], shape (3,)."""
        return np.array(self._yv[:3])

    def pose(self):
        """Return the true pose ``(x, y, theta)`` [m, m, rad] (theta unwrapped), shape (3,)."""
        return np.array((self._x, self._y, self._th))

    def body_velocity(self):
        """Return ``(x', y', theta')`` [m/s, m/s, rad/s] in ``odom``, shape (3,)."""
        u, v, r = self._yv[3:]
        c, s = math.cos(self._th), math.sin(self._th)
        return np.array((c * u - s * v, s * u + c * v, r))

    def state(self):
        """Return the `PlantState` as floats."""
        q, w = self._q, self._yv
        return PlantState(self.t, self._x, self._y, self._th, q[0], q[1], q[2],
                          w[0], w[1], w[2])

    # --- rigid-body specifics -----------------------------------------------------
    def currents(self):
        """Return the motor currents [A], shape (3,) (algebraic ones at the held voltages)."""
        if self._inductive:
            return np.array(self._cur)
        return (np.array(self._volts) - np.multiply(self._nke, self._yv[:3])) / self._ra

    def contact_mode(self):
        """Return ``(slipping, stuck)``: two tuples of 3 bool, per wheel."""
        return self._modes.slipping(), tuple(self._modes.stuck)

    def energy_ledger(self):
        """Return the integrated energy terms [J] since the reset (``energy_ledger=True``).

        ``input`` is ``sum U i``; the others are losses: ``copper`` (``R_a i^2``),
        ``viscous``, ``coulomb`` (axle), ``slip`` (traction times slip speed),
        ``conversion`` (``N (k_e,i - k_t,i) i omega``) and ``impact`` (mode changes).
        """
        if self._ledger is None:
            raise ParameterError("energy_ledger", False, "must be True at construction")
        return dict(self._ledger)

    def step(self, volts, dt):
        """Advance ``dt`` [s] with ``volts`` (3 finite numbers [V]) held constant.

        Raises
        ------
        ParameterError
            For ``dt < 0`` or non-finite, or ``volts`` not 3 finite numbers.
        """
        if not dt > 0.0:
            if dt == 0.0:
                return
            raise ParameterError("dt", dt, "must be >= 0 and finite")
        if not math.isfinite(dt):
            raise ParameterError("dt", dt, "must be >= 0 and finite")
        try:
            u = tuple(float(v) for v in volts)
        except (TypeError, ValueError):
            raise ParameterError("volts", volts, "must be 3 numbers") from None
        if len(u) != 3 or not all(math.isfinite(v) for v in u):
            raise ParameterError("volts", volts, "must be 3 finite numbers")
        self._clock.start_step(dt)
        self._volts = u
        n = max(1, math.ceil(dt / self._h_max - 1e-9))
        h = dt / n
        for _ in range(n):
            while not self._substep(h, u):
                pass  # a constraint was released: the same substep in the new mode
            if self._modes.watch:
                self._events(u)
        self._clock.end_step()

    # --- modes --------------------------------------------------------------------
    def _force(self, y, volts):
        """Return the known generalised force f of the current mode at ``y``, shape (6,)."""
        w = np.asarray(y[:3])
        if self._inductive:
            cur = np.asarray(self._cur)
        else:
            cur = (np.asarray(volts) - np.multiply(self._nke, w)) / self._ra
        m, rx, ry = self._body
        u, v, r = y[3:]
        body = m * r * np.array([v + r * rx, r * ry - u, -(rx * u + ry * v)])
        return np.concatenate([np.multiply(self._nkt, cur) - np.multiply(self._visc, w),
                               body]) + self._modes.g

    def _events(self, volts):
        """Grip or stick again where a slip speed or a wheel speed changed sign."""
        modes = self._modes
        for i in range(3):
            if not modes.grip[i]:
                slip = modes.slip_speed(i, self._yv)
                if modes.slip_sign[i] * slip <= 0.0:
                    self._constrain(i, slip, volts)
            turning = not modes.stuck[i] and modes.limits[3 + i] > 0.0
            if turning and modes.turn_sign[i] * self._yv[i] <= 0.0:
                self._constrain(3 + i, self._yv[i], volts)

    def _constrain(self, k, speed, volts):
        """Try constraint ``k`` (a plastic impact); keep it if its force fits the bound."""
        modes = self._modes
        modes.set(k, True)
        y = np.array(self._yv)
        y_new = modes.project(y)
        force = modes.multiplier(k, self._force(y_new, volts))
        if abs(force) <= modes.limits[k]:
            d = y - y_new
            if self._ledger is not None:
                self._ledger["impact"] += 0.5 * float(d @ self._mass @ d)
            self._yv = y_new.tolist()
        else:  # it does not hold: on the other way, unconstrained
            modes.set(k, False, math.copysign(1.0, speed if speed != 0.0 else force))

    # --- the substep --------------------------------------------------------------
    def _substep(self, h, volts):
        """One RK4 substep in the current mode; False if a constraint had to be released."""
        modes = self._modes
        kf, checks = modes.k, modes.checks
        (k00, k01, k02, k03, k04, k05, k10, k11, k12, k13, k14, k15,
         k20, k21, k22, k23, k24, k25, k30, k31, k32, k33, k34, k35,
         k40, k41, k42, k43, k44, k45, k50, k51, k52, k53, k54, k55) = kf
        g0, g1, g2, g3, g4, g5 = modes.g
        u0, u1, u2 = volts
        n0, n1, n2 = self._nkt
        m, rx, ry = self._body
        ind, ledger = self._inductive, self._ledger
        w0, w1, w2, w3, w4, w5 = y = self._yv
        if ind:
            c0, c1, c2 = self._cur
            b0, b1, b2 = self._visc
            (ke0, ke1, ke2), ra = self._nke, self._ra
            inv_la = 1.0 / self.params.armature_inductance
            e0, e1, e2 = c0, c1, c2
        else:
            # tau_i = gain_i U_i - damp_i omega_i: the voltage part is constant over the substep.
            d0, d1, d2 = self._damp
            inv_ra = 1.0 / self._ra
            v0, v1, v2 = n0 * u0 * inv_ra, n1 * u1 * inv_ra, n2 * u2 * inv_ra
        a0, a1, a2, a3, a4, a5 = y
        s0 = s1 = s2 = s3 = s4 = s5 = 0.0      # weighted derivatives
        p0 = p1 = p2 = p3 = p4 = p5 = 0.0      # weighted stage velocities (for q and pose)
        r0 = r1 = r2 = 0.0                     # weighted current derivatives
        for off, wt in _RK4:
            if ind:
                t0, t1, t2 = n0 * e0 - b0 * a0, n1 * e1 - b1 * a1, n2 * e2 - b2 * a2
                de0 = (u0 - ke0 * a0 - ra * e0) * inv_la
                de1 = (u1 - ke1 * a1 - ra * e1) * inv_la
                de2 = (u2 - ke2 * a2 - ra * e2) * inv_la
            else:
                t0, t1, t2 = v0 - d0 * a0, v1 - d1 * a1, v2 - d2 * a2
            cc = m * a5
            f0, f1, f2 = t0 + g0, t1 + g1, t2 + g2
            f3 = cc * (a4 + a5 * rx) + g3
            f4 = cc * (a5 * ry - a3) + g4
            f5 = g5 - cc * (rx * a3 + ry * a4)
            if checks:
                # The stage-1 force is the force now: check the active constraints' bounds.
                for q0, q1, q2, q3, q4, q5, limit, _ in checks:
                    lam = q0 * f0 + q1 * f1 + q2 * f2 + q3 * f3 + q4 * f4 + q5 * f5
                    if (lam > limit or -lam > limit) and modes.release_worst(
                            (f0, f1, f2, f3, f4, f5)):
                        return False
                checks = ()
            z0 = k00 * f0 + k01 * f1 + k02 * f2 + k03 * f3 + k04 * f4 + k05 * f5
            z1 = k10 * f0 + k11 * f1 + k12 * f2 + k13 * f3 + k14 * f4 + k15 * f5
            z2 = k20 * f0 + k21 * f1 + k22 * f2 + k23 * f3 + k24 * f4 + k25 * f5
            z3 = k30 * f0 + k31 * f1 + k32 * f2 + k33 * f3 + k34 * f4 + k35 * f5
            z4 = k40 * f0 + k41 * f1 + k42 * f2 + k43 * f3 + k44 * f4 + k45 * f5
            z5 = k50 * f0 + k51 * f1 + k52 * f2 + k53 * f3 + k54 * f4 + k55 * f5
            s0, s1, s2 = s0 + wt * z0, s1 + wt * z1, s2 + wt * z2
            s3, s4, s5 = s3 + wt * z3, s4 + wt * z4, s5 + wt * z5
            p0, p1, p2 = p0 + wt * a0, p1 + wt * a1, p2 + wt * a2
            p3, p4, p5 = p3 + wt * a3, p4 + wt * a4, p5 + wt * a5
            if ledger is not None:
                ledger_stage(ledger, modes, (self._ra, self._visc, self._nke, self._nkt),
                             wt * h / 6.0, volts, (a0, a1, a2, a3, a4, a5),
                             (e0, e1, e2) if ind else None)
            sh = off * h
            a0, a1, a2, a3, a4, a5 = (w0 + sh * z0, w1 + sh * z1, w2 + sh * z2,
                                      w3 + sh * z3, w4 + sh * z4, w5 + sh * z5)
            if ind:
                r0, r1, r2 = r0 + wt * de0, r1 + wt * de1, r2 + wt * de2
                e0, e1, e2 = c0 + sh * de0, c1 + sh * de1, c2 + sh * de2
        h6 = h / 6.0
        self._yv = [w0 + h6 * s0, w1 + h6 * s1, w2 + h6 * s2,
                    w3 + h6 * s3, w4 + h6 * s4, w5 + h6 * s5]
        if ind:
            self._cur = [c0 + h6 * r0, c1 + h6 * r1, c2 + h6 * r2]
        q = self._q
        self._q = [q[0] + h6 * p0, q[1] + h6 * p1, q[2] + h6 * p2]
        # Pose: the SE(2) arc of the body displacement (h6 p3, h6 p4, h6 p5).
        dth = h6 * p5
        lx, ly = arc_chord(h6 * p3, h6 * p4, dth)
        c, s = math.cos(self._th), math.sin(self._th)
        self._x += c * lx - s * ly
        self._y += s * lx + c * ly
        self._th += dth
        return True
