"""How fast a path may be followed: the speed scale from the feed-forward voltage.

A path-following reference moves at ``s`` times its nominal rate, and a
sample taken at scale ``s0`` has ``z_d' ∝ s0`` and ``z_d'' ∝ s0²`` (constant
``phi_d'`` or constant path speed alike). So has what the wheels need to
follow it: the reference's wheel speeds ``omega_d = T(z_d) z_d' / R ∝ s`` and
accelerations ``a_d = (T' z_d' + T z_d'') / R ∝ s²``, and the feed-forward
voltage of each wheel at scale ``s = x s0`` is a quadratic in ``x``::

    U_i(x) = A_i x² + B_i x + C_i,
    A = (M_w a_d + h(omega_d)) / g,  B = (d_emf + b) omega_d / g,  C = tau_c sgn(omega_d) / g

`feasible_ratio` returns the largest ``x`` with ``|U_i(x)| <= U_margin`` on
every wheel. The controller asks for ``s0 x`` (at most 1), smoothed: the
scale then follows what the drives can give at this point of the path,
without looking at the feedback's voltage. (Scaling on the total voltage, as
the other laws do, closes a loop through the feedback: slowing the path down
takes a deceleration, whose voltage slows it down further; on the multibody
plant that loop ran away at a wheel's friction reversal.)
"""

import math

import numpy as np

from omni_polar_control.core.kinematics import t_dot, t_matrix


def feedforward_parts(input_map, estimates, z_d, z_d_dot, z_d_ddot, friction_width, r_min):
    """Return ``(A, B, C)`` [V], each shape (3,), of the reference's feed-forward voltage.

    Parameters
    ----------
    input_map : InputMap
        ``M_w``, ``h`` and the drive constants.
    estimates : sequence of 4 float
        ``(m, I_c, b, tau_c)``.
    z_d, z_d_dot, z_d_ddot : numpy.ndarray, shape (3,)
        The reference sample (at its current scale).
    friction_width : float
        [rad/s] of the Coulomb model's ``tanh``.
    r_min : float
        Small-r guard [m].
    """
    model, geo = input_map.model, input_map.geometry
    m, i_c, b, tau_c = estimates
    r = max(float(z_d[0]), r_min)
    delta = float(z_d[2] - z_d[1])
    t_m = t_matrix(r, delta, geo.L)
    omega_d = t_m @ z_d_dot / geo.R
    r_dot = float(z_d_dot[0]) if z_d[0] >= r_min else 0.0
    t_d = t_dot(r, delta, r_dot, float(z_d_dot[2] - z_d_dot[1]), geo.L)
    accel = (t_d @ z_d_dot + t_m @ z_d_ddot) / geo.R
    g = model.drive_gain
    a_part = input_map.torque(accel, omega_d, m, i_c) / g
    b_part = (model.emf_damping + b) * omega_d / g
    c_part = tau_c * np.tanh(omega_d / friction_width) / g
    return a_part, b_part, c_part


def deceleration_voltage(input_map, estimates, z_d, z_d_ddot_extra, r_min):
    """Return ``M_w T(z_d) z'' / R / g`` [V], shape (3,): the voltage of an extra ``z''``.

    What the path's own slowing down (``z'' = (s'/s) z_d'``) asks of the drives.
    """
    geo = input_map.geometry
    m, i_c = estimates[0], estimates[1]
    t_m = t_matrix(max(float(z_d[0]), r_min), float(z_d[2] - z_d[1]), geo.L)
    accel = t_m @ z_d_ddot_extra / geo.R
    return input_map.matrix(m, i_c) @ accel / input_map.model.drive_gain


def _first_positive_root(a, b, c):
    """Return the smallest root > 0 of ``a x² + b x + c`` (inf if none)."""
    if abs(a) < 1e-12:
        if abs(b) < 1e-12:
            return math.inf
        x = -c / b
        return x if x > 0.0 else math.inf
    disc = b * b - 4.0 * a * c
    if disc < 0.0:
        return math.inf
    sq = math.sqrt(disc)
    roots = [x for x in ((-b - sq) / (2.0 * a), (-b + sq) / (2.0 * a)) if x > 0.0]
    return min(roots) if roots else math.inf


def feasible_ratio(parts, limit):
    """Return the largest ``x >= 0`` with ``|A_i x² + B_i x + C_i| <= limit`` for all wheels.

    0 if the constant part alone exceeds ``limit``; inf if nothing bounds ``x``.

    Parameters
    ----------
    parts : tuple of 3 numpy.ndarray, shape (3,)
        ``(A, B, C)`` of `feedforward_parts`.
    limit : float
        [V] > 0.
    """
    best = math.inf
    for a, b, c in zip(*(p.tolist() for p in parts)):
        if abs(c) >= limit:
            return 0.0
        best = min(best, _first_positive_root(a, b, c - limit),
                   _first_positive_root(a, b, c + limit))
    return best
