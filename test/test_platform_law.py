"""The platform controller (core.platform_*): input map, rest, quantisation, freeze, a win.

Notation of ``omni_polar_control/core/platform/model.py``: ``M_w`` the
wheel-space inertia, ``g = N k_t / R_a`` the drive's torque per volt.
"""

import math
from dataclasses import replace

import numpy as np
import pytest

from omni_polar_control.core.controllers import (
    ControllerConfig,
    ControllerKind,
    Preset,
    make_controller,
)
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import Geometry
from omni_polar_control.core.params import robot_description
from omni_polar_control.core.platform.adaptation import ParameterEstimator
from omni_polar_control.core.platform.config import PlatformLawConfig
from omni_polar_control.core.platform.model import InputMap, PlatformModel, modal_inertias
from omni_polar_control.core.platform.observer import observer_gains
from omni_polar_control.core.platform.speed import PathSpeed
from omni_polar_control.core.types import LimitFlags, Measurement, ReferenceKind, ReferenceSample
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.platform import PlatformParams
from omni_polar_control.plants.rigid_body import RigidBodyPlant
from omni_polar_control.sim.scenarios import get_scenario
from omni_polar_control.sim.simulate import SimOptions, simulate

PRACTICAL = ControllerConfig.preset(Preset.PRACTICAL)
GEO = Geometry()
COUNT = 2.0 * math.pi / 24000.0  # one encoder count at the wheel [rad]


def meas(z, omega=(0.0, 0.0, 0.0), t=0.0):
    return Measurement(t, np.asarray(z, dtype=float), np.asarray(omega, dtype=float))


def hold_ref(z, t):
    z3 = np.zeros(3)
    return ReferenceSample(t, np.asarray(z, dtype=float), z3, z3, ReferenceKind.REGULATION)


def test_model_defaults_are_the_platform_and_the_robot_description():
    # One description of the robot: the controller's model, the plants' platform and the
    # core's dataclass are the same class.
    from omni_polar_control.core.platform.description import PlatformParams as Core

    assert PlatformModel is Core and PlatformParams is Core
    # The controller's nominal platform is the plants' default one, field by field.
    assert PlatformModel.from_fields(**vars(PlatformParams())) == PlatformModel()
    fields = robot_description.platform_fields(robot_description.DEFAULTS)
    assert PlatformModel.from_fields(**fields) == PlatformModel()


def test_input_map_matches_the_rigid_body_plant():
    # From rest (h = 0, no friction, no slip, centre of mass off-centre) the plant's
    # first accelerations are M_w^-1 g U, M_w = J I + R² P0^-T M_b P0^-1.
    p = replace(PlatformParams(geometry=GEO), friction_coefficient=math.inf,
                coulomb_friction=0.0, com_offset=(0.03, -0.02), body_mass=20.0)
    model = PlatformModel.from_fields(**vars(p))
    m_w = InputMap(model, GEO).matrix()
    plant = RigidBodyPlant(p)
    volts = np.array([5.0, -3.0, 2.0])
    h = 1e-5
    plant.step(volts, h)
    # Over h the speeds are a h to O(h² |a| beta) ~ 1e-10 relative: rel 1e-5 is ample.
    np.testing.assert_allclose(plant.wheel_speeds() / h,
                               np.linalg.solve(m_w, model.drive_gain * volts), rtol=1e-5)
    # With the centre of mass at the centre the eigenvalues are J + (2/3) m R² (twice)
    # and J + I_c R² / (3 L²).
    centred = InputMap(replace(model, com_offset=(0.0, 0.0)), GEO).matrix()
    t, r = modal_inertias(model, GEO)
    np.testing.assert_allclose(np.linalg.eigvalsh(centred), sorted([t, t, r]), rtol=1e-12)


def test_zero_error_at_rest_gives_zero_volts():
    # On the goal, wheels still, counts still: every term of the law is 0.
    ctl = make_controller(ControllerKind.PLATFORM, PRACTICAL)
    z = [0.2, 0.3, math.pi / 2]
    for k in range(300):
        out = ctl.step(meas(z, t=0.01 * k), hold_ref(z, 0.01 * k), 0.01)
        assert np.max(np.abs(out.voltage)) < 1e-9
    assert out.estimates == ctl.estimates() and out.estimates["mass_hat"] == 12.0


def test_flickering_count_at_rest_stays_quiet():
    # One wheel's count flickers by one count every few periods, as at an edge: the
    # count difference says +-COUNT / dt = 0.026 rad/s, which the adaptive law turns
    # into voltage steps of a volt and more. The observer moves its speed by
    # K[1] COUNT = 9 COUNT = 2.3e-3 rad/s per count (20 rad/s poles); through k1 and
    # K_p (8 1/s each) and M_w / g (3.8 V s²/rad) that is 2 x 0.07 V: the platform
    # law's steps stay under 0.3 V (the hold criterion), also once the hold
    # tolerance (0.1 mm, after 0.5 s) has taken the pose error out: the speed
    # feedback stays, it is the damping that keeps a robot on no friction still.
    z = np.array([0.2, 0.3, math.pi / 2])
    steps = {}
    for kind in (ControllerKind.PLATFORM, ControllerKind.ADAPTIVE):
        ctl = make_controller(kind, PRACTICAL)
        prev, worst, late = None, 0.0, 0.0
        for k in range(400):
            up = k % 6 == 3
            down = k % 6 == 4
            w = np.array([(up - down) * COUNT / 0.01, 0.0, 0.0])
            out = ctl.step(meas(z, w, 0.01 * k), hold_ref(z, 0.01 * k), 0.01)
            if prev is not None:
                step = float(np.max(np.abs(out.voltage - prev)))
                worst = max(worst, step)
                if k > 100:
                    late = max(late, step)
            prev = out.voltage
        steps[kind] = (worst, late)
    assert steps[ControllerKind.PLATFORM][0] < 0.3
    assert steps[ControllerKind.PLATFORM][1] < 0.3
    assert steps[ControllerKind.ADAPTIVE][0] > 0.3  # what the platform law avoids


def run_rigid(kind, scenario, mass, duration, settle, controller=None):
    sc = get_scenario(scenario).with_changes(duration_s=duration, settle_time_s=settle,
                                             plant_kind=PlantKind.RIGID_BODY)
    opts = SimOptions(real_encoders=True, delay_steps=1,
                      platform=PlatformParams(geometry=GEO).with_mass(mass))
    return simulate(sc, kind, PRACTICAL, opts, controller=controller)


def test_freeze_holds_estimates_and_integral_resume_releases_them():
    # The fast limacon excites every estimate within a few seconds (20 kg hidden).
    ctl = make_controller(ControllerKind.PLATFORM, PRACTICAL)
    ctl.freeze()
    res = run_rigid(ControllerKind.PLATFORM, "limacon-x10", 20.0, 4.0, 1.0, controller=ctl)
    assert all(np.all(v == v[0]) for v in res.estimates.values())
    assert ctl._int.value == (0.0, 0.0, 0.0)
    ctl.resume()
    res = run_rigid(ControllerKind.PLATFORM, "limacon-x10", 20.0, 4.0, 1.0, controller=ctl)
    assert res.estimates["mass_hat"][-1] > 13.0
    # The paper's adaptive law and the PI baseline hold theirs too.
    for kind in (ControllerKind.ADAPTIVE, ControllerKind.CARTESIAN_PI):
        other = make_controller(kind, PRACTICAL)
        other.freeze()
        res = run_rigid(kind, "limacon-x10", 12.0, 2.0, 1.0, controller=other)
        for v in res.estimates.values():
            assert np.all(v == v[0])
        if kind is ControllerKind.CARTESIAN_PI:
            assert other._int_e == (0.0, 0.0, 0.0) and other._int_w == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("kind", [ControllerKind.PLATFORM, ControllerKind.ADAPTIVE])
def test_the_voltage_written_first_is_the_outputs(kind):
    # The controller node writes step_voltage's voltage, then calls finish_step and
    # publishes its output: in a closed loop stepped that way (4 s of the fast limacon,
    # 20 kg hidden: learning, the integral and the limits act) the two agree at every
    # step, the rest of the period's work changes no voltage.
    ctl = make_controller(kind, PRACTICAL)
    written = []

    def voltage_first(m, r, dt):
        voltage = tuple(float(v) for v in ctl.step_voltage(m, r, dt))
        out = ctl.finish_step()
        assert voltage == tuple(out.voltage.tolist())
        written.append(max(map(abs, voltage)))
        return out

    ctl.step = voltage_first
    res = run_rigid(kind, "limacon-x10", 20.0, 4.0, 1.0, controller=ctl)
    assert len(written) > 300 and max(written) > 1.0  # it drove
    assert not res.metrics["diverged"]
    with pytest.raises(RuntimeError, match="finish_step"):
        ctl.finish_step()  # nothing begun


def test_short_rigid_body_run_beats_the_pi_baseline():
    # 15 s of the fast limacon with a 20 kg body the controller thinks is 12 kg:
    # at least twice better than PI on the measured pose, no slower a path.
    got = {}
    for kind in (ControllerKind.PLATFORM, ControllerKind.CARTESIAN_PI):
        got[kind] = run_rigid(kind, "limacon-x10", 20.0, 15.0, 6.0).metrics
    pl, pi = got[ControllerKind.PLATFORM], got[ControllerKind.CARTESIAN_PI]
    assert not pl["diverged"]
    assert pl["rms_position_error_measured_m"] < 0.5 * pi["rms_position_error_measured_m"]
    assert pl["mean_speed_scale"] >= pi["mean_speed_scale"]


def test_observer_gains_place_the_three_poles():
    dt = 0.01
    k = observer_gains(20.0, dt)
    f = np.array([[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    err = f - np.outer(k, np.array([1.0, 0.0, 0.0]) @ f)
    np.testing.assert_allclose(np.linalg.eigvals(err), math.exp(-0.2), atol=1e-3)


def test_estimator_converges_holds_in_the_dead_zone_and_projects():
    # e = Y (p - p^) with a persistently exciting Y: the normalised gradient halves the
    # error in ~ln 2 / rate.
    est = ParameterEstimator((12.0, 0.47, 0.0048, 0.0192), ((-15, 80), (-1.5, 6), (-0.015, 0.05),
                             (0.0, 0.1)), 2.0, 1e-3, 0.0, 0.0, (True,) * 4)  # fmt: skip
    truth = np.array([20.0, 0.6, 0.006, 0.03])
    rng = np.random.default_rng(1)
    for _ in range(2000):
        # Columns sized so each parameter's share of |Y S| is alike (S: the nominal values).
        y = rng.normal(size=(3, 4)) * np.array([0.003, 0.077, 7.5, 1.9])
        est.update(y, y @ (truth - est.value), 0.01)
    np.testing.assert_allclose(est.value, truth, rtol=1e-3)
    quiet = ParameterEstimator((12.0, 0.47, 0.0048, 0.0192), ((-15, 80), (-1.5, 6),
                               (-0.015, 0.05), (0.0, 0.1)), 2.0, 1e-3, 0.01, 0.0, (True,) * 4)
    quiet.update(np.ones((3, 4)), np.full(3, 0.005), 0.01)  # |e| = 0.0087 < 0.01
    np.testing.assert_array_equal(quiet.value, quiet.nominal)
    assert quiet.update(np.ones((3, 4)) * 1e-3, np.full(3, -50.0), 0.5)  # driven to a bound
    assert quiet.value[3] == 0.0


def test_path_speed_falls_at_a_bounded_rate_and_waits_for_the_robot():
    sp = PathSpeed(22.8, 0.1, 1.5, 0.01)
    # A peak twice the margin asks for half the speed; the lag would take 10 %/period,
    # the bound allows 1.5 %/period.
    assert sp.update(True, 45.6, 1.0, 1.0, 0.0, 0.01) == pytest.approx(0.985)
    sp.reset()
    for _ in range(200):
        s = sp.update(True, 10.0, 1.0, 1.0, 0.01, 0.01)  # 1 cm behind: at most 1/2
    assert s == pytest.approx(0.5, abs=1e-3)
    sp.reset()  # tracking: the share the voltage limit left (0.8), at 1.5 %/period
    assert sp.update(False, 30.0, 0.8, 1.0, 0.0, 0.01) == pytest.approx(0.985)


@pytest.mark.parametrize("field,value", [("kp", (1.0, 2.0)), ("observer_bandwidth", 0.0),
                                         ("delay_periods", 1.5), ("mass_bounds", (13.0, 20.0))])
def test_config_validation_names_the_field(field, value):
    with pytest.raises(ParameterError, match=field.split("_bounds")[0]):
        ControllerConfig.preset(Preset.PRACTICAL, platform=PlatformLawConfig(**{field: value}))


def test_soft_start_stretches_for_a_long_way_and_flags():
    # 2 s asked. A quarter turn at 0.75 rad/s peak: 15/8 * (pi/2) / 0.75 = 3.93 s.
    ctl = make_controller(ControllerKind.PLATFORM, PRACTICAL)
    z0 = [0.2, 0.0, 0.0]
    ctl.reset(meas(z0))
    goal = [0.3, 0.0, math.pi / 2]
    assert ctl.step(meas(z0, t=3.8), hold_ref(goal, 3.8), 0.01).flags & LimitFlags.SOFT_START
    assert not ctl.step(meas(z0, t=4.0), hold_ref(goal, 4.0), 0.01).flags & LimitFlags.SOFT_START
    # 0.5 m straight out at 0.15 m/s peak: 15/8 * 0.5 / 0.15 = 6.25 s.
    ctl.reset(meas(z0, t=10.0))
    far = [0.7, 0.0, 0.0]
    assert ctl.step(meas(z0, t=16.2), hold_ref(far, 16.2), 0.01).flags & LimitFlags.SOFT_START
    assert not ctl.step(meas(z0, t=16.3), hold_ref(far, 16.3), 0.01).flags \
        & LimitFlags.SOFT_START
    # 3 cm (a resume next to the path): the configured 2 s.
    ctl.reset(meas(z0, t=20.0))
    near = [0.23, 0.0, 0.0]
    assert ctl.step(meas(z0, t=21.9), hold_ref(near, 21.9), 0.01).flags & LimitFlags.SOFT_START
    assert not ctl.step(meas(z0, t=22.0), hold_ref(near, 22.0), 0.01).flags \
        & LimitFlags.SOFT_START


def test_node_parameter_table_gives_the_defaults_and_reconfigures_in_place():
    from omni_polar_control.core.params.platform_params import NAMES, PARAMS, config_from_values
    from omni_polar_control.core.sampling import SyncMode

    values = {p.name: p.default for p in PARAMS}
    assert config_from_values(values) == PlatformLawConfig()
    # delay_periods is the sync mode's, no row: the answer acts within its reading's
    # period sample-triggered (0), a cycle later free-running (1).
    assert "platform.delay_periods" not in values
    assert config_from_values(values, sync=SyncMode.SAMPLE_TRIGGERED).delay_periods == 0
    assert config_from_values(values, sync=SyncMode.FREE_RUNNING).delay_periods == 1
    assert len(set(NAMES)) == len(NAMES) and all(p.unit for p in PARAMS)
    # A gain change while running keeps what the controller learnt.
    ctl = make_controller(ControllerKind.PLATFORM, PRACTICAL)
    ctl._est.value[0] = 17.0
    ctl._int.value = (1e-4, 1e-4, 1e-4)
    faster = config_from_values({**values, "platform.kp": [10.0, 10.0, 10.0],
                                 "platform.observer_bandwidth": 30.0})
    ctl.config = replace(PRACTICAL, platform=faster)
    assert ctl.pcfg.kp == (10.0, 10.0, 10.0) and ctl._obs.bandwidth == 30.0
    assert ctl.estimates()["mass_hat"] == 17.0 and ctl._int.value == (1e-4, 1e-4, 1e-4)
    assert ctl.config.soft_start_time_s == PRACTICAL.soft_start_time_s


@pytest.mark.parametrize("node_file", ["sim.yaml", "robot.yaml"])
def test_shipped_configs_give_the_node_the_law_the_offline_runs_use(node_file):
    # The graph is compared with offline runs of ControllerConfig.preset(PRACTICAL) (the
    # graph test, make demo, bench_plants): the node must build that very platform law
    # from the files bringup loads (platform.yaml's robot.*, then the node file).
    import pathlib

    import yaml

    from omni_polar_control.core.params.platform_params import (
        PARAMS,
        config_from_values,
        delay_periods_for,
    )
    from omni_polar_control.core.platform.law import platform_config
    from omni_polar_control.core.sampling import SyncMode
    from omni_polar_control.nodes import controller_params

    config = pathlib.Path(__file__).resolve().parents[1] / "config"
    robot = yaml.safe_load((config / "platform.yaml").read_text())["/**"]["ros__parameters"]
    doc = yaml.safe_load((config / node_file).read_text())
    node = doc.get("controller_node", {"ros__parameters": {}})["ros__parameters"]
    built = controller_params.build({**robot, **node})  # the table's defaults, the file's values
    assert built.law == "platform" and built.preset.value == "practical"
    values = {**{p.name: p.default for p in PARAMS}, **node}
    model = PlatformModel.from_fields(**robot_description.platform_fields(
        {**robot_description.DEFAULTS, **robot}))
    # The delay is the one the node's sync mode makes (sample-triggered: 0 periods).
    sync = built.sync
    expected = replace(platform_config(PRACTICAL), delay_periods=delay_periods_for(sync))
    assert config_from_values(values, model, sync) == expected
    assert built.control.platform == expected
    assert expected.delay_periods == (0 if sync is SyncMode.SAMPLE_TRIGGERED else 1)
