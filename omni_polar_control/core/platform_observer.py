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

    def reset(self, omega=(0.0, 0.0, 0.0)):
        """Start again: measured angle 0, speeds ``omega``, no model error."""
        self.q_meas = np.zeros(3)
        self.q = np.zeros(3)
        self.omega = np.array(omega, dtype=float)
        self.d = np.zeros(3)
        self.started = False

    def _gains(self, dt):
        if dt != self._dt:
            self._dt = dt
            self._k = observer_gains(self.bandwidth, dt)
        return self._k

    def update(self, omega_meas, accel, dt):
        """Advance one period and correct with the counts.

        Parameters
        ----------
        omega_meas : numpy.ndarray, shape (3,)
            Count difference over the period divided by ``dt`` [rad/s] (what the
            hardware reports); summed back into the counted angle.
        accel : numpy.ndarray, shape (3,)
            The model's acceleration over the period [rad/s²] (from the voltage applied).
        dt : float
            Period [s]; 0 only corrects nothing.

        Returns
        -------
        numpy.ndarray, shape (3,)
            The innovation ``q_m - q-`` [rad].
        """
        if not self.started:
            # First reading: no period behind it; the counted angle starts here.
            self.started = True
            self.omega = np.array(omega_meas, dtype=float)
            return np.zeros(3)
        if dt <= 0.0:
            return np.zeros(3)
        self.q_meas = self.q_meas + np.asarray(omega_meas, dtype=float) * dt
        acc = accel + self.d
        q_pred = self.q + dt * self.omega + 0.5 * dt * dt * acc
        w_pred = self.omega + dt * acc
        innov = self.q_meas - q_pred
        k0, k1, k2 = self._gains(dt).tolist()
        self.q = q_pred + k0 * innov
        self.omega = w_pred + k1 * innov
        self.d = self.d + k2 * innov
        return innov

    def hold(self):
        """Forget the model error (the drives were off: what it learnt no longer holds)."""
        self.d = np.zeros(3)


def predict(omega, accel_of, voltages, dt):
    """Carry wheel speeds over the delay with the voltages already sent.

    Parameters
    ----------
    omega : numpy.ndarray, shape (3,)
        Estimated speeds now [rad/s].
    accel_of : callable
        ``accel_of(omega, U) -> numpy.ndarray (3,)`` [rad/s²], the model.
    voltages : sequence of numpy.ndarray (3,)
        The voltages that act over the coming periods, oldest first.
    dt : float
        Period [s].

    Returns
    -------
    omega_end : numpy.ndarray, shape (3,)
        Speeds after ``len(voltages)`` periods.
    angle : numpy.ndarray, shape (3,)
        Wheel-angle increments over them [rad] (trapezoidal per period, exact for
        constant accelerations).
    """
    w = np.asarray(omega, dtype=float)
    angle = np.zeros(3)
    for u in voltages:
        w_next = w + dt * accel_of(w, u)
        angle = angle + 0.5 * dt * (w + w_next)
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
    return np.array((r_new, phi_new, th + dth))
