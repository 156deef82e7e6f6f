"""One Eq. 11 wheel over one substep, in closed form (the arithmetic of `eq11.Eq11Plant`).

With the net acceleration ``a = alpha U - f_eff`` constant over a substep,
``omega(s) = omega0 E(s) + a phi(s)`` and ``q(s) - q0 = omega0 phi(s) + a psi(s)``,
where ``E = exp(-beta s)``, ``phi = (1 - E) / beta`` and ``psi = (s - phi) / beta``
(`basis`; ``phi -> s``, ``psi -> s²/2`` as ``beta -> 0``). `coulomb_wheel`
adds friction against the motion, stiction, and the closed-form stop.
"""

import math


def basis(beta, s):
    """Return ``(E, phi, psi)`` at ``s`` [s]: ``exp(-beta s)``, its integral and the next."""
    x = beta * s
    if x < 1e-3:  # series: (1 - E)/beta and (s - phi)/beta cancel badly here
        e = math.exp(-x)
        phi = s * (1.0 - x * (0.5 - x * (1.0 / 6.0 - x / 24.0)))
        psi = s * s * (0.5 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x / 120.0)))
        return e, phi, psi
    e = math.exp(-x)
    phi = -math.expm1(-x) / beta
    return e, phi, (s - phi) / beta


def coulomb_wheel(w0, d, f, beta, h, e, phi, psi):
    """Advance one wheel over ``h`` with Coulomb friction.

    Parameters
    ----------
    w0 : float
        Speed at the start [rad/s].
    d : float
        Drive ``alpha U`` (plus noise) [rad/s²].
    f : float
        Friction magnitude [rad/s²], >= 0.
    beta : float
        Damping [1/s].
    h : float
        Substep [s].
    e, phi, psi : float
        `basis` ``(beta, h)``.

    Returns
    -------
    w_end, dq, a : float
        End speed [rad/s], angle increment [rad], and the constant net
        acceleration [rad/s²] when ``smooth``.
    smooth : bool
        One regime over the whole substep (False: the wheel stopped inside it).
    """
    if w0 == 0.0:
        if abs(d) <= f:
            return 0.0, 0.0, 0.0, True  # stiction holds it
        a = d - math.copysign(f, d)  # breaks away towards d; cannot cross back
        return a * phi, a * psi, a, True
    a = d - math.copysign(f, w0)
    w1 = w0 * e + a * phi
    if w1 != 0.0 and (w1 > 0.0) == (w0 > 0.0):
        return w1, w0 * phi + a * psi, a, True
    # It stops at s*: w0 E(s*) + a phi(s*) = 0 with E = 1 - beta phi.
    phi_s = w0 / (beta * w0 - a)
    if beta == 0.0:
        s_star = phi_s
    elif beta * phi_s < 1.0:
        s_star = -math.log1p(-beta * phi_s) / beta
    else:  # rounding: it reaches zero only at the end of the substep
        s_star = h
    s_star = min(max(s_star, 0.0), h)
    dq = w0 * phi_s + a * basis(beta, s_star)[2]
    rest = h - s_star
    if abs(d) <= f or rest <= 0.0:
        return 0.0, dq, 0.0, False
    a2 = d - math.copysign(f, d)  # a large reverse drive restarts it the other way
    _, phi_r, psi_r = basis(beta, rest)
    return a2 * phi_r, dq + a2 * psi_r, 0.0, False
