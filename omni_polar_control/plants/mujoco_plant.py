"""A MuJoCo multibody plant: chassis, three motor-driven wheels, passive rollers, a floor.

The model is `mujoco_model.build_mjcf` of the `PlatformParams`. Each wheel's
drive (wheel side, ``s_i`` = ``wheel_spread[i]`` on the torque constant and
the friction, and the per-wheel factors ``k_t,i = k_t gain_factors[i]``,
``k_e,i``, ``b_i``, ``tau_c,i`` likewise)::

    L_a i' = U - N k_e,i omega - R_a i
    tau    = N s_i k_t,i i - s_i b_i omega - s_i tau_c,i sign(omega)

With ``L_a = 0`` the current follows the voltage, so ``tau = g_i U - d_i omega
- ...`` with ``g_i = N s_i k_t,i / R_a`` and ``d_i = s_i (N^2 k_t,i k_e,i / R_a + b_i)``:
the motor then sets ``g_i U`` once per `MujocoPlant.step` and the back-EMF is
joint damping, which MuJoCo's ``implicitfast`` integrator treats implicitly.
With ``L_a > 0`` the current is a state, advanced each model step by the exact
solution of its first-order equation over the step (stable for any ``L_a``).
The Coulomb part is the hinge's ``frictionloss``: below ``tau_c`` a wheel
sticks. A lifted wheel (``lifted=True``) then follows Eq. 11 with
``(s_i alpha, s_i beta)`` of `PlatformParams.free_wheel_alpha_beta` and
``f = s_i tau_c / J``.

Wheel angles are the hinge angles since the last `MujocoPlant.reset` (the
hinges point inward, so the sign is that of ``kinematics.py``); the pose is
``base_link``'s (the centre of the wheels, not the centre of mass) with a
continuous heading. ``mujoco`` is imported only when a plant is made.
"""

import math

import numpy as np

from omni_polar_control.core.errors import ParameterError, require_finite, require_range
from omni_polar_control.core.kinematics import unwrap_near
from omni_polar_control.plants.base import Plant
from omni_polar_control.plants.mujoco_model import TIMESTEP, build_mjcf

SETTLE_TIME = 0.3    # [s] the robot drops onto its rollers once, when the plant is made
MAX_CHUNK = 0.05     # [s] heading unwrapped at least this often (yaw rate < pi / MAX_CHUNK)


def _yaw_of(q):
    """Heading (rotation about world z of the body x axis) of quaternion ``q = (w, x, y, z)``."""
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _quat_mul(a, b):
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _yaw_quat(a):
    return np.array([math.cos(0.5 * a), 0.0, 0.0, math.sin(0.5 * a)])


def drive_constants(params):
    """Return per-wheel ``(gain [N·m/V], damping [N·m·s/rad], friction [N·m])``, each (3,).

    ``gain`` and ``damping`` are those of ``tau = gain U - damping omega`` with
    the current at its steady value (``L_a = 0``).
    """
    n, r_a = params.gear_ratio, params.armature_resistance
    s = np.asarray(params.wheel_spread, dtype=float)
    kt = params.torque_constant * np.asarray(params.gain_factors, dtype=float)
    ke = params.emf_constant * np.asarray(params.emf_factors, dtype=float)
    gain = n * s * kt / r_a
    damping = s * (n * n * kt * ke / r_a
                   + params.viscous_friction * np.asarray(params.viscous_factors, dtype=float))
    return gain, damping, s * params.coulomb_friction * np.asarray(params.coulomb_factors)


class MujocoPlant(Plant):
    """The platform in MuJoCo: voltages in, wheel angles and body pose out.

    Parameters
    ----------
    params : PlatformParams
        Body, wheels, drives and floor contact.
    initial_pose : sequence of 3 float
        ``(x, y, theta)`` at start [m, m, rad].
    seed : int
        Draws each wheel's starting rotation within one roller pitch (which
        roller is down, hence the phase of the bumps). Nothing else is random.
    lifted : bool
        Keyword only. Fix the chassis in the air so the wheels spin free (the
        bench test of a drive); the pose then stays ``initial_pose``.
    timestep : float
        Keyword only. Longest model step [s], > 0; `step` takes whole sub-steps.
    """

    def __init__(self, params, initial_pose=(0.0, 0.0, 0.0), seed=0, *, lifted=False,
                 timestep=TIMESTEP):
        import mujoco  # only here: the rest of the package runs without it

        self._mj = mujoco
        self.params = params
        self.lifted = bool(lifted)
        self.timestep = require_range("timestep", timestep, 0.0, 0.01, low_open=True)
        gain, damping, friction = drive_constants(params)
        self._inductive = params.armature_inductance > 0.0
        self._gain = gain
        # With a current state the back-EMF is computed here, not by the joint's damping.
        s = np.asarray(params.wheel_spread, dtype=float)
        visc = params.viscous_friction * np.asarray(params.viscous_factors, dtype=float)
        joint_damping = s * visc if self._inductive else damping
        self._nke = params.gear_ratio * params.emf_constant * np.asarray(params.emf_factors)
        self.model = mujoco.MjModel.from_xml_string(
            build_mjcf(params, joint_damping, friction, lifted=self.lifted,
                       timestep=self.timestep))
        self.data = mujoco.MjData(self.model)
        ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"wheel{i}")
               for i in range(3)]
        self._wq = np.array([self.model.jnt_qposadr[j] for j in ids])
        self._wv = np.array([self.model.jnt_dofadr[j] for j in ids])
        self._current = np.zeros(3)
        self._volts = np.zeros(3)
        # Drop the robot onto its rollers once; every reset starts from this rest state.
        rng = np.random.default_rng(seed)
        pitch = 2.0 * math.pi / int(params.rollers_per_wheel)
        self.data.qpos[self._wq] = rng.uniform(0.0, pitch, 3)
        if not self.lifted:
            self.data.qpos[2] = params.geometry.R + 2e-4  # rollers 0.2 mm above the floor
        self._badqacc = 0
        self._settle()
        self._rest_qpos = self.data.qpos.copy()
        self.reset(initial_pose)

    def _settle(self):
        mj = self._mj
        self.data.ctrl[:] = 0.0
        steps = int(round(SETTLE_TIME / self.timestep))
        mj.mj_step(self.model, self.data, nstep=steps)
        self._check()

    def _check(self):
        bad = self.data.warning[self._mj.mjtWarning.mjWARN_BADQACC].number
        if bad != self._badqacc or not np.all(np.isfinite(self.data.qpos)):
            raise RuntimeError("the MuJoCo plant became unstable (bad accelerations); "
                               "a smaller timestep or softer contacts are needed")

    # ------------------------------------------------------------------ state
    def reset(self, pose, t=0.0):
        """Put the body at rest at ``pose`` = ``(x, y, theta)`` [m, m, rad]; clock to ``t`` [s].

        The robot is placed in the rest state found when the plant was made
        (settled on its rollers), moved and turned to ``pose``; wheel angles
        count from zero again.
        """
        if len(pose) != 3:
            raise ParameterError("pose", pose, "must be (x, y, theta) [m, m, rad]")
        x, y, th = (require_finite(f"pose[{k}]", pose[k]) for k in range(3))
        self._t = require_finite("t", t)
        d = self.data
        self._mj.mj_resetData(self.model, d)
        d.qpos[:] = self._rest_qpos
        if self.lifted:
            self._fixed_pose = np.array([x, y, th])
        else:
            # Keep the settled tilt and height, replace the heading and the position.
            q = d.qpos[3:7]
            tilt = _quat_mul(_yaw_quat(-_yaw_of(q)), q)
            d.qpos[3:7] = _quat_mul(_yaw_quat(th), tilt)
            d.qpos[0:2] = (x, y)
        d.qvel[:] = 0.0
        self._current[:] = 0.0
        self._mj.mj_forward(self.model, d)
        self._badqacc = d.warning[self._mj.mjtWarning.mjWARN_BADQACC].number
        self._q0 = d.qpos[self._wq].copy()
        self._theta = th

    def step(self, volts, dt):
        """Advance ``dt`` [s] with ``volts`` (shape (3,), [V]) held constant.

        Takes ``ceil(dt / timestep)`` equal model steps.
        """
        u = np.asarray(volts, dtype=float)
        if u.shape != (3,) or not np.all(np.isfinite(u)):
            raise ParameterError("volts", volts, "must be 3 finite voltages [V]")
        dt = require_range("dt", dt, 0.0, low_open=True)
        n_total = max(1, math.ceil(dt / self.timestep - 1e-9))
        h = dt / n_total
        self._volts = u
        self.model.opt.timestep = h
        done = 0
        chunk = max(1, int(MAX_CHUNK / h))
        while done < n_total:
            n = min(chunk, n_total - done)
            if self._inductive:
                self._step_inductive(u, h, n)
            else:
                self.data.ctrl[:] = self._gain * u
                self._mj.mj_step(self.model, self.data, nstep=n)
            done += n
            self._check()
            if not self.lifted:
                self._theta = unwrap_near(_yaw_of(self.data.qpos[3:7]), self._theta)
        self._t += dt

    def _step_inductive(self, u, h, n):
        """``n`` model steps of ``h`` with the armature current as a state."""
        p = self.params
        decay = math.exp(-p.armature_resistance * h / p.armature_inductance)
        per_amp = self._gain * p.armature_resistance  # N s_i k_t [N·m/A]
        for _ in range(n):
            omega = self.data.qvel[self._wv]
            steady = (u - self._nke * omega) / p.armature_resistance
            # Exact over the step for omega held: i -> steady with time constant L_a / R_a.
            self._current = steady + (self._current - steady) * decay
            self.data.ctrl[:] = per_amp * self._current
            self._mj.mj_step(self.model, self.data)

    # ---------------------------------------------------------------- outputs
    @property
    def t(self):
        """The plant's time [s]."""
        return self._t

    def wheel_angles(self):
        """Return the wheel angles since the last reset [rad], shape (3,)."""
        return self.data.qpos[self._wq] - self._q0

    def wheel_speeds(self):
        """Return the wheel speeds relative to the chassis [rad/s], shape (3,)."""
        return self.data.qvel[self._wv].copy()

    def motor_currents(self):
        """Return the armature currents [A], shape (3,) (motor side)."""
        if self._inductive:
            return self._current.copy()
        p = self.params
        omega = self.data.qvel[self._wv]
        return (self._volts - self._nke * omega) / p.armature_resistance

    def pose(self):
        """Return the true ``base_link`` pose ``(x, y, theta)`` [m, m, rad], theta continuous."""
        if self.lifted:
            return self._fixed_pose.copy()
        q = self.data.qpos
        return np.array([q[0], q[1], unwrap_near(_yaw_of(q[3:7]), self._theta)])

    def body_velocity(self):
        """Return ``(x', y', theta')`` of ``base_link`` in ``odom`` [m/s, m/s, rad/s]."""
        if self.lifted:
            return np.zeros(3)
        v = self.data.qvel
        # Free joint: linear velocity in the world frame, angular in the body's
        # (rotated with the quaternion of now: xmat is from the start of the last step).
        w = np.zeros(3)
        self._mj.mju_rotVecQuat(w, v[3:6].copy(), self.data.qpos[3:7].copy())
        return np.array([v[0], v[1], w[2]])
