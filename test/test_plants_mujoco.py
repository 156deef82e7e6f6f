"""The MuJoCo plant: its model follows the parameters, and it moves as kinematics.py says.

Sign convention used below (``kinematics.py``): ``R omega = P(theta) [x', y',
theta']`` with ``P = [s(theta), c(theta), L 1]``. Equal wheel speeds are
``P [0, 0, theta']`` with ``theta' = R omega / L``: spinning in place,
counter-clockwise for positive speeds. A +x translation asks wheel speeds
along ``s(theta)``, so with voltages along ``s(theta)`` (the drives' steady
speed is proportional to the voltage) the body should move along +x.
"""

import math
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.kinematics import p_matrix, sc_vectors
from omni_polar_control.core.odometry import DeadReckoning
from omni_polar_control.plants.platform import PlatformParams

# The core check on another Python has no MuJoCo (requirements/core.txt): only
# there may this file be skipped. Everywhere else a missing MuJoCo is an error.
if os.environ.get("OMNI_POLAR_CORE_ONLY") == "1":
    mujoco = pytest.importorskip("mujoco")
else:
    import mujoco

from omni_polar_control.plants.mujoco_model import build_mjcf  # noqa: E402
from omni_polar_control.plants.mujoco_plant import MujocoPlant  # noqa: E402

PARAMS = PlatformParams()
DT = 0.01  # [s] control period the plant is driven at


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant(PARAMS, seed=3)


def run(plant, volts, seconds, odometry=None):
    """Hold ``volts`` (array or function of the plant) for ``seconds``."""
    for _ in range(round(seconds / DT)):
        u = volts(plant) if callable(volts) else volts
        plant.step(u, DT)
        if odometry is not None:
            odometry.update(plant.wheel_angles(), plant.t)


def joint_names(model, jtype):
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)
            for j in range(model.njnt) if model.jnt_type[j] == jtype]


@pytest.mark.parametrize("rollers", [20, 9])
def test_model_loads_with_three_wheels_and_their_rollers(rollers):
    params = replace(PARAMS, rollers_per_wheel=rollers)
    model = mujoco.MjModel.from_xml_string(build_mjcf(params))
    hinges = joint_names(model, mujoco.mjtJoint.mjJNT_HINGE)
    wheels = [n for n in hinges if "roller" not in n]
    assert wheels == ["wheel0", "wheel1", "wheel2"]
    assert len([n for n in hinges if "_roller" in n]) == 3 * rollers
    assert joint_names(model, mujoco.mjtJoint.mjJNT_FREE) == ["chassis"]
    assert model.nu == 3


@pytest.mark.parametrize("mass, com", [(12.0, (0.0, 0.0)), (7.5, (0.03, -0.02))])
def test_model_mass_and_yaw_inertia_are_the_parameters(mass, com):
    # Summed from what MuJoCo compiled (parallel axes about the total centre of
    # mass), not from the generator's own arithmetic.
    params = replace(PARAMS.with_mass(mass), com_offset=com)
    model = mujoco.MjModel.from_xml_string(build_mjcf(params))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert model.body_subtreemass[1] == pytest.approx(mass, rel=1e-9)
    c = data.subtree_com[1]
    assert c[:2] == pytest.approx(com, abs=1e-9)
    izz = 0.0
    for b in range(1, model.nbody):
        rot = data.ximat[b].reshape(3, 3)
        inertia = rot @ np.diag(model.body_inertia[b]) @ rot.T
        r = data.xipos[b] - c
        izz += inertia[2, 2] + model.body_mass[b] * (r[0] ** 2 + r[1] ** 2)
    assert izz == pytest.approx(params.yaw_inertia, rel=1e-6)
    # Each wheel spins with J in all: armature plus the hub's and rollers' share.
    assert model.dof_armature[model.jnt_dofadr[1]] < params.wheel_inertia


def test_reset_puts_it_at_rest_at_the_pose_with_zero_wheel_angles(plant):
    run(plant, np.full(3, 10.0), 0.3)
    plant.reset((0.4, -0.2, 7.0), t=2.0)   # 7 rad: the heading stays on that branch
    assert plant.t == 2.0
    assert plant.pose() == pytest.approx([0.4, -0.2, 7.0], abs=1e-12)
    assert plant.wheel_angles() == pytest.approx(np.zeros(3), abs=0.0)
    assert plant.wheel_speeds() == pytest.approx(np.zeros(3), abs=0.0)
    run(plant, np.zeros(3), 0.5)
    # At rest on the floor: with no voltage it stays put (sub-millimetre).
    assert plant.pose() == pytest.approx([0.4, -0.2, 7.0], abs=1e-3)
    assert plant.t == pytest.approx(2.5)


def test_same_inputs_after_reset_give_the_same_motion(plant):
    u = np.array([8.0, -3.0, 5.0])
    plant.reset((0.0, 0.0, 0.0))
    run(plant, u, 0.5)
    first = (plant.pose(), plant.wheel_angles())
    plant.reset((0.0, 0.0, 0.0))
    run(plant, u, 0.5)
    assert np.array_equal(plant.pose(), first[0])
    assert np.array_equal(plant.wheel_angles(), first[1])


def test_step_takes_whole_substeps_and_keeps_the_clock(plant):
    plant.reset((0.0, 0.0, 0.0))
    plant.step(np.zeros(3), 0.0125)     # 13 steps of 0.96 ms
    plant.step(np.zeros(3), 0.0003)     # one short step
    assert plant.t == pytest.approx(0.0128, abs=1e-15)
    with pytest.raises(ParameterError, match="volts"):
        plant.step([1.0, 2.0], DT)
    with pytest.raises(ParameterError, match="volts"):
        plant.step([1.0, math.nan, 2.0], DT)
    with pytest.raises(ParameterError, match="dt"):
        plant.step(np.zeros(3), 0.0)


def test_equal_voltages_spin_it_in_place_counter_clockwise(plant):
    plant.reset((0.3, 0.1, 0.0))
    run(plant, np.full(3, 12.0), 1.5)
    theta0, q0 = plant.pose()[2], plant.wheel_angles().copy()
    run(plant, np.full(3, 12.0), 0.5)
    x, y, theta = plant.pose()
    dq = plant.wheel_angles() - q0
    assert np.all(plant.wheel_speeds() > 0.0)
    assert theta > 1.0                          # ~1.2 rad after 2 s at 12 V
    # The turn is what P gives for the wheels' turns, R mean(dq) / L; over
    # half a second, as the yaw rate ripples by a few % each time the contact
    # steps between the roller rows (~25 Hz here).
    assert theta - theta0 == pytest.approx(PARAMS.geometry.R * dq.mean() / PARAMS.geometry.L,
                                           rel=0.01)
    assert dq.max() - dq.min() < 0.05 * dq.mean()   # same drives, ~3 % apart by the bumps
    assert math.hypot(x - 0.3, y - 0.1) < 0.01


@pytest.mark.parametrize("heading", [0.0, 0.5])
def test_voltages_along_s_theta_move_it_along_plus_x(plant, heading):
    plant.reset((0.0, 0.0, heading))
    s = np.array(sc_vectors(heading)[0])
    run(plant, 12.0 * s / np.abs(s).max(), 3.0)
    x, y, theta = plant.pose()
    # ~0.4 m in 3 s; the Coulomb friction of wheels turning opposite ways does
    # not cancel, so the heading drifts a little (~0.06 rad) and y with it.
    assert x > 0.25
    assert abs(y) < 0.1 * x
    assert abs(theta - heading) < 0.1
    vx, vy, _ = plant.body_velocity()
    assert vx > 5.0 * abs(vy)


@pytest.mark.parametrize("inductance", [0.0, 0.5])
def test_lifted_wheel_follows_eq11(inductance):
    # Wheel i alone: J w' = g_i U - d_i w - s_i tau_c sign(w), i.e. Eq. 11 with
    # (s_i alpha, s_i beta) and f = s_i tau_c / J; from rest at constant U:
    # w(t) = (s alpha U - s f sign U) / (s beta) (1 - exp(-s beta t)).
    # L_a / R_a = 11 ms lags that by ~1 % of a 3 s response at most.
    spread = np.array([1.0, 0.8, 1.25])
    params = replace(PARAMS, wheel_spread=tuple(spread), armature_inductance=inductance)
    bench = MujocoPlant(params, lifted=True)
    alpha, beta = params.free_wheel_alpha_beta()
    f = params.coulomb_friction / params.wheel_inertia
    u = np.array([12.0, 6.0, -24.0])
    for t_end in (0.5, 1.5, 3.0):
        run(bench, u, t_end - bench.t)
        a, b = spread * alpha, spread * beta
        expected = (a * u - spread * f * np.sign(u)) / b * (1.0 - np.exp(-b * t_end))
        assert bench.wheel_speeds() == pytest.approx(expected, rel=0.05)
    assert bench.pose() == pytest.approx([0.0, 0.0, 0.0], abs=0.0)


def test_odometry_from_its_wheel_angles_follows_its_pose(plant):
    # Slow, mixed motion (translation and turning, wheel speeds up to ~3 rad/s)
    # for 5 s. Dead reckoning through Eq. 2 assumes the contact under each wheel
    # centre; measured drift: ~0.4 mm and ~0.6 mrad (the row-to-row contact steps).
    start = (0.1, 0.2, 0.3)
    plant.reset(start)
    odo = DeadReckoning(PARAMS.geometry, start)
    odo.update(plant.wheel_angles(), plant.t)

    def volts(p):
        t = p.t
        return 6.0 * np.array([math.sin(0.5 * t), math.sin(0.5 * t + 2.1), math.sin(0.3 * t + 4)])

    run(plant, volts, 5.0, odo)
    true = plant.pose()
    travelled = np.abs(true - start)
    assert travelled[:2].max() > 0.05          # it did move
    assert odo.pose[:2] == pytest.approx(true[:2], abs=0.01)
    assert odo.pose[2] == pytest.approx(true[2], abs=0.02)
    # And the wheel speeds map to the body's velocity through P(theta).
    expected = p_matrix(true[2], PARAMS.geometry.L) @ plant.body_velocity() / PARAMS.geometry.R
    assert plant.wheel_speeds() == pytest.approx(expected, abs=0.1)


def test_module_imports_without_mujoco():
    # Only making a plant needs MuJoCo: the factory and the rest import the module freely.
    code = ("import sys; sys.modules['mujoco'] = None\n"
            "from omni_polar_control.plants.mujoco_plant import MujocoPlant\n"
            "from omni_polar_control.plants.platform import PlatformParams\n"
            "try:\n    MujocoPlant(PlatformParams())\n"
            "except ImportError:\n    print('no mujoco')\n")
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=repo, env={**os.environ, "PYTHONPATH": repo})
    assert out.stdout.strip() == "no mujoco"
