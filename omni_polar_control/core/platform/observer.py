"""Wheel-speed observer and delay predictor of the platform controller.

An encoder count difference over one period is a speed quantised to
``2 pi / (counts dt)`` (0.026 rad/s at 24000 counts and 100 Hz): a count that
flickers becomes a speed spike, and any law with a speed feedback turns that
into a voltage spike. `WheelObserver` never differentiates counts. Each
wheel has the state ``x = (q, omega, d)``: angle [rad], speed [rad/s] and
the acceleration the model does not explain [rad/s²]. Over a period ``T``
the model's acceleration ``a`` (from the voltage actually applied) drives
the prediction::

    q-     = q + T omega + T²/2 (a + d)
    omega- = omega + T (a + d),        d- = d

and the angle read from the counts corrects it, ``x = x- + K (q_m - q-)``.
``K`` puts the three poles of the error dynamics ``(I - K H) F`` at
``exp(-w_o T)`` (in closed form, `observer_gains`), ``w_o`` the observer
bandwidth. The quantisation error of ``q_m`` (±half a count) then
reaches ``omega`` attenuated: at 20 rad/s a one-count step moves ``omega``
by about 0.1 counts/period. ``d`` is the observer's estimate of the model's
error: it keeps ``omega`` unbiased when the model is wrong, and it is what
the adaptation learns from (`omni_polar_control.core.platform.adaptation`).

`predict` carries the estimate over the command delay with the voltages
already sent (known) and the same model: the law then acts on the state the
robot will be in when its voltage starts to act.

The per-period work is on tuples of Python floats (the observer's state too):
numpy's per-call cost on 3-vectors is several times the arithmetic.
"""

import math

import numpy as np

from omni_polar_control.core.kinematics import unwrap_near


def observer_gains(bandwidth, dt):
    """Return ``K`` (3,) placing the poles of ``(I - K H) F`` at ``exp(-bandwidth dt)``.

    In closed form: with ``p = exp(-bandwidth dt)``, matching the characteristic
    polynomial of ``F - K (H F)`` to ``(z - p)^3`` gives ``k_q = 1 - p^3``,
    ``k_omega = 3 (1 - p)^2 (1 + p) / (2 dt)`` and ``k_d = (1 - p)^3 / dt^2``.
    The graph's ``dt`` comes from the readings' stamps and differs every step,
    so the gains are computed every step: the closed form costs about a
    microsecond where Ackermann's formula in numpy cost 30 µs.

    Parameters
    ----------
    bandwidth : float
        [rad/s] > 0.
    dt : float
        Period [s] > 0.
    """
    return np.array(_gains(bandwidth, dt))


def _gains(bandwidth, dt):
    p = math.exp(-bandwidth * dt)
    q = 1.0 - p
    return 1.0 - p * p * p, 1.5 * q * q * (1.0 + p) / dt, q * q * q / (dt * dt)


_ZERO3 = (0.0, 0.0, 0.0)


class WheelObserver:
    """Angle-based estimate of the three wheel speeds (see the module docstring).

    Parameters
    ----------
    bandwidth : float
        [rad/s] > 0.
    """

    def __init__(self, bandwidth):
        self.bandwidth = float(bandwidth)
        self._dt = None
        self._k = None
        self.reset()

    def set_bandwidth(self, bandwidth):
        """Use another bandwidth [rad/s] from the next update on (the state is kept)."""
        self.bandwidth = float(bandwidth)
        self._dt = None

    def reset(self, omega=_ZERO3):
        """Start again: measured angle 0, speeds ``omega``, no model error.

        The state (``q_meas``, ``q`` [rad], ``omega`` [rad/s], ``d`` [rad/s²]) is
        kept as tuples of 3 floats.
        """
        self.q_meas = _ZERO3
        self.q = _ZERO3
        self.omega = tuple(float(v) for v in omega)
        self.d = _ZERO3
        self.started = False

    def _gains(self, dt):
        if dt != self._dt:
            self._dt = dt
            self._k = _gains(self.bandwidth, dt)
        return self._k

    def update(self, omega_meas, accel, dt):
        """Advance one period and correct with the counts.

        Parameters
        ----------
        omega_meas : sequence of 3 float
            Count difference over the period divided by ``dt`` [rad/s] (what the
            hardware reports); summed back into the counted angle.
        accel : sequence of 3 float
            The model's acceleration over the period [rad/s²] (from the voltage applied).
        dt : float
            Period [s]; 0 only corrects nothing.

        Returns
        -------
        tuple of 3 float
            The innovation ``q_m - q-`` [rad].
        """
        if not self.started:
            # First reading: no period behind it; the counted angle starts here.
            self.started = True
            self.omega = tuple(float(v) for v in omega_meas)
            return _ZERO3
        if dt <= 0.0:
            return _ZERO3
        # Per wheel, written out (generators would cost more than the arithmetic here).
        w0, w1, w2 = omega_meas
        qm0, qm1, qm2 = self.q_meas
        qm0, qm1, qm2 = qm0 + w0 * dt, qm1 + w1 * dt, qm2 + w2 * dt
        self.q_meas = (qm0, qm1, qm2)
        a0, a1, a2 = accel
        d0, d1, d2 = self.d
        a0, a1, a2 = a0 + d0, a1 + d1, a2 + d2
        q0, q1, q2 = self.q
        v0, v1, v2 = self.omega
        half_dt2 = 0.5 * dt * dt
        # The prediction q-, and the innovation q_m - q-.
        p0, p1, p2 = (q0 + dt * v0 + half_dt2 * a0, q1 + dt * v1 + half_dt2 * a1,
                      q2 + dt * v2 + half_dt2 * a2)
        i0, i1, i2 = qm0 - p0, qm1 - p1, qm2 - p2
        k0, k1, k2 = self._gains(dt)
        self.q = (p0 + k0 * i0, p1 + k0 * i1, p2 + k0 * i2)
        self.omega = (v0 + dt * a0 + k1 * i0, v1 + dt * a1 + k1 * i1, v2 + dt * a2 + k1 * i2)
        self.d = (d0 + k2 * i0, d1 + k2 * i1, d2 + k2 * i2)
        return i0, i1, i2

    def hold(self):
        """Forget the model error (the drives were off: what it learnt no longer holds)."""
        self.d = _ZERO3


def predict(omega, accel_of, voltages, dt):
    """Carry wheel speeds over the delay with the voltages already sent.

    Parameters
    ----------
    omega : sequence of 3 float
        Estimated speeds now [rad/s].
    accel_of : callable
        ``accel_of(omega, U) -> 3 floats`` [rad/s²], the model.
    voltages : sequence of 3-sequences of float
        The voltages [V] that act over the coming periods, oldest first.
    dt : float
        Period [s].

    Returns
    -------
    omega_end : tuple of 3 float
        Speeds after ``len(voltages)`` periods.
    angle : tuple of 3 float
        Wheel-angle increments over them [rad] (trapezoidal per period, exact for
        constant accelerations).
    """
    w0, w1, w2 = omega
    q0 = q1 = q2 = 0.0
    half_dt = 0.5 * dt
    for u in voltages:
        a0, a1, a2 = accel_of((w0, w1, w2), u)
        n0, n1, n2 = w0 + dt * a0, w1 + dt * a1, w2 + dt * a2
        q0, q1, q2 = q0 + half_dt * (w0 + n0), q1 + half_dt * (w1 + n1), q2 + half_dt * (w2 + n2)
        w0, w1, w2 = n0, n1, n2
    return (w0, w1, w2), (q0, q1, q2)


def advance_pose(z, body_displacement):
    """Return the polar pose ``[r, phi, theta]`` after a small body displacement.

    Parameters
    ----------
    z : sequence of 3 float
        Polar pose [m, rad, rad]; ``phi`` stays on its branch (kept where ``r`` ~ 0).
    body_displacement : sequence of 3 float
        ``(dx, dy, dtheta)`` in ``base_link`` [m, m, rad] (``R P0^-1 dq`` of the
        wheel-angle increments), applied at the mid heading.

    Returns
    -------
    tuple of 3 float
        ``[r, phi, theta]`` [m, rad, rad].
    """
    r, phi, th = float(z[0]), float(z[1]), float(z[2])  # no generators: once per period
    bx, by, dth = (float(body_displacement[0]), float(body_displacement[1]),
                   float(body_displacement[2]))
    mid = th + 0.5 * dth
    c, s = math.cos(mid), math.sin(mid)
    x = r * math.cos(phi) + c * bx - s * by
    y = r * math.sin(phi) + s * bx + c * by
    r_new = math.hypot(x, y)
    phi_new = phi
    if r_new > 1e-9:
        a = math.atan2(y, x)
        phi_new = unwrap_near(a, phi)
    return r_new, phi_new, th + dth
