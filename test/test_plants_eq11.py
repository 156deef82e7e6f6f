"""The Eq. 11 plant: closed-form wheel response, friction modes, pose, and the one-class seam.

Closed forms used below (constant U over the run, from rest unless said):
``omega(t) = w_ss + (omega0 - w_ss) exp(-beta t)`` with ``w_ss = (alpha U - f) / beta``,
and ``q(t) = w_ss t + (omega0 - w_ss) (1 - exp(-beta t)) / beta``.
"""

import math
import sys

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry, body_from_wheel_speeds
from omni_polar_control.core.types import ControlOutput, LimitFlags
from omni_polar_control.plants.base import Plant, PlantKind, PlantState
from omni_polar_control.plants.eq11 import Eq11Config, Eq11Plant, Friction
from omni_polar_control.plants.factory import make_plant, parse_plant_kind
from omni_polar_control.plants.motor import (
    MotorParams,
    ParamSchedule,
    steady_speed,
    wheel_acceleration,
)
from omni_polar_control.sim import simulate as simulate_module
from omni_polar_control.sim.options import SimOptions, make_sim_plant
from omni_polar_control.sim.scenarios import SCENARIOS, scenario_from_curve
from omni_polar_hw.backends.sim import SimBackend, SimConfig
from omni_polar_hw.outputs import OutputStage

G = Geometry()
A, B = 0.4, 0.4


def run(plant, volts, seconds, dt=0.01):
    for _ in range(round(seconds / dt)):
        plant.step(volts, dt)
    return plant


def test_steady_speed_is_alpha_u_minus_f_over_beta():
    # After 40 s = 16 time constants (1/beta = 2.5 s) exp(-16) = 1.1e-7 of the step is left.
    u = (12.0, -6.0, 3.0)
    for friction in Friction:
        p = run(Eq11Plant(Eq11Config(f=(0.3, 0.3, 0.3), friction=friction)), u, 40.0)
        if friction is Friction.CONSTANT:
            expect = steady_speed(u, A, B, 0.3)  # (0.4 U - 0.3) / 0.4: 11.25, -6.75, 2.25
        else:  # against the motion: -6 V runs at (0.4 * -6 + 0.3) / 0.4 = -5.25
            expect = (A * np.array(u) - 0.3 * np.sign(u)) / B
        np.testing.assert_allclose(p.wheel_speeds(), expect, rtol=2e-7)


def test_first_order_step_response_is_exp_minus_beta_t():
    # Constant f = 0: omega(t) / w_ss = 1 - exp(-beta t) at every step, to rounding.
    u = np.array([5.0, -3.0, 2.0])
    p = Eq11Plant(Eq11Config(substep_s=0.01))
    ws = A * u / B
    for k in range(1, 301):
        p.step(u, 0.01)
        t = 0.01 * k
        np.testing.assert_allclose(p.wheel_speeds(), ws * (1 - math.exp(-B * t)), rtol=1e-12)
        np.testing.assert_allclose(p.wheel_angles(), ws * t - ws * (1 - math.exp(-B * t)) / B,
                                   rtol=1e-11)
    assert p.t == pytest.approx(3.0, abs=1e-12)
    # From a spinning wheel with U = 0: omega = omega0 exp(-beta t).
    w0 = p.wheel_speeds()
    run(p, (0.0, 0.0, 0.0), 1.0)
    np.testing.assert_allclose(p.wheel_speeds(), w0 * math.exp(-B * 1.0), rtol=1e-12)


def test_constant_f_mode_is_eq11_exactly():
    # ZOH voltages that change every period, f of either sign (what a random disturbance
    # sets): each period is the exact solution of omega' = alpha U - beta omega - f.
    rng = np.random.default_rng(4)
    p = Eq11Plant(Eq11Config(f=(0.3, -0.2, 0.0), substep_s=0.004))
    f = np.array([0.3, -0.2, 0.0])
    w = np.zeros(3)
    q = np.zeros(3)
    e = math.exp(-B * 0.01)
    for _ in range(200):
        u = rng.uniform(-12, 12, 3)
        ws = (A * u - f) / B
        q = q + ws * 0.01 + (w - ws) * (1 - e) / B
        w = ws + (w - ws) * e
        p.step(u, 0.01)  # three substeps of 3.33 ms: the same exact solution
    np.testing.assert_allclose(p.wheel_speeds(), w, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(p.wheel_angles(), q, rtol=1e-10, atol=1e-12)
    # And the rate is Eq. 11's: a forward difference over h = 1 us matches
    # wheel_acceleration to a relative h beta / 2 = 2e-7 (plus ~1e-9 rad/s^2 of rounding).
    u = np.array([6.0, -4.0, 1.0])
    w_mid = p.wheel_speeds()
    p.step(u, 1e-6)
    w_hi = p.wheel_speeds()
    p.reset((0, 0, 0))
    p.step(u, 1e-6)  # and from rest
    w_rest = p.wheel_speeds()
    np.testing.assert_allclose((w_hi - w_mid) / 1e-6, wheel_acceleration(w_mid, u, A, B, f),
                               rtol=1e-5)
    np.testing.assert_allclose(w_rest / 1e-6, wheel_acceleration(0.0, u, A, B, f), rtol=1e-5)
    # Constant f is not friction: at U = 0 a resting wheel runs backwards, -f/beta at most.
    p = run(Eq11Plant(Eq11Config(f=(0.3, 0.3, 0.3))), (0.0, 0.0, 0.0), 1.0)
    np.testing.assert_allclose(p.wheel_speeds(), -0.3 / B * (1 - math.exp(-B)), rtol=1e-12)
    # beta = 0: a double integrator, omega = (alpha U - f) t.
    p = run(Eq11Plant(Eq11Config(motor=MotorParams(0.4, 0.0))), (2.0, 0.0, -1.0), 1.0)
    np.testing.assert_allclose(p.wheel_speeds(), [0.8, 0.0, -0.4], rtol=1e-12)
    np.testing.assert_allclose(p.wheel_angles(), [0.4, 0.0, -0.2], rtol=1e-12)


def test_stiction_holds_a_wheel_at_rest_while_alpha_u_is_within_f():
    cfg = Eq11Config(f=(0.2, 0.2, 0.2), friction=Friction.COULOMB)
    # alpha U = 0.1, -0.2 (= f exactly in binary, 0.4 * 0.5: still held), 0.
    p = run(Eq11Plant(cfg), (0.25, -0.5, 0.0), 2.0)
    assert np.all(p.wheel_speeds() == 0.0) and np.all(p.wheel_angles() == 0.0)
    np.testing.assert_array_equal(p.pose(), [0.0, 0.0, 0.0])
    # Just above f it breaks away, towards U.
    p = run(Eq11Plant(cfg), (0.51, -0.51, 0.0), 1.0)
    assert p.wheel_speeds()[0] > 0 > p.wheel_speeds()[1] and p.wheel_speeds()[2] == 0.0


def test_coulomb_friction_stops_a_wheel_exactly_and_never_reverses_it():
    # Spinning at w0 with U = 0: omega' = -beta omega - f until it stops, at
    # s* = ln(1 + beta w0 / f) / beta, after q* = (w0 - f s*) / beta; then it stays.
    w0, f = 2.0, 0.3
    cfg = Eq11Config(f=(f, f, f), friction=Friction.COULOMB, substep_s=0.01)
    p = Eq11Plant(cfg)
    u_run = (w0 * B + f) / A  # the steady state of that speed
    run(p, (u_run, u_run, u_run), 60.0)
    w_start, q_start = p.wheel_speeds()[0], p.wheel_angles()[0]
    assert w_start == pytest.approx(w0, rel=1e-9)
    s_star = math.log1p(B * w_start / f) / B  # 2.48 s: inside a 10 ms period
    q_star = (w_start - f * s_star) / B
    run(p, (0.0, 0.0, 0.0), 5.0)
    np.testing.assert_array_equal(p.wheel_speeds(), [0.0, 0.0, 0.0])
    assert p.wheel_angles()[0] - q_start == pytest.approx(q_star, rel=1e-9)
    run(p, (0.0, 0.0, 0.0), 5.0)  # stays stopped
    assert p.wheel_angles()[0] - q_start == pytest.approx(q_star, rel=1e-9)


def test_pose_follows_eq2():
    cfg = Eq11Config(substep_s=0.01)
    # Equal voltages: turn on the spot, theta = R/(3L) (q1 + q2 + q3), x = y = 0.
    p = run(Eq11Plant(cfg), (6.0, 6.0, 6.0), 2.0)
    assert p.pose()[2] == pytest.approx(G.R / (3 * G.L) * float(np.sum(p.wheel_angles())),
                                        rel=1e-12)
    assert np.max(np.abs(p.pose()[:2])) < 1e-14
    # Any motion: the body velocity is P(theta)^-1 R omega (Eq. 2).
    p = run(Eq11Plant(cfg, (0.1, -0.2, 0.3)), (7.0, -2.0, 4.0), 1.3)
    np.testing.assert_allclose(p.body_velocity(),
                               body_from_wheel_speeds(p.pose()[2], p.wheel_speeds(), G),
                               rtol=1e-12, atol=1e-15)
    # Slip: half the rim speed reaches the ground on every wheel, the encoders see it all.
    slipping = run(Eq11Plant(Eq11Config(slip=(0.5, 0.5, 0.5))), (0.0, -5.0, 5.0), 1.0)
    full = run(Eq11Plant(Eq11Config()), (0.0, -5.0, 5.0), 1.0)
    assert slipping.pose()[0] == pytest.approx(0.5 * full.pose()[0], rel=1e-12)
    np.testing.assert_array_equal(slipping.wheel_angles(), full.wheel_angles())


def test_one_substep_per_period_converges():
    # Time-varying voltages, 10 ms periods: one substep (Gauss on the exact twist) is
    # within 1e-10 m of 64 substeps.
    def final(substep):
        p = Eq11Plant(Eq11Config(f=(0.3, 0.3, 0.3), substep_s=substep), (0.3, 0.0, 0.0))
        for k in range(500):
            t = 0.01 * k
            p.step((10 * math.sin(t), 12 * math.cos(0.7 * t), -8.0), 0.01)
        return p.pose()

    assert np.max(np.abs(final(0.01) - final(0.01 / 64))) < 1e-10


def test_schedule_edge_falls_on_its_step():
    # alpha doubles for 3 <= t < 4 s; 1 kHz steps: the clock is k dt, not a running sum,
    # so the switch happens after exactly 3000 steps.
    sched = ParamSchedule(MotorParams(0.4, 0.4), [(3.0, 4.0, MotorParams(0.8, 0.4))])
    p = Eq11Plant(Eq11Config(motor=sched))
    for _ in range(3000):
        p.step((1.0, 1.0, 1.0), 0.001)
    assert p.t == 3.0 and p.params_at(p.t) == (0.8, 0.4)
    w = p.wheel_speeds()[0]
    p.step((1.0, 1.0, 1.0), 0.001)
    ws = 0.8 / 0.4
    e = math.exp(-0.4e-3)
    assert p.wheel_speeds()[0] == pytest.approx(ws + (w - ws) * e, rel=1e-12)


def test_accel_noise_is_seeded():
    def speeds(seed, noise=0.5):
        return run(Eq11Plant(Eq11Config(accel_noise=noise), seed=seed), (1.0, 1.0, 1.0),
                   0.5).wheel_speeds()

    np.testing.assert_array_equal(speeds(3), speeds(3))
    assert np.all(speeds(3) != speeds(4))
    quiet = speeds(3, noise=0.0)
    assert np.all(quiet == quiet[0])  # no noise: three equal drives stay equal


def test_state_matches_the_interface_and_reset():
    p = run(Eq11Plant(Eq11Config(), (1.0, 2.0, 0.5)), (3.0, -1.0, 2.0), 0.3)
    s = p.state()
    assert isinstance(s, PlantState) and isinstance(p, Plant)
    assert s.t == p.t
    np.testing.assert_array_equal((s.x, s.y, s.theta), p.pose())
    np.testing.assert_array_equal((s.q1, s.q2, s.q3), p.wheel_angles())
    np.testing.assert_array_equal((s.w1, s.w2, s.w3), p.wheel_speeds())
    p.reset((0.0, 0.0, 1.0), t=5.0)
    assert p.state() == PlantState(5.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


def test_bad_parameters_are_named():
    with pytest.raises(ParameterError, match="f must be >= 0"):
        Eq11Config(f=(-0.1, 0.3, 0.3), friction=Friction.COULOMB)
    with pytest.raises(ParameterError, match=r"slip\[2\]"):
        Eq11Config(slip=(0.0, 0.0, 1.0))
    with pytest.raises(ParameterError, match="substep_s"):
        Eq11Config(substep_s=0.0)
    with pytest.raises(ParameterError, match="dt"):
        Eq11Plant().step((0, 0, 0), -0.01)


def test_factory_builds_by_kind_and_names_a_missing_plant(monkeypatch):
    assert type(make_plant(PlantKind.EQ11)) is Eq11Plant
    assert type(make_plant("eq11")) is Eq11Plant
    assert parse_plant_kind("Rigid_Body") is PlantKind.RIGID_BODY
    with pytest.raises(ParameterError, match="plant must be one of eq11, rigid_body, mujoco"):
        make_plant("ode")
    # A module that cannot be imported (None in sys.modules makes the import fail).
    monkeypatch.setitem(sys.modules, "omni_polar_control.plants.rigid_body", None)
    with pytest.raises(ParameterError, match="plant is not available.*rigid_body"):
        make_plant(PlantKind.RIGID_BODY)


def test_scenario_plant_kind_wins_over_the_options(monkeypatch):
    sc = SCENARIOS["ellipse-robot"]
    assert all(s.plant_kind is None for s in SCENARIOS.values())
    assert make_sim_plant(sc, SimOptions(), G, (0, 0, 0)).kind is PlantKind.EQ11
    monkeypatch.setitem(sys.modules, "omni_polar_control.plants.rigid_body", None)
    with pytest.raises(ParameterError, match="rigid_body"):  # the scenario's choice was used
        make_sim_plant(sc.with_changes(plant_kind=PlantKind.RIGID_BODY), SimOptions(), G,
                       (0, 0, 0))
    with pytest.raises(ParameterError, match="slip_fraction"):
        make_sim_plant(sc, SimOptions(plant_kind=PlantKind.RIGID_BODY, slip_fraction=0.1), G,
                       (0, 0, 0))
    with pytest.raises(ParameterError, match="plant_kind"):
        sc.with_changes(plant_kind="eq11")


class _Scripted:
    """Voltages from a table, one row per period."""

    def __init__(self, volts):
        self.volts = volts
        self.k = 0

    def reset(self, measurement):
        self.k = 0

    def step(self, measurement, reference, dt):
        u = self.volts[self.k]
        self.k += 1
        z = np.zeros(3)
        return ControlOutput(np.array(u), z, z, z, {}, LimitFlags.NONE, 1.0)


def test_simulator_and_sim_backend_run_the_same_plant(monkeypatch):
    # Both build an Eq11Plant; with the same parameters, start and voltages they agree
    # to the bit. Period 1/128 s (exact in binary, so the backend's clock differences are
    # exactly the simulator's dt); voltages that the 14-bit DAC represents exactly.
    dt, n = 1.0 / 128.0, 256
    stage = OutputStage()
    rng = np.random.default_rng(7)
    volts = [stage.decode(stage.encode(rng.uniform(-12, 12, 3))).tolist() for _ in range(n)]

    made = []

    def spy(*args):
        made.append(make_sim_plant(*args))
        return made[-1]

    monkeypatch.setattr(simulate_module, "make_sim_plant", spy)
    sc = scenario_from_curve("0.3", omega=0.2, rate_hz=128.0, duration_s=n * dt,
                             settle_time_s=0.0, voltage_limit=None, initial_pose=[0.3, 0, 0])
    from omni_polar_control.core.controllers import ControllerConfig, Preset

    res = simulate_module.simulate(sc, None, ControllerConfig.preset(Preset.PAPER),
                                   SimOptions(substep_s=0.01), controller=_Scripted(volts))
    sim_plant = made[0].plant

    clock = [0.0]
    backend = SimBackend(SimConfig(f=(0.3, 0.3, 0.3), coulomb_friction=False, substep_s=0.01,
                                   geometry=ControllerConfig.preset(Preset.PAPER).geometry,
                                   initial_pose=(0.3, 0.0, 0.0)), stage,
                         clock=lambda: clock[0])
    backend.open()
    omega = []
    for k in range(n):
        clock[0] = k * dt
        backend.idle()  # advances to k dt with U_{k-1} (a write acts from the next advance)
        omega.append(backend.omega)  # the state at the start of period k, as the log has it
        backend.write_outputs(stage.encode(volts[k]))  # U_k from k dt on
    clock[0] = n * dt
    backend.read_counts()

    assert type(sim_plant) is Eq11Plant and type(backend.plant) is Eq11Plant
    np.testing.assert_array_equal(res.omega, np.array(omega))
    np.testing.assert_array_equal(sim_plant.wheel_angles(), backend.angle)
    np.testing.assert_array_equal(sim_plant.pose(), backend.pose)
    assert np.max(np.abs(backend.angle)) > 0.5  # the wheels did turn
