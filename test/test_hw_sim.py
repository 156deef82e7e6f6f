"""The sim backend: Eq. 11 plant, Eq. 2 pose, quantised encoders, real-time stepping."""

import math

import numpy as np
import pytest

from omni_polar_control.core.kinematics import Geometry, wheel_speeds_from_body
from omni_polar_control.plants.motor import MotorParams
from omni_polar_hw.backends.base import Backend
from omni_polar_hw.backends.sim import SimBackend, SimConfig
from omni_polar_hw.encoders import EncoderConfig
from omni_polar_hw.outputs import OutputStage

STAGE = OutputStage()


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def run(cfg, volts, seconds, dt=0.01):
    clk = FakeClock()
    sim = SimBackend(cfg, STAGE, clock=clk)
    sim.open()
    sim.write_outputs(STAGE.encode(volts))
    for _ in range(round(seconds / dt)):
        clk.t += dt
        raw = sim.read_counts()
    return sim, raw


@pytest.mark.parametrize("phase", [0.5, 0.0])
def test_wheel_follows_eq11_and_counts_are_quantised(phase):
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False, encoder_phase=phase)
    sim, raw = run(cfg, [12.0, -6.0, 0.0], 2.0)
    a, b, t = 0.4, 0.4, 2.0
    # omega(t) = (a U / b)(1 - e^{-bt}); angle = ws t - ws (1 - e^{-bt}) / b; the wheel
    # starts `phase` of a count past an edge, so the reading is floor(angle / c + phase).
    for i, u in enumerate([12.0, -6.0, 0.0]):
        ws = a * u / b
        assert sim.omega[i] == pytest.approx(ws * (1 - math.exp(-b * t)), rel=1e-9, abs=1e-12)
        ang = ws * t - ws * (1 - math.exp(-b * t)) / b
        expect = math.floor(ang / (2 * math.pi / 24000) + phase) % (1 << 32)
        assert raw[i] == expect


def test_equal_voltages_turn_on_the_spot():
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    sim, _ = run(cfg, [6.0, 6.0, 6.0], 1.0)
    x, y, th = sim.true_pose()
    # theta' = R omega / L (third row of P^-1 is 1/(3L) on each wheel); x, y stay 0.
    g = Geometry()
    expect = g.R / g.L * float(np.sum(sim.angle)) / 3.0
    assert th == pytest.approx(expect, rel=1e-9)
    assert abs(x) < 1e-12 and abs(y) < 1e-12


def test_straight_line_from_inverse_kinematics():
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    g = Geometry()
    omega = wheel_speeds_from_body(0.0, [0.2, 0.0, 0.0], g)  # 0.2 m/s along x
    volts = omega * 0.4 / 0.4  # steady state: U = (beta / alpha) omega
    sim, _ = run(cfg, volts, 3.0)
    x, y, th = sim.true_pose()
    assert x > 0.2 and abs(y) < 1e-3 and abs(th) < 1e-3


def test_coulomb_friction_holds_small_voltages():
    # alpha U = 0.4 * 0.5 = 0.2 < f = 0.3: the wheel does not start.
    sim, raw = run(SimConfig(), [0.5, -0.5, 0.0], 1.0)
    assert raw == (0, 0, 0) and np.all(sim.omega == 0)
    # 12 V: speeds settle at (alpha U - f) / beta = 11.25 rad/s, not reversed by friction.
    sim, _ = run(SimConfig(), [12.0, 0.0, 0.0], 20.0)
    assert sim.omega[0] == pytest.approx(11.25, rel=1e-3)
    sim.write_outputs(STAGE.zero())
    for _ in range(2000):
        sim.clock.t += 0.01
        sim.read_counts()
    assert sim.omega[0] == 0.0  # stopped, did not go backwards


def test_stall_is_capped():
    clk = FakeClock()
    sim = SimBackend(SimConfig(max_step_s=0.05, drive_watchdog_s=0.0), STAGE, clock=clk)
    sim.open()
    clk.t = 1.0
    sim.read_counts()
    assert sim.t == pytest.approx(0.05) and sim.lagged_s == pytest.approx(0.95)


def test_a_stopped_process_lets_the_drives_watchdog_cut_them_and_the_robot_coasts():
    cfg = SimConfig(max_step_s=0.05, drive_watchdog_s=0.25)
    sim, _ = run(cfg, [6.0, -6.0, 0.0], 2.0)
    hand, _ = run(cfg, [6.0, -6.0, 0.0], 2.0)
    clk = sim.clock
    # A stall shorter than the watchdog (0.2 s): 0.05 s driven, 0.15 s lost, 6 V held.
    t0 = sim.t
    clk.t += 0.2
    sim.read_counts()
    assert sim.t == pytest.approx(t0 + 0.05) and sim.lagged_s == pytest.approx(0.15)
    assert np.any(sim.u)
    # Stopped 3 s: 0.05 s driven, then 0 V from the watchdog's 0.25 s on: 2.75 s coasted,
    # the time between (0.2 s) lost as a stall's, and 0 V held until the next write.
    t0, lag0, moving = sim.t, sim.lagged_s, sim.omega[:2].copy()
    clk.t += 3.0
    sim.read_counts()
    assert sim.t == pytest.approx(t0 + 0.05 + 2.75)
    assert sim.lagged_s == pytest.approx(lag0 + 0.2) and not np.any(sim.u)
    # The same by hand, read every 10 ms: 0.1 s at 6 V (the stall's 0.05 s and the
    # stop's), 0 V written, 2.75 s more. The wheels end at its speeds, slowed down.
    for _ in range(10):
        hand.clock.t += 0.01
        hand.read_counts()
    hand.write_outputs(STAGE.encode([0.0, 0.0, 0.0]))
    for _ in range(275):
        hand.clock.t += 0.01
        hand.read_counts()
    assert np.allclose(sim.omega, hand.omega, rtol=1e-6, atol=1e-9)
    assert np.all(np.abs(sim.omega[:2]) < 0.2 * np.abs(moving))


def test_schedule_changes_alpha():
    base = SimConfig(f=(0, 0, 0), coulomb_friction=False)
    jump = SimConfig(f=(0, 0, 0), coulomb_friction=False, schedule=((0.0, 10.0, 0.8, 0.4),))
    s1, _ = run(base, [4.0, 0, 0], 0.5)
    s2, _ = run(jump, [4.0, 0, 0], 0.5)
    assert s2.omega[0] == pytest.approx(2 * s1.omega[0])
    assert isinstance(jump.motor, MotorParams)


def test_sign_and_dac_resolution():
    cfg = SimConfig(f=(0, 0, 0), coulomb_friction=False,
                    encoder=EncoderConfig(signs=(-1, 1, 1)))
    sim, raw = run(cfg, [3.0, 1e-4, 0.0], 0.5)
    assert raw[0] > 1 << 31  # a positive wheel reads as counting down on a reversed chip
    # 1e-4 V is below one DAC step (24 V / 8192 = 2.9 mV): it applies exactly 0 V.
    assert sim.u[1] == 0.0 and raw[1] == 0


def test_slip_moves_less():
    g = Geometry()
    omega = wheel_speeds_from_body(0.0, [0.2, 0.0, 0.0], g)
    s0, _ = run(SimConfig(f=(0, 0, 0), coulomb_friction=False), omega, 1.0)
    s1, _ = run(SimConfig(f=(0, 0, 0), coulomb_friction=False, slip=(0.5, 0.5, 0.5)), omega, 1.0)
    assert s1.true_pose()[0] == pytest.approx(0.5 * s0.true_pose()[0], rel=1e-6)


def test_sim_plant_parameter_chooses_the_plant(monkeypatch):
    import sys

    from omni_polar_control.core.errors import ParameterError
    from omni_polar_control.plants.base import PlantKind
    from omni_polar_control.plants.eq11 import Eq11Plant
    from omni_polar_hw.backends.base import BackendError
    from omni_polar_hw.node_config import PARAMETERS, build, make_backend

    row = next(p for p in PARAMETERS if p.name == "sim.plant")
    # The product's plant is the default (the shipped sim.yaml does not restate it).
    assert row.default == "rigid_body" and row.choices == ("eq11", "rigid_body", "mujoco")
    assert build({}).sim.plant_kind is PlantKind.RIGID_BODY
    cfg = build({"sim.plant": "eq11"})
    assert cfg.sim.plant_kind is PlantKind.EQ11 and cfg.sim.platform is None
    sim = make_backend(cfg)
    sim.open()
    assert type(sim.plant) is Eq11Plant
    # The physical plants get the robot description's platform, with the plant-truth geometry.
    cfg = build({"sim.plant": "rigid_body", "sim.wheel_base": 0.25,
                 "robot.body_mass_kg": 9.0})
    assert cfg.sim.plant_kind is PlantKind.RIGID_BODY
    assert cfg.sim.platform.geometry.L == 0.25 and cfg.sim.platform.body_mass == 9.0
    with pytest.raises(ParameterError, match="sim.plant"):
        build({"sim.plant": "ode"})
    with pytest.raises(ParameterError, match="sim.f"):  # Coulomb friction is >= 0
        build({"sim.f": [-0.1, 0.3, 0.3], "sim.plant": "eq11"})
    # A plant that cannot be built fails the open (the node reports it), not the build.
    monkeypatch.setitem(sys.modules, "omni_polar_control.plants.rigid_body", None)
    sim = make_backend(cfg)
    with pytest.raises(BackendError, match="rigid_body"):
        sim.open()


def test_idle_moves_the_integration_off_the_read_and_changes_nothing():
    # The hardware node calls idle() between an answer and the next read. Splitting the
    # held-voltage integration at another instant is the same ZOH physics: the counts of
    # a run with idle calls at 0.75 of each period equal those of one without, and the
    # plant is already at the idle instant before the read that follows.
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    runs = []
    for with_idle in (False, True):
        clk = FakeClock()
        sim = SimBackend(cfg, STAGE, clock=clk)
        assert type(sim).idle is not Backend.idle  # the hardware node calls it
        sim.open()
        raws = []
        for k in range(200):
            clk.t = k * 0.01
            raws.append(sim.read_counts())
            pose = sim.true_pose()  # of the read instant
            clk.t += 0.002
            sim.write_outputs(STAGE.encode([6.0 * math.sin(k / 20), 3.0, -4.0]))
            if with_idle:
                clk.t = k * 0.01 + 0.0075
                sim.idle()
                assert sim.t == pytest.approx(clk.t, abs=1e-12)
        runs.append((raws, pose))
    assert runs[0][0] == runs[1][0]
    assert np.allclose(runs[0][1], runs[1][1], atol=1e-9)


def test_a_write_acts_from_its_instant_and_the_plant_moves_at_the_next_read():
    # The write only notes its voltage and instant (it is on the answer's path); the
    # next read integrates the voltage before it up to that instant, then the new one.
    # Expected: the same plant stepped by hand, 3 ms at 0 V then 7 ms at the new volts.
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    clk = FakeClock()
    sim = SimBackend(cfg, STAGE, clock=clk)
    sim.open()
    clk.t = 0.003
    sim.write_outputs(STAGE.encode([6.0, -3.0, 1.5]))
    assert sim.t == 0.0  # not advanced by the write
    clk.t = 0.010
    sim.read_counts()
    hand = SimBackend(cfg, STAGE, clock=FakeClock())
    hand.open()
    hand.advance(0.003)
    hand.u = STAGE.decode(STAGE.encode([6.0, -3.0, 1.5]))
    hand.advance(0.007)
    assert sim.t == pytest.approx(0.010, abs=1e-12)
    assert np.allclose(sim.omega, hand.omega, rtol=0, atol=1e-12)
    assert np.allclose(sim.angle, hand.angle, rtol=0, atol=1e-12)
    assert np.all(sim.omega != 0.0)  # the volts did act


def _look_ahead_run(cfg, lateness, look_ahead, periods=300, dt=0.01):
    """Return the backend and its counts, angles and true poses at each read.

    Reads ``lateness`` [s] after each scheduled instant k dt, an answer 2 ms after
    each; with ``look_ahead`` the idle call at 0.92 dt takes the plant to the next
    scheduled read.
    """
    clk = FakeClock()
    sim = SimBackend(cfg, STAGE, clock=clk)
    sim.open()
    raws, angles, poses = [], [], []
    for k in range(periods):
        clk.t = k * dt + lateness
        raws.append(sim.read_counts())
        poses.append(sim.true_pose())
        angles.append(sim.angle + sim.omega * sim._lead)
        clk.t += 0.002
        sim.write_outputs(STAGE.encode([12.0 * math.sin(k / 15), 9.0, -10.0 * math.cos(k / 9)]))
        clk.t = k * dt + 0.92 * dt
        sim.idle((k + 1) * dt if look_ahead else None)
    return sim, raws, np.array(angles), np.array(poses)


def test_look_ahead_takes_the_plant_to_the_next_read_and_the_counts_stay_the_same():
    # An idle call given the next read's instant takes the plant there; a read on time
    # has nothing left to integrate and its counts equal those of the plant integrated
    # up to the read (the same held-voltage physics split at other instants).
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    exact = _look_ahead_run(cfg, 0.0, False)
    ahead = _look_ahead_run(cfg, 0.0, True)
    assert ahead[0].t == pytest.approx(300 * 0.01, abs=1e-12)  # at the next read already
    assert ahead[1] == exact[1]
    assert np.allclose(ahead[3], exact[3], rtol=0, atol=1e-9)


@pytest.mark.parametrize("lateness, bound", [(0.0003, 1e-6), (0.0009, 1e-5)])
def test_a_late_read_after_look_ahead_carries_the_angles_by_the_wheel_speeds(lateness, bound):
    # The timer wakes the read late: its angles are the plant's at the scheduled
    # instant plus speed * lateness. The error is accel * lateness**2 / 2: about 5
    # rad/s² here gives 2.3e-7 rad at 0.3 ms and 2e-6 at 0.9 ms, a thousandth and a
    # hundredth of a count (2.6e-4 rad): a count differs from the exact run's only
    # where the exact angle lies that close to an edge, and then by one.
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    exact = _look_ahead_run(cfg, lateness, False)
    ahead = _look_ahead_run(cfg, lateness, True)
    err = np.abs(ahead[2] - exact[2])
    assert 0.0 < err.max() < bound
    assert np.max(np.abs(ahead[3] - exact[3])) < 1e-6  # the true pose, carried alike [m]
    rpc, phase = cfg.encoder.rad_per_count, cfg.encoder_phase
    a = (np.array(ahead[1], dtype=np.int64) + 2**31) % 2**32 - 2**31
    e = (np.array(exact[1], dtype=np.int64) + 2**31) % 2**32 - 2**31
    differ = a != e
    assert np.all(np.abs(a - e) <= 1) and differ.mean() < 0.02
    edge = np.abs((exact[2] / rpc + phase) - np.round(exact[2] / rpc + phase))  # to an edge
    assert np.all(edge[differ] <= err[differ] / rpc + 1e-9)
    assert ahead[0].late_writes == 0


def test_a_read_later_than_the_tolerance_integrates_the_rest():
    from omni_polar_hw.backends.sim import LOOK_AHEAD_TOLERANCE_S

    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    late = LOOK_AHEAD_TOLERANCE_S + 0.0005
    exact = _look_ahead_run(cfg, late, False, periods=50)
    ahead = _look_ahead_run(cfg, late, True, periods=50)
    assert ahead[0]._lead == 0.0  # integrated to the read, not carried
    assert ahead[1] == exact[1]
    assert np.allclose(ahead[2], exact[2], rtol=0, atol=1e-9)


def test_a_write_after_look_ahead_acts_from_the_plants_time_and_is_counted():
    # A stop written between the idle call and the read (the plant already at the read's
    # instant) cannot act before it: it acts from there and is counted.
    cfg = SimConfig(f=(0.0, 0.0, 0.0), coulomb_friction=False)
    clk = FakeClock()
    sim = SimBackend(cfg, STAGE, clock=clk)
    sim.open()
    sim.write_outputs(STAGE.encode([6.0, -3.0, 1.5]))
    clk.t = 0.0092
    sim.idle(0.010)
    assert sim.t == pytest.approx(0.010, abs=1e-12)
    clk.t = 0.0095
    sim.write_outputs(STAGE.zero())
    clk.t = 0.010
    sim.read_counts()
    assert sim.late_writes == 1 and sim.health().details["late_writes"] == "1"
    assert sim.t == pytest.approx(0.010, abs=1e-12) and np.all(sim.u == 0.0)
    clk.t = 0.020  # from 10 ms on at 0 V
    sim.read_counts()
    hand = SimBackend(cfg, STAGE, clock=FakeClock())
    hand.open()
    hand.u = STAGE.decode(STAGE.encode([6.0, -3.0, 1.5]))
    hand.advance(0.010)
    hand.u = np.zeros(3)
    hand.advance(0.010)
    assert np.allclose(sim.angle, hand.angle, rtol=0, atol=1e-12)


def test_look_ahead_is_bounded():
    from omni_polar_hw.backends.sim import LOOK_AHEAD_MAX_S

    clk = FakeClock()
    sim = SimBackend(SimConfig(), STAGE, clock=clk)
    sim.open()
    clk.t = 0.001
    sim.idle(0.001 + 2 * LOOK_AHEAD_MAX_S)  # too far: only to now
    assert sim.t == pytest.approx(0.001, abs=1e-12)
    sim.idle(0.0005)  # in the past: nothing more
    assert sim.t == pytest.approx(0.001, abs=1e-12)


def test_idle_is_a_no_op_when_closed():
    clk = FakeClock()
    sim = SimBackend(SimConfig(), STAGE, clock=clk)
    sim.idle()  # before open: nothing to advance, no error
    assert sim.t == 0.0
