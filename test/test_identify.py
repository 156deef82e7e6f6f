"""identify on offline excitation runs: the plants stepped directly, real encoders.

Each run is the excitation controller on a plant whose parameters are drawn
from a seed 25-50 % away from the nominal ones (`excite_run.away`,
`excite_run.hidden_platform`), read by 24000-count encoders at 100 Hz, the
pose dead-reckoned from the counts (`excite_run.run_excitation`). The fit
then sees only what a bag holds. Tolerances are the commissioning targets:
alpha and beta within 5 %, friction within 10 %, mass and yaw inertia within
10 % given the true motor constants. The bag tests write MCAP bags with
rosbags (in requirements/base.txt, not core.txt: marker ``ros``).
"""

import json
import math
import pathlib

import numpy as np
import pytest
import yaml

from omni_polar_control.core.identification.adaptive import AmplitudeConfig
from omni_polar_control.core.identification.excitation import (
    ExcitationConfig,
    ExcitationController,
)
from omni_polar_control.core.identification.fit import Recording, RecordingError, check_recording
from omni_polar_control.core.identification.models import FrictionModel
from omni_polar_control.core.identification.output import summary_lines
from omni_polar_control.core.identification.overlay import PLATFORM_LAW_ROWS
from omni_polar_control.core.identification.result import identify
from omni_polar_control.core.identification.verdict import Verdict, judge
from omni_polar_control.core.kinematics import Geometry, p_matrix
from omni_polar_control.core.params.robot_description import ROBOT, platform_fields
from omni_polar_control.core.platform.model import PlatformModel
from omni_polar_control.core.types import Measurement
from omni_polar_control.plants.eq11 import Eq11Config, Eq11Plant, Friction
from omni_polar_control.plants.motor import MotorParams
from omni_polar_control.plants.rigid_body import RigidBodyPlant
from omni_polar_control.sim.excite_run import (
    away,
    hidden_platform,
    run_excitation,
    stated_constants,
)

REPO = pathlib.Path(__file__).resolve().parents[1]
GEOMETRY = Geometry()
FIXED = AmplitudeConfig(adaptive=False)


def _hidden_eq11(seed, friction):
    """alpha, beta, f per wheel, each 25-50 % off (0.4, 0.4, 0.3)."""
    rng = np.random.default_rng(seed)
    alpha, beta = away(rng, 0.4), away(rng, 0.4)
    f = tuple(away(rng, 0.3) for _ in range(3))
    return Eq11Config(motor=MotorParams(alpha, beta), f=f, friction=friction)


def _eq11_run(seed, friction, duration=40.0, trace=None):
    cfg = _hidden_eq11(seed, friction)
    # The fixed amplitudes (no staircase, no probes: test_excite_amplitude has those).
    ex = ExcitationConfig(duration_s=duration, seed=seed, amplitude=FIXED)
    rec = run_excitation(Eq11Plant(cfg), ex, GEOMETRY, trace=trace)
    return cfg, rec


def _within(estimate, truth, share):
    return abs(estimate / truth - 1.0) <= share


def written_files(res, tmp_path):
    """Check ``res`` as identify does, write both YAMLs; return (judgement, desc, sim, texts)."""
    from omni_polar_control.cli.identify import overlays, write_overlays

    files = overlays(res)
    judgement = judge(res, [files["description"], files["sim"]])
    lines = summary_lines(res, judgement, files["description"])
    paths = write_overlays(files, lines, tmp_path / "params.yaml", "test")
    texts = [path.read_text() for path in paths]
    desc, sim = (yaml.safe_load(t) for t in texts)
    return judgement, desc["/**"]["ros__parameters"], sim["hardware_node"]["ros__parameters"], \
        texts


def assert_the_nodes_take(desc, sim):
    """Every row passes its node table's own check, and the nodes build from the files."""
    from omni_polar_hw import node_config

    robot = {p.name: p for p in ROBOT}
    hardware = {p.name: p for p in node_config.PARAMETERS}
    assert set(desc) <= set(robot) and set(sim) <= set(hardware)
    for name, value in desc.items():
        assert robot[name].check(value) is None, (name, value)
        assert hardware[name].check(value) is None, (name, value)
    for name, value in sim.items():
        assert hardware[name].check(value) is None, (name, value)
    assert sim["sim.plant"] == "eq11"
    # The hardware node on the simulator overlay (its Eq. 11 plant), and on the description
    # alone with the shipped rigid-body plant; the controller's platform from the description.
    assert node_config.build({**desc, **sim}).sim.plant_kind.value == "eq11"
    node_config.build({**desc, "sim.plant": "rigid_body"})
    PlatformModel.from_fields(**platform_fields(desc))
    # The controller node builds its default law (controller: platform) on the description.
    from omni_polar_control.nodes import controller_params

    controller_params.build(dict(desc))


class NegativeDamping:
    """Three independent wheels whose speed feeds itself: ``omega' = alpha U + b omega - fc``.

    ``b > 0``: Eq. 11 with a negative beta, which the robot description
    refuses; the pose follows the wheels (``P(theta)^-1 R omega``). Stepped by
    Euler in 10 substeps of a reading.
    """

    def __init__(self, alpha=0.3, b=0.1, fc=0.2):
        self.alpha, self.b, self.fc = alpha, b, fc
        self.q, self.w, self.x = np.zeros(3), np.zeros(3), np.zeros(3)

    def pose(self):
        return self.x.copy()

    def wheel_angles(self):
        return self.q.copy()

    def wheel_speeds(self):
        return self.w.copy()

    def step(self, u, dt, n=10):
        h = dt / n
        for _ in range(n):
            self.w = self.w + h * (self.alpha * np.asarray(u) + self.b * self.w
                                   - self.fc * np.sign(self.w))
            self.q = self.q + h * self.w
            self.x = self.x + h * GEOMETRY.R * np.linalg.solve(
                p_matrix(self.x[2], GEOMETRY.L), self.w)


def negative_beta_run(duration=20.0):
    """Return the identification of a `NegativeDamping` excitation run."""
    rec = run_excitation(NegativeDamping(), ExcitationConfig(duration_s=duration, seed=5),
                         GEOMETRY)
    return identify(rec, GEOMETRY)


@pytest.mark.parametrize("seed,friction,model", [(11, Friction.COULOMB, FrictionModel.COULOMB),
                                                 (12, Friction.CONSTANT, FrictionModel.CONSTANT)])
def test_eq11_alpha_beta_within_5_and_friction_within_10_percent(seed, friction, model,
                                                                 tmp_path):
    cfg, rec = _eq11_run(seed, friction)
    alpha, beta = cfg.motor.alpha, cfg.motor.beta
    # The draw really is 25-50 % away from the nominal 0.4, 0.4, 0.3.
    assert all(0.25 <= abs(v / n - 1.0) <= 0.5 for v, n in ((alpha, 0.4), (beta, 0.4)))
    res = identify(rec, GEOMETRY)
    for i, w in enumerate(res.wheels):
        assert _within(w.alpha.value, alpha, 0.05), (i, w.alpha, alpha)
        assert _within(w.beta.value, beta, 0.05), (i, w.beta, beta)
        # The friction model is chosen by the criterion: the plant's own kind.
        assert w.friction is model, (i, w.friction, w.bic)
        term = w.fc if model is FrictionModel.COULOMB else w.f0
        assert _within(term.value, cfg.f[i], 0.10), (i, term, cfg.f[i])
        # Each 95 % interval is an interval around the estimate, not a point.
        assert 0.0 < w.alpha.half_width < 0.05 * alpha
        assert w.check is not None and w.check["method"] == "iv"
        assert _within(w.check["alpha"].value, alpha, 0.05)
    # The overlay's scalars (means) are the robot's alpha and beta too.
    assert _within(float(np.mean(res.alpha)), alpha, 0.05)
    assert _within(float(np.mean(res.beta)), beta, 0.05)
    assert max(res.quality["wheels"]["free_run_pct"]) < 15.0
    judgement, robot, sim, (text, sim_text) = written_files(res, tmp_path)
    assert judgement.verdict is Verdict.TRUSTED, judgement.reasons
    assert _within(robot["robot.drive.alpha_nominal"], alpha, 0.05)
    # The simulator's rows are in their own file, with the plant they are for.
    assert not any(name.startswith("sim.") for name in robot)
    assert sim["sim.plant"] == "eq11" and _within(sim["sim.beta"], beta, 0.05)
    assert sim["sim.coulomb_friction"] is (friction is Friction.COULOMB)
    assert all(_within(f, t, 0.10) for f, t in zip(sim["sim.f"], cfg.f))
    assert_the_nodes_take(robot, sim)
    # Without motor constants the default (platform) law reads none of it, and is told so.
    assert not set(robot) & set(PLATFORM_LAW_ROWS)
    assert "changes nothing for it" in text and "VERDICT: trusted" in sim_text


def test_rigid_body_mass_and_yaw_inertia_within_10_percent_given_the_motor_constants(tmp_path):
    params = hidden_platform(3)
    assert 0.25 <= abs(params.body_mass / 12.0 - 1.0) <= 0.5
    assert 0.25 <= abs(params.yaw_inertia / 0.47 - 1.0) <= 0.5
    rec = run_excitation(RigidBodyPlant(params), ExcitationConfig(duration_s=40.0, seed=3),
                         params.geometry)
    res = identify(rec, params.geometry, stated_constants(params))
    body = res.body
    assert _within(body.body_mass.value, params.body_mass, 0.10), body.body_mass
    assert _within(body.yaw_inertia.value, params.yaw_inertia, 0.10), body.yaw_inertia
    # One body couples the wheels: the lumped model runs free better than Eq. 11 per wheel
    # and gives the overlay's drive parameters.
    assert res.coupled
    lumped, per_wheel = (np.mean(res.quality[k]["free_run_pct"]) for k in ("lumped", "wheels"))
    assert lumped < per_wheel
    # Its input matrix is the body's: B = M_w^-1 g diag(s) with M_w = J I + R^2 P^-T M P^-1
    # (M = diag(m, m, I_z)); a push from one wheel accelerates the others.
    p_inv = np.linalg.inv(p_matrix(0.0, params.geometry.L))
    m_w = params.wheel_inertia * np.eye(3) + params.geometry.R ** 2 * p_inv.T @ np.diag(
        [params.body_mass, params.body_mass, params.yaw_inertia]) @ p_inv
    gain = params.gear_ratio * params.torque_constant / params.armature_resistance
    b_true = np.linalg.solve(m_w, gain * np.diag(params.wheel_spread))
    np.testing.assert_allclose(res.lumped.b, b_true, atol=0.03 * np.max(b_true))
    off = ~np.eye(3, dtype=bool)
    assert np.mean(res.lumped.b[off]) == pytest.approx(np.mean(b_true[off]), rel=0.1)
    judgement, robot, sim, (text, _) = written_files(res, tmp_path)
    assert judgement.verdict is Verdict.TRUSTED, judgement.reasons
    assert _within(robot["robot.body_mass_kg"], params.body_mass, 0.10)
    # The assumed constants are written out, and said to be assumed.
    assert robot["robot.motor.armature_resistance_ohm"] == pytest.approx(
        params.armature_resistance, rel=1e-5)
    assert "assumed" in text
    # Every row the default (platform) law reads is written but the centre of mass (not
    # identified), each the wheels' mean, with the wheels listed.
    assert set(PLATFORM_LAW_ROWS) - set(robot) == {"robot.com_offset_m"}
    assert _within(robot["robot.friction.viscous_nm_s_per_rad"], params.viscous_friction, 0.10)
    line = next(t for t in text.splitlines() if t.lstrip().startswith("robot.motor.torque"))
    per_wheel = [float(v) for v in line.split("wheels")[-1].split()]
    np.testing.assert_allclose(per_wheel, params.torque_constant
                               * np.array(params.wheel_spread), rtol=0.02)
    assert np.mean(per_wheel) == pytest.approx(robot["robot.motor.torque_constant_nm_per_a"],
                                               rel=1e-4)
    assert_the_nodes_take(robot, sim)


def test_a_negative_beta_is_left_out_named_and_makes_the_verdict_not_trusted(tmp_path):
    res = negative_beta_run()
    # The honest fit: the plant feeds its speed back, every wheel's beta is negative.
    assert np.all(res.beta < -0.05), res.beta
    judgement, robot, sim, (text, sim_text) = written_files(res, tmp_path)
    assert "robot.drive.beta_nominal" not in robot and "sim.beta" not in sim
    assert _within(robot["robot.drive.alpha_nominal"], 0.3, 0.05)   # the rest is written
    assert "# LEFT OUT robot.drive.beta_nominal: -0." in text
    assert "# LEFT OUT sim.beta: -0." in sim_text
    assert judgement.verdict is Verdict.NOT_TRUSTED and judgement.verdict.exit_code == 3
    assert judgement.left_out == 2
    assert any(r.startswith("robot.drive.beta_nominal") for r in judgement.reasons)
    assert "VERDICT: NOT TRUSTED" in text
    assert_the_nodes_take(robot, sim)


def test_a_friction_outside_the_platform_laws_box_is_left_out_named():
    # A multibody draw of the plant family (rollers, contacts) once gave 0.100 N m s/rad of
    # viscous friction: a valid robot row, but outside the default law's projection box
    # platform.viscous_bounds (-0.015, 0.05), so controller_node refused to start on it.
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_control.core.identification.overlay import (
        Row,
        check_overlay,
        check_robot_row,
        check_robot_set,
    )
    from omni_polar_control.nodes import controller_params

    rows = [Row("robot.body_mass_kg", 15.0), Row("robot.friction.viscous_nm_s_per_rad", 0.1),
            Row("robot.friction.coulomb_nm", 0.03)]
    assert all(check_robot_row(r.name, r.value) is None for r in rows)   # each row passes
    with pytest.raises(ParameterError, match="viscous_hat"):
        controller_params.build({r.name: r.value for r in rows})
    out = check_overlay("/**", rows, check_robot_row, check_robot_set)
    assert out.values() == {"robot.body_mass_kg": 15.0, "robot.friction.coulomb_nm": 0.03}
    (row, why), = out.left_out
    assert row.name == "robot.friction.viscous_nm_s_per_rad"
    assert "platform.viscous_hat" in why and "refuse to start" in why
    controller_params.build(out.values())   # what is written, the node takes
    # The same for the Coulomb box (0, 0.1) and the mass box (-15, 80).
    for name, value in (("robot.friction.coulomb_nm", 0.2), ("robot.body_mass_kg", 90.0)):
        hit = check_robot_set({name: value})
        assert hit is not None and hit[0] == name, hit


def test_the_verdict_weighs_the_free_run_error_and_the_intervals(tmp_path):
    cfg, rec = _eq11_run(12, Friction.CONSTANT, duration=24.0)
    res = identify(rec, GEOMETRY)
    from omni_polar_control.cli.identify import overlays

    files = [overlays(res)[k] for k in ("description", "sim")]
    assert judge(res, files).verdict is Verdict.TRUSTED
    worst = max(res.quality["wheels"]["free_run_pct"])
    tight = judge(res, files, max_free_run_pct=0.5 * worst)
    assert tight.verdict is Verdict.NOT_TRUSTED and "free-run error" in tight.reasons[0]
    widest = max(e.relative for w in res.wheels for e in (w.alpha, w.beta))
    narrow = judge(res, files, max_interval_pct=50.0 * widest)
    assert narrow.verdict is Verdict.NOT_TRUSTED
    assert all("95 % interval" in r for r in narrow.reasons)
    # Nothing left to write: refused.
    files[0].rows = []
    assert judge(res, files).verdict is Verdict.REFUSED


def test_the_hardware_tables_sim_f_has_a_range():
    from omni_polar_hw import node_config

    row = {p.name: p for p in node_config.PARAMETERS}["sim.f"]
    assert row.check([0.2, -0.1, 0.3]) is None   # a constant term of either sign
    assert "finite" in row.check([0.2, float("nan"), 0.3])
    assert "<= 1000.0" in row.check([0.2, 1e4, 0.3])
    assert "3 entries" in row.check([0.2, 0.3])


def test_excitation_stays_inside_its_bounds_on_a_fast_drive():
    # alpha / beta = 3: 12 V would hold a wheel at 36 rad/s; the governor keeps it under 10.
    cfg = Eq11Config(motor=MotorParams(0.9, 0.3), f=(0.1, 0.1, 0.1), friction=Friction.COULOMB)
    ex = ExcitationConfig(duration_s=20.0, rotation_amplitude_v=11.0, translation_amplitude_v=8.0)
    trace = []
    rec = run_excitation(Eq11Plant(cfg), ex, GEOMETRY, trace=trace)
    trace = np.array(trace)
    assert np.max(np.abs(rec.volts)) <= ex.voltage_limit_v + 1e-12
    assert np.max(np.abs(trace[:, 3:])) <= ex.wheel_speed_limit
    assert np.max(np.abs(trace[:, 3:])) > 0.6 * ex.wheel_speed_limit  # it did drive hard
    moved = np.hypot(trace[:, 0] - trace[0, 0], trace[:, 1] - trace[0, 1])
    assert np.max(moved) <= ex.radius_m


def test_the_hold_brings_the_robot_back_and_the_edge_gate_stops_translation():
    ctl = ExcitationController(ExcitationConfig(), GEOMETRY)
    ctl.reset(Measurement(0.0, np.array([0.0, 0.0, 0.0]), np.zeros(3)))
    # 0.45 m out along +x (r = 0.45, phi = 0) at rest, 5 s in: 30 % edge band -> gate 1/3.
    out = ctl.step(Measurement(5.0, np.array([0.45, 0.0, 0.0]), np.zeros(3)), None, 0.01)
    assert ctl.estimates()["excite_gate"] == pytest.approx(0.05 / 0.15)
    # omega_d = P(0) v / R with v along -x: wheel 1 (at angle 0) does not drive x.
    v_body = np.linalg.pinv(np.array([[0.0, 1.0], [-math.sqrt(3) / 2, -0.5],
                                      [math.sqrt(3) / 2, -0.5]])) @ out.omega_star * GEOMETRY.R
    assert v_body[0] < 0.0 and abs(v_body[1]) < 1e-9
    # Non-finite input: 0 V and the fault named.
    bad = ctl.step(Measurement(5.0, np.array([np.nan, 0.0, 0.0]), np.zeros(3)), None, 0.01)
    assert np.all(bad.voltage == 0.0) and ctl.last_fault


def _recording(n=3000, dt=0.01, volts=None, angle=None):
    t = np.arange(n) * dt
    if volts is None:
        volts = np.column_stack([6.0 * np.sin(0.7 * t + p) for p in (0.0, 2.0, 4.0)])
    if angle is None:
        angle = np.cumsum(volts * dt * 0.3, axis=0)
    return Recording(t, angle, volts)


def test_bad_recordings_are_refused_with_the_problem_named():
    with pytest.raises(RecordingError, match="too short"):
        check_recording(_recording(n=500))
    square = 12.0 * np.sign(np.sin(np.arange(3000)[:, None] * 0.01 * np.array([1.0, 1.3, 1.7])))
    with pytest.raises(RecordingError, match="saturated throughout"):
        check_recording(_recording(volts=square))
    with pytest.raises(RecordingError, match="no motion"):
        check_recording(_recording(angle=np.zeros((3000, 3))))
    with pytest.raises(RecordingError, match="no voltage"):
        check_recording(_recording(volts=np.zeros((3000, 3))))
    with pytest.raises(RecordingError, match="malformed"):
        Recording(np.arange(10.0), np.zeros((10, 2)), np.zeros((10, 3)))


# --- bags ------------------------------------------------------------------------------------
def _store(wheel_state=None):
    """Jazzy's types and the project's; ``wheel_state``: another WheelState definition."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    for path in sorted((REPO / "omni_polar_msgs" / "msg").glob("*.msg")):
        if wheel_state is not None and path.stem == "WheelState":
            store.register(get_types_from_msg(wheel_state, "omni_polar_msgs/msg/WheelState"))
            continue
        store.register(get_types_from_msg(path.read_text(), f"omni_polar_msgs/msg/{path.stem}"))
    return store


def _write_bag(path, rec, wheel_type="omni_polar_msgs/msg/WheelState", store=None,
               with_wheels=True, plan_text=None):
    """Write ``rec`` as wheel_states (and excitation) messages of an MCAP bag.

    ``plan_text``: also an ``excitation/plan`` message (std_msgs/String) with it.
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    store = store or _store()
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        if plan_text is not None:
            plan = w.add_connection("/excitation/plan", "std_msgs/msg/String", typestore=store)
            w.write(plan, 2, store.serialize_cdr(store.types["std_msgs/msg/String"](
                data=plan_text), "std_msgs/msg/String"))
        other = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=store)
        w.write(other, 1, store.serialize_cdr(store.types["nav_msgs/msg/Odometry"](
            **_defaults(store, "nav_msgs/msg/Odometry")), "nav_msgs/msg/Odometry"))
        if not with_wheels:
            return
        ws = w.add_connection("/wheel_states", wheel_type, typestore=store)
        ex = w.add_connection("/excitation", "omni_polar_msgs/msg/WheelVoltages",
                              typestore=store)
        fields = {f for f, _ in store.fielddefs[wheel_type][1]}
        for k in range(len(rec.t)):
            t_ns = int(round((rec.t[k] + 100.0) * 1e9))
            stamp = store.types["builtin_interfaces/msg/Time"](
                sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
            values = _defaults(store, wheel_type)
            if "header" in fields:
                values["header"] = store.types["std_msgs/msg/Header"](stamp=stamp, frame_id="b")
            for name, value in (("cycle", k + 1), ("angle", rec.angle[k]),
                                ("applied_voltage", rec.volts[k])):
                if name in fields:
                    values[name] = np.asarray(value, dtype=float) if name != "cycle" else value
            w.write(ws, t_ns, store.serialize_cdr(store.types[wheel_type](**values), wheel_type))
            if k + 1 < len(rec.t):
                vv = _defaults(store, "omni_polar_msgs/msg/WheelVoltages")
                vv.update(voltage=np.asarray(rec.injected[k + 1], dtype=float),
                          reading_cycle=k + 1)
                w.write(ex, t_ns + 1000, store.serialize_cdr(
                    store.types["omni_polar_msgs/msg/WheelVoltages"](**vv),
                    "omni_polar_msgs/msg/WheelVoltages"))


def _defaults(store, type_name):
    """Zero values for every field of ``type_name`` (rosbags types need them all)."""
    out = {}
    for name, (kind, arg) in store.fielddefs[type_name][1]:
        out[name] = _zero(store, kind, arg)
    return out


def _zero(store, kind, arg):
    from rosbags.typesys.base import Nodetype

    if kind == Nodetype.BASE:
        return "" if arg[0] == "string" else (0.0 if arg[0].startswith("float") else 0)
    if kind == Nodetype.NAME:
        return store.types[arg](**_defaults(store, arg))
    inner, size = arg
    if inner[0] == Nodetype.BASE and inner[1][0] != "string":
        dtype = float if inner[1][0].startswith("float") else np.int64 \
            if inner[1][0] == "int64" else np.uint32 if inner[1][0] == "uint32" else np.uint64
        return np.zeros(size or 0, dtype=dtype)
    return [_zero(store, *inner) for _ in range(size or 0)]


@pytest.fixture(scope="module")
def excite_bag(tmp_path_factory):
    cfg, rec = _eq11_run(21, Friction.COULOMB, duration=24.0)
    path = tmp_path_factory.mktemp("bags") / "excite"
    _write_bag(path, rec)
    return cfg, rec, path


@pytest.mark.ros
def test_identify_reads_the_bag_and_writes_yaml_json_and_figure(excite_bag, tmp_path):
    from omni_polar_control.cli.identify import main, read_recording

    cfg, rec, path = excite_bag
    got = read_recording(path)
    # The run's first command (at t = 0, envelope 0) is 0 V: reading 0 is idle and cut; the
    # reading before the first non-zero voltage is kept.
    assert rec.volts[1].tolist() == [0.0, 0.0, 0.0] and np.any(rec.volts[2] != 0.0)
    np.testing.assert_allclose(got.angle, rec.angle[1:], atol=1e-12)
    np.testing.assert_allclose(got.t - got.t[0], rec.t[1:] - rec.t[1], atol=1e-8)
    # volts[k] answers reading k - 1, and so does the excitation message matched to it.
    np.testing.assert_allclose(got.injected, rec.injected[1:], atol=1e-12)
    out = tmp_path / "params.yaml"
    assert main([str(path), "--out", str(out)]) == 0
    robot = yaml.safe_load(out.read_text())["/**"]["ros__parameters"]
    assert _within(robot["robot.drive.alpha_nominal"], cfg.motor.alpha, 0.05)
    assert _within(robot["robot.drive.beta_nominal"], cfg.motor.beta, 0.05)
    sim = yaml.safe_load((tmp_path / "params.sim.yaml").read_text())
    assert sim["hardware_node"]["ros__parameters"]["sim.plant"] == "eq11"
    record = json.loads(out.with_suffix(".json").read_text())
    assert record["wheels"][0]["friction"] == "coulomb"
    assert record["verdict"]["verdict"] == "trusted" and record["verdict"]["exit_code"] == 0
    assert record["overlays"]["description"]["per_wheel"]["robot.drive.alpha_nominal"]
    assert (tmp_path / "params_validation.png").stat().st_size > 10_000
    # A bound the run cannot meet: not trusted, exit 3, the files still written.
    strict = tmp_path / "strict.yaml"
    assert main([str(path), "--out", str(strict), "--max-free-run-pct", "0.01"]) == 3
    assert strict.is_file() and (tmp_path / "strict.sim.yaml").is_file()
    assert json.loads(strict.with_suffix(".json").read_text())["verdict"]["verdict"] == \
        "not trusted"


@pytest.mark.ros
def test_bad_bags_name_the_problem(excite_bag, tmp_path):
    from omni_polar_control.cli.identify import main, read_recording

    _, rec, _ = excite_bag
    _write_bag(tmp_path / "none", rec, with_wheels=False)
    with pytest.raises(RecordingError, match="no wheel_states"):
        read_recording(tmp_path / "none")
    _write_bag(tmp_path / "other", rec.part(0, 50), wheel_type="std_msgs/msg/Header")
    with pytest.raises(RecordingError, match="message definition.*std_msgs/msg/Header"):
        read_recording(tmp_path / "other")
    # An older WheelState without applied_voltage: refused by name.
    store = _store("std_msgs/Header header\nuint64 cycle\nfloat64[3] angle\n")
    _write_bag(tmp_path / "old", rec.part(0, 50), store=store)
    with pytest.raises(RecordingError, match="no field applied_voltage"):
        read_recording(tmp_path / "old")
    # A newer one with a field more: read by name, the new field ignored.
    new = (REPO / "omni_polar_msgs" / "msg" / "WheelState.msg").read_text() + "float64 extra\n"
    store = _store(new)
    _write_bag(tmp_path / "new", rec, store=store)
    np.testing.assert_allclose(read_recording(tmp_path / "new").angle, rec.angle[1:])
    # Too short and no motion come through the command as exit code 1 with the reason.
    _write_bag(tmp_path / "short", rec.part(0, 400))
    assert main([str(tmp_path / "short"), "--out", str(tmp_path / "p.yaml")]) == 1
    assert not (tmp_path / "p.yaml").exists()   # refused: no overlay, the verdict recorded
    assert json.loads((tmp_path / "p.json").read_text())["verdict"]["verdict"] == "refused"
    still = Recording(rec.t, np.zeros_like(rec.angle), rec.volts, rec.injected)
    _write_bag(tmp_path / "still", still)
    with pytest.raises(RecordingError, match="no motion"):
        identify(read_recording(tmp_path / "still"), GEOMETRY)
