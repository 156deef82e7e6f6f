"""The paper's control laws, one evaluation each (Eqs. 14, 20, 26, 33, 34).

`kinematic` (Eq. 14 through a velocity drive), `robust` (Eq. 20) and
`adaptive_robust` (Eq. 26 with the rates of Eqs. 33, 34) share the core API's
one signature (``z, omega, z_d, z_d_dot, z_d_ddot``, keyword parameters) and
return a `omni_polar_control.core.paper.law_result.LawResult`. All three are the
one engine `omni_polar_control.core.paper.law_engine.evaluate` with the printed
law's options; the controllers call the engine directly, with every
practical option.
"""

from omni_polar_control.core.paper.law_engine import evaluate


def kinematic(z, omega, z_d, z_d_dot, z_d_ddot, *, L, R, kp, alpha, beta):  # noqa: N803
    """Evaluate the kinematic law (Eq. 14) and its voltage through a velocity drive.

    ``omega* = (1/R) T (-K_p Z_e + z_d')`` and ``U = (beta/alpha) omega*``
    (docs/theory.md, Motors). ``omega``, ``z_d_ddot`` only feed the diagnostics
    (``eta``, ``omega_star_dot``).

    Parameters
    ----------
    z, omega, z_d, z_d_dot, z_d_ddot : sequence of 3 float
        As in `evaluate`.
    L, R : float
        Geometry [m].
    kp : sequence of 3 float
        Diagonal of ``K_p`` [1/s].
    alpha, beta : float
        Nominal drive parameters [rad/(s^2 V)], [1/s].

    Returns
    -------
    LawResult
        ``alpha_hat_dot = beta_hat_dot = 0``.
    """
    return evaluate(
        z, omega, z_d, z_d_dot, z_d_ddot, alpha, beta,
        L=L, R=R, kp=kp, k1=0.0, k2=0.0, kinematic_only=True,
    )  # fmt: skip


def robust(
    z, omega, z_d, z_d_dot, z_d_ddot, *, L, R, kp, k1, k2, alpha, beta,  # noqa: N803
    boundary_layer=0.0,
):  # fmt: skip
    """Evaluate the robust backstepping law with known ``alpha``, ``beta`` (Eq. 20).

    Parameters are those of `adaptive_robust` with ``alpha``, ``beta`` in place
    of the estimates and no adaptation gains.

    Returns
    -------
    LawResult
        ``alpha_hat_dot = beta_hat_dot = 0``.
    """
    return evaluate(
        z, omega, z_d, z_d_dot, z_d_ddot, alpha, beta,
        L=L, R=R, kp=kp, k1=k1, k2=k2, boundary_layer=boundary_layer,
    )  # fmt: skip


def adaptive_robust(
    z, omega, z_d, z_d_dot, z_d_ddot, alpha_hat, beta_hat, *, L, R, kp, k1, k2,  # noqa: N803
    lambda_alpha, lambda_beta, boundary_layer=0.0,
):  # fmt: skip
    """Evaluate the adaptive robust law (Eq. 26) and its adaptation rates (Eqs. 33, 34).

    Parameters
    ----------
    z : sequence of 3 float
        Measured pose ``[r, phi, theta]`` [m, rad, rad]; ``r != 0``.
    omega : sequence of 3 float
        Measured wheel speeds [rad/s].
    z_d, z_d_dot, z_d_ddot : sequence of 3 float
        Reference pose and its first two time derivatives.
    alpha_hat, beta_hat : float
        Current estimates [rad/(s^2 V)], [1/s]; ``alpha_hat != 0``.
    L, R : float
        Wheel distance and radius [m].
    kp : sequence of 3 float
        Diagonal of ``K_p`` [1/s].
    k1, k2 : float
        Gains of ``-T (k1 eta + k2 sgn eta)``.
    lambda_alpha, lambda_beta : float
        Adaptation gains of Eqs. 33, 34.
    boundary_layer : float
        ``eps``; ``eps > 0`` replaces ``sgn(eta)`` by ``sat(eta/eps)``;
        0 is exactly the printed law with ``sgn(0) = 0``.

    Returns
    -------
    LawResult
        ``voltage`` (no limit), ``alpha_hat_dot``, ``beta_hat_dot`` (the caller
        integrates them), and the intermediate signals.
    """
    return evaluate(
        z, omega, z_d, z_d_dot, z_d_ddot, alpha_hat, beta_hat,
        L=L, R=R, kp=kp, k1=k1, k2=k2, lambda_alpha=lambda_alpha,
        lambda_beta=lambda_beta, boundary_layer=boundary_layer,
    )  # fmt: skip
