"""Contact modes of the rigid-body plant: its constrained dynamics as one linear map per mode.

Generalised velocity ``y = (omega_1, omega_2, omega_3, u, v, r)``: the wheel
speeds [rad/s] and the body twist in ``base_link`` [m/s, m/s, rad/s], with
the constant mass matrix ``Mq = diag(J, J, J, M_body)``. Six constraints can
be active, each a constant row ``C_k`` (constant because the body twist is
taken in the body frame, so ``C y' = 0`` has no ``C' y`` term):

- ``grip_i`` (k = i):      ``R omega_i - p_i . nu = 0``, multiplier the traction ``F_i`` [N];
- ``stick_i`` (k = 3 + i): ``omega_i = 0``, multiplier the axle friction torque [N·m],

with ``p_i`` row i of ``P(0)``. A mode is the set of active constraints, a
6-bit mask. With the known generalised force ``f`` (shape (6,)) the mode's
dynamics ``Mq y' = f - C^T lambda``, ``C y' = 0`` are linear in ``f``: with
``Nb`` a basis of the null space of the active rows,

    y'     = K f,    K   = Nb (Nb^T Mq Nb)^-1 Nb^T
    lambda = Lam f,  Lam = (C C^T)^-1 C (I - Mq K)
    y+     = Pi y,   Pi  = K Mq   (plastic impact onto the mode: the Mq-orthogonal projection)

The null-space form needs no ``Mq^-1``: it stays exact for a body of almost
no mass, where ``C Mq^-1 C^T`` would be dominated by ``1 / m``.

`ContactModes` keeps the per-wheel flags (grips or slips, turns or sticks,
and the direction of each), the maps of the current mode (cached per mask)
and the mode's known forces: the Coulomb torque of a turning wheel and the
traction ``mu N_i sigma_i`` of a slipping one.
"""

import math

import numpy as np

N_CONSTRAINTS = 6
LEDGER_TERMS = ("input", "copper", "viscous", "coulomb", "slip", "conversion", "impact")


def constraint_rows(p0, wheel_radius):
    """Return the six constraint rows, shape (6, 6): ``grip_1..3`` then ``stick_1..3``.

    Parameters
    ----------
    p0 : array_like, shape (3, 3)
        ``P(0)``: row i maps the body twist to wheel i's contact speed [m/s].
    wheel_radius : float
        R [m].
    """
    p0 = np.asarray(p0, dtype=float)
    rows = np.zeros((N_CONSTRAINTS, 6))
    for i in range(3):
        rows[i, i] = wheel_radius
        rows[i, 3:] = -p0[i]
        rows[3 + i, i] = 1.0
    return rows


def mode_maps(mass, rows, mask):
    """Return the linear maps of one mode.

    Parameters
    ----------
    mass : array_like, shape (6, 6)
        ``Mq`` (symmetric positive definite).
    rows : array_like, shape (6, 6)
        `constraint_rows`.
    mask : int
        Active constraints: bit k set = row k active, 0 <= mask < 64.

    Returns
    -------
    k : numpy.ndarray, shape (6, 6)
        ``y' = k f``.
    lam : numpy.ndarray, shape (a, 6)
        Multipliers of the ``a`` active constraints (in increasing k): ``lam f``.
    pi : numpy.ndarray, shape (6, 6)
        Plastic-impact projector onto the mode's velocities.
    active : tuple of int
        The active constraint indices k.
    """
    mass = np.asarray(mass, dtype=float)
    active = tuple(k for k in range(N_CONSTRAINTS) if mask >> k & 1)
    c = np.asarray(rows, dtype=float)[list(active)]
    if active:
        _, _, vt = np.linalg.svd(c)
        basis = vt[len(active):].T        # rows are independent: rank = len(active)
    else:
        basis = np.eye(6)
    if basis.shape[1]:
        k = basis @ np.linalg.solve(basis.T @ mass @ basis, basis.T)
    else:
        k = np.zeros((6, 6))              # all six active: everything is locked
    lam = (np.linalg.solve(c @ c.T, c @ (np.eye(6) - mass @ k)) if active
           else np.zeros((0, 6)))
    return k, lam, k @ mass, active


class ContactModes:
    """The contact mode of the three wheels and its linear maps.

    Parameters
    ----------
    mass : array_like, shape (6, 6)
        ``Mq``.
    p0 : sequence of 3 rows of 3 float
        ``P(0)``.
    wheel_radius : float
        R [m].
    grip_limit : tuple of 3 float
        ``mu N_i`` [N]; ``inf`` = never slips.
    stick_limit : tuple of 3 float
        ``s_i tau_c`` [N·m]; 0 = never sticks.

    Attributes
    ----------
    k : tuple of 36 float
        ``K`` of the current mode, row-major.
    checks : tuple of tuple
        Per active constraint with a finite bound: its ``Lam`` row (6 floats),
        the bound and k.
    g : tuple of 6 float
        The mode's known generalised force: ``-coulomb_i - R traction_i`` on
        the wheels, ``P(0)^T traction`` on the body.
    coulomb, traction : tuple of 3 float
        Axle friction torque of turning wheels [N·m], traction of slipping ones [N].
    watch : bool
        Some wheel slips, or turns and can stick: look for events.
    """

    def __init__(self, mass, p0, wheel_radius, grip_limit, stick_limit):
        self.mass = np.asarray(mass, dtype=float)
        self.p0 = tuple(tuple(float(v) for v in row) for row in p0)
        self.wheel_radius = float(wheel_radius)
        self.rows = constraint_rows(self.p0, self.wheel_radius)
        self.limits = tuple(grip_limit) + tuple(stick_limit)
        self._cache = {}
        self.reset()

    def reset(self):
        """Every wheel grips; a wheel with friction sticks (the state at rest)."""
        self.grip, self.slip_sign = [True] * 3, [1.0] * 3
        self.stuck, self.turn_sign = [lim > 0.0 for lim in self.limits[3:]], [1.0] * 3
        self.refresh()

    def slipping(self):
        """Return which wheels slip, tuple of 3 bool."""
        return tuple(not g for g in self.grip)

    def set(self, k, active, sign=1.0):
        """Make constraint ``k`` active, or inactive with motion direction ``sign``."""
        flags, signs, i = (self.grip, self.slip_sign, k) if k < 3 else (
            self.stuck, self.turn_sign, k - 3)
        flags[i] = active
        if not active:
            signs[i] = sign
        self.refresh()

    def refresh(self):
        """Recompute the current mode's maps and known forces from the flags."""
        grip, stuck, lim = self.grip, self.stuck, self.limits
        mask = sum(1 << i for i in range(3) if grip[i]) + sum(8 << i for i in range(3)
                                                              if stuck[i])
        if mask not in self._cache:
            k, lam, pi, active = mode_maps(self.mass, self.rows, mask)
            checks = tuple((*row.tolist(), lim[a], a)
                           for row, a in zip(lam, active) if math.isfinite(lim[a]))
            self._cache[mask] = (tuple(k.ravel().tolist()), checks, lam, pi, active)
        self.k, self.checks, self._lam, self._pi, self._active = self._cache[mask]
        self.coulomb = tuple(0.0 if stuck[i] else self.turn_sign[i] * lim[3 + i]
                             for i in range(3))
        self.traction = tuple(0.0 if grip[i] else self.slip_sign[i] * lim[i] for i in range(3))
        body = tuple(sum(self.p0[i][j] * self.traction[i] for i in range(3)) for j in range(3))
        self.g = tuple(-self.coulomb[i] - self.wheel_radius * self.traction[i]
                       for i in range(3)) + body
        self.watch = any(not grip[i] or (not stuck[i] and lim[3 + i] > 0.0) for i in range(3))

    def release_worst(self, f):
        """Release the active constraint whose force at ``f`` most exceeds its bound.

        Returns
        -------
        bool
            False if every force is within its bound (nothing released).
        """
        worst, pick = 1.0, None
        for *row, limit, k in self.checks:
            lam = sum(a * b for a, b in zip(row, f))
            if abs(lam) > worst * limit:
                worst, pick = abs(lam) / limit, (k, lam)
        if pick is None:
            return False
        self.set(pick[0], False, 1.0 if pick[1] > 0.0 else -1.0)
        return True

    def multiplier(self, k, f):
        """Return the force of active constraint ``k`` at the generalised force ``f``."""
        return float(self._lam[self._active.index(k)] @ np.asarray(f))

    def project(self, y):
        """Return ``y`` after a plastic impact onto the current mode, shape (6,)."""
        return self._pi @ np.asarray(y, dtype=float)

    def slip_speed(self, i, y):
        """Return wheel i's slip speed ``R omega_i - p_i . nu`` [m/s] at ``y``."""
        return self.wheel_radius * y[i] - sum(a * b for a, b in zip(self.p0[i], y[3:]))


def ledger_stage(led, modes, drive, weight, volts, y, cur):
    """Add ``weight`` times the power terms at one RK4 stage to the energy ledger ``led``.

    Parameters
    ----------
    led : dict of str to float
        `LEDGER_TERMS` -> energy [J] so far.
    modes : ContactModes
    drive : tuple
        ``(R_a [Ω], b_i (3,), N k_e,i (3,), N k_t,i (3,))``.
    weight : float
        The stage's share of the substep [s].
    volts, y : sequence of float
        Held voltages (3,) [V] and the stage's velocity (6,).
    cur : sequence of 3 float or None
        Currents [A]; None = algebraic at the held voltages.
    """
    ra, visc, nke, nkt = drive
    w = y[:3]
    if cur is None:
        cur = [(u - e * x) / ra for u, e, x in zip(volts, nke, w)]
    slip = [modes.slip_speed(i, y) for i in range(3)]
    led["input"] += weight * sum(u * i for u, i in zip(volts, cur))
    led["copper"] += weight * ra * sum(i * i for i in cur)
    led["viscous"] += weight * sum(b * x * x for b, x in zip(visc, w))
    led["coulomb"] += weight * sum(c * x for c, x in zip(modes.coulomb, w))
    led["slip"] += weight * sum(f * x for f, x in zip(modes.traction, slip))
    led["conversion"] += weight * sum((e - n) * i * x for e, n, i, x in zip(nke, nkt, cur, w))
