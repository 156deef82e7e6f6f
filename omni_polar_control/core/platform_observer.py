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
``exp(-w_o T)`` (Ackermann's formula on the pair ``(F, H F)``), ``w_o`` the
observer bandwidth. The quantisation error of ``q_m`` (±half a count) then
reaches ``omega`` attenuated: at 20 rad/s a one-count step moves ``omega``
by about 0.1 counts/period. ``d`` is the observer's estimate of the model's
error: it keeps ``omega`` unbiased when the model is wrong, and it is what
the adaptation learns from (`omni_polar_control.core.platform_adaptation`).

`predict` carries the estimate over the command delay with the voltages
already sent (known) and the same model: the law then acts on the state the
robot will be in when its voltage starts to act.

The per-period work is on tuples of Python floats (the observer's state too):
numpy's per-call cost on 3-vectors is several times the arithmetic.
"""

import math

import numpy as np


def observer_gains(bandwidth, dt):
    """Return ``K`` (3,) placing the poles of ``(I - K H) F`` at ``exp(-bandwidth dt)``.

    Parameters
    ----------
    bandwidth : float
        [rad/s] > 0.
    dt : float
        Period [s] > 0.
    """
    f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    c = np.array([1.0, dt, 0.5 * dt * dt])        # H F: the angle read after the prediction
    p = math.exp(-bandwidth * dt)
    # phi(F) = (F - p I)^3; K = phi(F) O^-1 e3 with O = [C; C F; C F^2].
    fp = f - p * np.eye(3)
    phi = fp @ fp @ fp
    obs = np.vstack([c, c @ f, c @ f @ f])
    # The error of x = x- + K (y - H x-) after x- = F x evolves by F - K (H F).
    return phi @ np.linalg.solve(obs, np.array([0.0, 0.0, 1.0]))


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
            self._k = tuple(observer_gains(self.bandwidth, dt).tolist())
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
        self.q_meas = tuple(q + w * dt for q, w in zip(self.q_meas, omega_meas))
        acc = tuple(a + d for a, d in zip(accel, self.d))
        half_dt2 = 0.5 * dt * dt
        q_pred = tuple(q + dt * w + half_dt2 * a for q, w, a in zip(self.q, self.omega, acc))
        w_pred = tuple(w + dt * a for w, a in zip(self.omega, acc))
        innov = tuple(qm - qp for qm, qp in zip(self.q_meas, q_pred))
        k0, k1, k2 = self._gains(dt)
        self.q = tuple(q + k0 * i for q, i in zip(q_pred, innov))
        self.omega = tuple(w + k1 * i for w, i in zip(w_pred, innov))
        self.d = tuple(d + k2 * i for d, i in zip(self.d, innov))
        return innov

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
    w = tuple(omega)
    angle = _ZERO3
    half_dt = 0.5 * dt
    for u in voltages:
        w_next = tuple(x + dt * a for x, a in zip(w, accel_of(w, u)))
        angle = tuple(q + half_dt * (x + y) for q, x, y in zip(angle, w, w_next))
        w = w_next
    return w, angle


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
    r, phi, th = (float(v) for v in z)
    bx, by, dth = (float(v) for v in body_displacement)
    mid = th + 0.5 * dth
    c, s = math.cos(mid), math.sin(mid)
    x = r * math.cos(phi) + c * bx - s * by
    y = r * math.sin(phi) + s * bx + c * by
    r_new = math.hypot(x, y)
    phi_new = phi
    if r_new > 1e-9:
        a = math.atan2(y, x)
        phi_new = a + 2.0 * math.pi * round((phi - a) / (2.0 * math.pi))
    return r_new, phi_new, th + dth
