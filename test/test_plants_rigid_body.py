"""The coupled rigid-body plant: limits, energy, steady speeds, coupling, slip, bad input.

Notation of the plant's docstring: body twist ``nu = (u, v, r)`` in
``base_link``, ``R omega = P(0) nu`` while the wheels grip, lifted-wheel
constants ``(alpha, beta)`` of `PlatformParams.free_wheel_alpha_beta`, so a
drive with ``L_a = 0`` and spread 1 gives the torque
``tau = J (alpha U - beta omega) - tau_c sign(omega)``.
"""

import math

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import p_inverse, p_matrix, sc_vectors
from omni_polar_control.core.odometry import DeadReckoning
from omni_polar_control.plants.platform import GRAVITY, PlatformParams
from omni_polar_control.plants.rigid_body import RigidBodyPlant

S0, C0 = sc_vectors(0.0)
INF = math.inf


def first_order(w0, w_ss, rate, t):
    """Speed and travel of ``w' = rate (w_ss - w)`` from ``w0`` after ``t``."""
    e = math.exp(-rate * t)
    return w_ss + (w0 - w_ss) * e, w_ss * t + (w0 - w_ss) * (1.0 - e) / rate


def test_massless_body_gives_eq11_per_wheel():
    # With m, I_c -> 0 the wheel-space inertia is J I: no coupling, and each
    # lifted drive is Eq. 11, omega' = alpha_i U - beta_i omega, with
    # alpha_i = s_i alpha and beta_i = s_i beta (the spread scales k_t and b).
    spread = (1.0, 0.8, 1.25)
    p = PlatformParams(body_mass=1e-12, yaw_inertia=1e-12, friction_coefficient=INF,
                       coulomb_friction=0.0, wheel_spread=spread)
    alpha, beta = p.free_wheel_alpha_beta()
    plant = RigidBodyPlant(p)
    w0, q0 = np.zeros(3), np.zeros(3)
    t_seg = 0.0
    for volts, steps in (((6.0, -4.0, 9.0), 200), ((-3.0, 5.0, 0.0), 300)):
        for k in range(1, steps + 1):
            plant.step(volts, 0.01)
            t = 0.01 * k
            for i in range(3):
                a_i, b_i = spread[i] * alpha, spread[i] * beta
                w, dq = first_order(w0[i], a_i * volts[i] / b_i, b_i, t)
                assert plant.wheel_speeds()[i] == pytest.approx(w, abs=1e-9)
                assert plant.wheel_angles()[i] == pytest.approx(q0[i] + dq, abs=1e-9)
        w0, q0 = plant.wheel_speeds(), plant.wheel_angles()
        t_seg += 0.01 * steps
    assert plant.t == pytest.approx(t_seg)


def stored_energy(plant, p):
    """Kinetic + magnetic energy from the plant's observables (world frame) [J]."""
    w = plant.wheel_speeds()
    xd, yd, r = plant.body_velocity()
    th = plant.pose()[2]
    rho = np.array([[math.cos(th), -math.sin(th)], [math.sin(th), math.cos(th)]]) @ p.com_offset
    v_com = (xd - r * rho[1], yd + r * rho[0])   # v + r z x rho
    cur = plant.currents()
    return (0.5 * p.wheel_inertia * float(w @ w)
            + 0.5 * p.body_mass * (v_com[0] ** 2 + v_com[1] ** 2)
            + 0.5 * p.yaw_inertia * r * r + 0.5 * p.armature_inductance * float(cur @ cur))


def run_ledger(p, volts_list, steps, dt, max_substep=1e-3):
    plant = RigidBodyPlant(p, (0.3, -0.2, 0.4), energy_ledger=True, max_substep=max_substep)
    samples, modes = [], set()
    for volts in volts_list:
        for _ in range(steps):
            plant.step(volts, dt)
            slipping, stuck = plant.contact_mode()
            modes.add((slipping, stuck))
            w, cur = plant.wheel_speeds(), plant.currents()
            # Powers from observables: in, copper, viscous, axle Coulomb.
            samples.append((float(np.dot(volts, cur)), p.armature_resistance * float(cur @ cur),
                            p.viscous_friction * float(w @ w),
                            p.coulomb_friction * float(np.sum(np.abs(w)))))
    return plant, np.array(samples), modes


def test_energy_balance_without_slip():
    # Power in = d/dt (J |omega|^2 / 2 + m |v_com|^2 / 2 + I_c r^2 / 2 + L_a |i|^2 / 2)
    # + R_a i^2 + b omega^2 + tau_c |omega|: traction and stiction do no work when
    # the wheels grip (k_t = k_e, spread 1: the motor converts without loss).
    # Off-centre mass (the coupling terms c(nu)), an inductance (L_a / R_a = 4.6 ms),
    # voltages that keep every wheel turning forward after the start (so no events).
    # RK4's error on the current's steps goes as h^4: 0.25 ms substeps make it ~1e-10.
    p = PlatformParams(com_offset=(0.03, -0.02), armature_inductance=0.2,
                       friction_coefficient=INF)
    dt, steps = 1e-3, 1500
    plant, samples, modes = run_ledger(p, ((9.0, 6.0, 7.5), (5.0, 8.0, 6.0)), steps, dt, 2.5e-4)
    # The wheels stick until the currents build up, then all turn, and none stops again.
    assert plant.contact_mode() == ((False,) * 3, (False,) * 3)
    assert not any(any(slipping) for slipping, _ in modes)
    assert np.all(samples[:, 3] >= 0.0) and plant.wheel_speeds().min() > 1.0
    led = plant.energy_ledger()
    losses = led["copper"] + led["viscous"] + led["coulomb"]
    assert led["slip"] == led["impact"] == 0.0 and abs(led["conversion"]) < 1e-15
    assert led["input"] > 5.0 * stored_energy(plant, p) > 0.0
    assert abs(led["input"] - losses - stored_energy(plant, p)) < 1e-9 * led["input"]
    # The ledger integrates the same powers a sampler sees (Simpson on 1 ms samples,
    # the first sample, at rest, is 0 apart from the current's start).
    t_in = np.concatenate([[0.0], samples[:, 0]])
    simpson = dt / 3.0 * (t_in[0] + 4.0 * t_in[1:-1:2].sum() + 2.0 * t_in[2:-1:2].sum()
                          + t_in[-1])
    assert simpson == pytest.approx(led["input"], rel=1e-4)
    for j, name in ((1, "copper"), (2, "viscous"), (3, "coulomb")):
        col = np.concatenate([[0.0], samples[:, j]])
        trapezoid = dt * (col.sum() - 0.5 * (col[0] + col[-1]))
        assert trapezoid == pytest.approx(led[name], rel=1e-3)


def test_energy_balance_with_slip_and_stiction():
    # The same balance with the two dissipative contact terms: slip (mu N |slip speed|)
    # and the plastic impacts where a wheel grips or sticks again.
    p = PlatformParams(friction_coefficient=0.05)
    schedule = ((24.0, -24.0, 10.0), (-24.0, 0.0, 24.0), (0.0,) * 3, (0.0,) * 3)
    plant, _, modes = run_ledger(p, schedule, 300, 0.01)
    assert any(any(slipping) for slipping, _ in modes)
    assert any(any(stuck) for _, stuck in modes)
    led = plant.energy_ledger()
    assert led["slip"] > 1e-3 * led["input"] and led["impact"] > 0.0
    losses = sum(led[k] for k in ("copper", "viscous", "coulomb", "slip", "conversion", "impact"))
    assert abs(led["input"] - losses - stored_energy(plant, p)) < 1e-9 * led["input"]


def test_pure_translation_reaches_the_predicted_speed():
    # Command the body velocity (v_b, 0, 0) in base_link: U = (beta / alpha) P(0) nu / R
    # = (beta / alpha) (v_b / R) s(0), so U_1 = 0, U_3 = -U_2 > 0. By the mirror
    # symmetry about the body x axis, v = r = 0 throughout, so c(nu) = 0 and
    # wheel 1 stays at rest (stuck; its holding torque is 0). The x row of
    # (M + J P(0)^T P(0) / R^2) nu' = P(0)^T tau / R, with P(0)^T P(0) = diag(3/2, 3/2, 3 L^2)
    # and omega_i = s_i u / R, is
    #   (m + 3 J / (2 R^2)) u'
    #     = [J alpha sum s_i U_i - J beta (3/2) u / R - tau_c sum s_i sigma_i] / R
    # with sum s_i U_i = (3/2)(beta / alpha) v_b / R and sum s_i sigma_i = sqrt(3)
    # (sigma_2 = -1, sigma_3 = +1): first order with
    #   rate = 3 J beta / (2 R^2 (m + 3 J / (2 R^2))),  u_ss = v_b - 2 tau_c R / (sqrt(3) J beta).
    p = PlatformParams()
    alpha, beta = p.free_wheel_alpha_beta()
    j, big_r = p.wheel_inertia, p.geometry.R
    v_b, th0 = 0.3, 0.7
    volts = [beta / alpha * v_b / big_r * s for s in S0]
    rate = 1.5 * j * beta / (big_r ** 2 * (p.body_mass + 1.5 * j / big_r ** 2))
    u_ss = v_b - 2.0 * p.coulomb_friction * big_r / (math.sqrt(3.0) * j * beta)
    plant = RigidBodyPlant(p, (1.0, 2.0, th0))
    for k in range(1, 2001):
        plant.step(volts, 0.01)
        u = first_order(0.0, u_ss, rate, 0.01 * k)[0]
        expect = (u * math.cos(th0), u * math.sin(th0), 0.0)
        assert plant.body_velocity() == pytest.approx(expect, abs=1e-9)
    assert plant.contact_mode() == ((False,) * 3, (True, False, False))
    assert u == pytest.approx(u_ss, rel=1e-2)  # 20 s is about five time constants
    assert plant.wheel_speeds() == pytest.approx([s * u / big_r for s in S0], abs=1e-9)


def test_pure_spin_reaches_the_predicted_yaw_rate():
    # Equal voltages U_0: by symmetry nu = (0, 0, r), omega_i = L r / R, c(nu) = 0.
    # The r row: (I_c + 3 L^2 J / R^2) r' = L sum tau_i / R
    # = (3 L / R) [J alpha U_0 - J beta L r / R - tau_c]: first order with
    #   rate = 3 J beta L^2 / (R^2 (I_c + 3 L^2 J / R^2)),
    #   r_ss = R (alpha U_0 - tau_c / J) / (beta L).
    p = PlatformParams()
    alpha, beta = p.free_wheel_alpha_beta()
    j, big_r, big_l = p.wheel_inertia, p.geometry.R, p.geometry.L
    u0 = 10.0
    m_theta = p.yaw_inertia + 3.0 * big_l ** 2 * j / big_r ** 2
    rate = 3.0 * j * beta * big_l ** 2 / (big_r ** 2 * m_theta)
    r_ss = big_r * (alpha * u0 - p.coulomb_friction / j) / (beta * big_l)
    plant = RigidBodyPlant(p, (0.5, 0.5, 0.0))
    for k in range(1, 2001):
        plant.step((u0, u0, u0), 0.01)
        r = first_order(0.0, r_ss, rate, 0.01 * k)[0]
        assert plant.body_velocity() == pytest.approx((0.0, 0.0, r), abs=1e-9)
    assert r == pytest.approx(r_ss, rel=2e-3)  # 20 s is about 6.7 time constants
    assert plant.pose()[:2] == pytest.approx((0.5, 0.5), abs=1e-9)
    assert plant.wheel_speeds() == pytest.approx([big_l * r / big_r] * 3, abs=1e-9)


def test_steady_circle_needs_the_centripetal_traction():
    # A constant body twist nu = (u, v, r) is a circle: the world velocity of
    # the centre of mass v_com = (u - r rho_y, v + r rho_x) (body frame) turns at
    # the rate r, so the floor must supply F_net = m r z x v_com and, the spin
    # being steady, the torque about the origin rho x F_net (none about the
    # centre of mass). The wheels share it as F = P(0)^-T (F_net, torque), and
    # each drive then needs 0 = J (alpha U_i - beta omega_i) - tau_c sigma_i - R F_i
    # with omega = P(0) nu / R. Held, those voltages lead from rest to that twist.
    p = PlatformParams(com_offset=(0.03, -0.02), friction_coefficient=INF)
    alpha, beta = p.free_wheel_alpha_beta()
    j, big_r, m = p.wheel_inertia, p.geometry.R, p.body_mass
    (rx, ry), nu = p.com_offset, np.array([0.3, 0.1, 0.8])
    v_com = (nu[0] - nu[2] * ry, nu[1] + nu[2] * rx)
    f_net = m * nu[2] * np.array([-v_com[1], v_com[0]])
    wrench = np.array([f_net[0], f_net[1], rx * f_net[1] - ry * f_net[0]])
    p0 = p_matrix(0.0, p.geometry.L)
    traction = np.linalg.solve(p0.T, wrench)
    w = p0 @ nu / big_r
    volts = (j * beta * w + p.coulomb_friction * np.sign(w) + big_r * traction) / (j * alpha)
    assert np.max(np.abs(big_r * traction / (j * alpha))) > 1.0  # the centripetal part: volts
    plant = RigidBodyPlant(p, (0.0, 0.0, 0.0))
    for _ in range(500):
        plant.step(volts, 0.1)
    th = plant.pose()[2]
    xd, yd, r = plant.body_velocity()
    body = (math.cos(th) * xd + math.sin(th) * yd, -math.sin(th) * xd + math.cos(th) * yd, r)
    assert body == pytest.approx(nu, abs=1e-5)


def test_one_wheel_pushes_all_three_and_the_body():
    # From rest, torque tau_1 = N k_t U / R_a on wheel 1 only. With the body
    # twist eliminated (nu = R P(0)^-1 omega), M_w omega' = tau with
    # M_w = J I + R^2 P(0)^-T diag(m, m, I_c) P(0)^-1: the body's inertia
    # couples the wheels, so omega'(0) = M_w^-1 (tau_1, 0, 0) has three nonzero entries.
    p = PlatformParams(coulomb_friction=0.0)
    g = p.geometry
    p_inv = p_inverse(0.0, g.L)
    m_w = (p.wheel_inertia * np.eye(3)
           + g.R ** 2 * p_inv.T @ np.diag([p.body_mass, p.body_mass, p.yaw_inertia]) @ p_inv)
    volts = (12.0, 0.0, 0.0)
    tau = np.array([p.gear_ratio * p.torque_constant * volts[0] / p.armature_resistance, 0, 0])
    w_dot = np.linalg.solve(m_w, tau)
    assert np.all(np.abs(w_dot) > 0.05 * abs(w_dot[0]))
    plant = RigidBodyPlant(p)
    h = 1e-6
    plant.step(volts, h)
    # omega(h) = omega'(0) h (1 + O(beta h)).
    assert plant.wheel_speeds() / h == pytest.approx(w_dot, rel=1e-5)
    plant.step(volts, 1.0)
    w = plant.wheel_speeds()
    assert np.all(np.abs(w) > 0.05 * abs(w[0])) and np.all(np.sign(w) == np.sign(w_dot))
    body = plant.body_velocity()
    assert body == pytest.approx(p_inverse(plant.pose()[2], g.L) @ (g.R * w), abs=1e-12)
    assert math.hypot(body[0], body[1]) > 0.01 and np.linalg.norm(plant.pose()[:2]) > 0.005


def odometry_run(p, schedule, dt):
    """Step the plant and dead-reckon its wheel angles each step: (plant, odometry pose)."""
    plant = RigidBodyPlant(p, (0.2, 0.1, 0.3))
    odo = DeadReckoning(p.geometry, (0.2, 0.1, 0.3))
    odo.update(plant.wheel_angles(), 0.0)
    slipped = False
    for volts, steps in schedule:
        for _ in range(steps):
            plant.step(volts, dt)
            odo.update(plant.wheel_angles(), plant.t)
            slipped |= any(plant.contact_mode()[0])
    return plant, odo.pose, slipped


def test_slip_parts_encoders_from_body_and_no_slip_keeps_them_together():
    # Translation along the body x axis (U_1 = 0, U_3 = -U_2): the low mu cannot
    # carry the 24 V step, the wheels spin up faster than the body follows, so
    # the travel dead-reckoned from the encoders exceeds the body's.
    p = PlatformParams(friction_coefficient=0.05)
    s = 24.0 / S0[2]
    plant, odo_pose, slipped = odometry_run(p, [([s * v for v in S0], 100)], 0.01)
    assert slipped
    start = np.array((0.2, 0.1))
    body_travel = np.linalg.norm(plant.pose()[:2] - start)
    odo_travel = np.linalg.norm(odo_pose[:2] - start)
    assert body_travel > 0.01 and odo_travel > 1.2 * body_travel
    # With mu = inf (and stiction stops along the way: the grip constraints stay exact
    # through them) the pose is the dead reckoning of the wheel angles, to rounding,
    # when the odometry samples every substep.
    p = PlatformParams(friction_coefficient=INF)
    schedule = [((9.0, -4.0, 2.0), 800), ((0.0, 0.0, 0.0), 600), ((-5.0, 7.0, 3.0), 600)]
    plant, odo_pose, slipped = odometry_run(p, schedule, 1e-3)
    assert not slipped
    assert np.linalg.norm(plant.pose()[:2] - (0.2, 0.1)) > 0.05
    assert plant.pose() == pytest.approx(odo_pose, abs=1e-9)
    # The same run in 10 ms steps: the pose does not depend on the step size
    # beyond the substep (the body twist follows the wheels exactly).
    plant_10, _, _ = odometry_run(p, [(v, n // 10) for v, n in schedule], 0.01)
    assert plant_10.pose() == pytest.approx(plant.pose(), abs=1e-9)


def test_normal_loads_carry_weight_and_moment():
    p = PlatformParams(com_offset=(0.05, -0.03))
    loads = np.array(p.normal_loads())
    angles = 2.0 * math.pi * np.arange(3) / 3.0
    contacts = p.geometry.L * np.column_stack([np.cos(angles), np.sin(angles)])
    assert loads.sum() == pytest.approx(p.body_mass * GRAVITY)
    assert loads @ contacts == pytest.approx(p.body_mass * GRAVITY * np.array(p.com_offset))
    assert PlatformParams().normal_loads() == pytest.approx([p.body_mass * GRAVITY / 3.0] * 3)


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"body_mass": 0.0}, "body_mass"),
    ({"yaw_inertia": -1.0}, "yaw_inertia"),
    ({"friction_coefficient": 0.0}, "friction_coefficient"),
    ({"friction_coefficient": math.nan}, "friction_coefficient"),
    ({"friction_coefficient": "grippy"}, "friction_coefficient"),
    ({"armature_inductance": -1e-3}, "armature_inductance"),
    ({"coulomb_friction": math.inf}, "coulomb_friction"),
    ({"wheel_spread": (1.0, 0.0, 1.0)}, "wheel_spread"),
])
def test_bad_platform_parameters_are_named(kwargs, name):
    with pytest.raises(ParameterError) as err:
        PlatformParams(**kwargs)
    assert err.value.name == name


def test_bad_plant_arguments_are_named():
    assert PlatformParams(friction_coefficient=INF).friction_coefficient == INF
    cases = [
        (lambda: RigidBodyPlant(PlatformParams(com_offset=(-0.2, 0.0))), "com_offset"),
        (lambda: RigidBodyPlant("platform"), "params"),
        (lambda: RigidBodyPlant(PlatformParams(), max_substep=0.0), "max_substep"),
        (lambda: RigidBodyPlant(PlatformParams(), (0.0, math.nan, 0.0)), "pose[1]"),
        (lambda: RigidBodyPlant(PlatformParams()).step((1.0, 2.0), 0.01), "volts"),
        (lambda: RigidBodyPlant(PlatformParams()).step((1.0, math.inf, 0.0), 0.01), "volts"),
        (lambda: RigidBodyPlant(PlatformParams()).step((1.0, 2.0, 3.0), -0.01), "dt"),
        (lambda: RigidBodyPlant(PlatformParams()).step((1.0, 2.0, 3.0), math.nan), "dt"),
        (lambda: RigidBodyPlant(PlatformParams()).energy_ledger(), "energy_ledger"),
    ]
    for make, name in cases:
        with pytest.raises(ParameterError) as err:
            make()
        assert err.value.name == name


def test_plant_kinematics_match_the_project_convention():
    # With no slip the body velocity is P(theta)^-1 R omega (kinematics.py's Eq. 2).
    p = PlatformParams(friction_coefficient=INF)
    plant = RigidBodyPlant(p, (0.0, 0.0, 1.1))
    plant.step((4.0, -2.0, 7.0), 0.5)
    th = plant.pose()[2]
    body = plant.body_velocity()
    assert p_matrix(th, p.geometry.L) @ body == pytest.approx(
        p.geometry.R * plant.wheel_speeds(), abs=1e-12)
    state = plant.state()
    assert (state.x, state.y, state.theta) == tuple(plant.pose())
    assert (state.q1, state.q2, state.q3) == tuple(plant.wheel_angles())
