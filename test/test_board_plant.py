"""A plant family draw behind the emulated serial board, and behind the sim backend.

ROS-free: the hardware node's ``sim.family_seed`` / ``sim.family_draw`` build
the family benchmark's draw; `BoardPlant` steps its plant on the board's
clock in fixed substeps, each change of the outputs from its own instant, and
counts its wheels; the board, driven by the serial backend over a pty, turns
its counters with the plant's wheels; a board reset clears the counters, not
the robot; the board's command line runs a draw in its own process.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from omni_polar_control.core.errors import ParameterError
from omni_polar_control.plants.family import FAMILY_SEED, PlantFamily
from omni_polar_hw.backends.serial_bridge import SerialBackend, SerialConfig
from omni_polar_hw.backends.sim import SimBackend
from omni_polar_hw.emulation.board import BoardEmulator
from omni_polar_hw.emulation.board_plant import BoardPlant
from omni_polar_hw.node_config import build

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RIGID = 4  # an even draw: a rigid_body member (fast to step)


def _base():
    return build({"sim.plant": "mujoco"}).sim.platform  # the robot description's platform


def test_the_node_parameters_build_the_family_draw_in_place_of_the_plant():
    cfg = build({"sim.plant": "rigid_body", "sim.family_draw": 5}).sim
    want = PlantFamily(FAMILY_SEED, base=_base()).draw(5)
    assert cfg.member == want and cfg.plant_kind is want.kind and cfg.platform == want.platform
    assert want.kind.value == "mujoco" and want.factors["roller"] == "gapped"
    other = build({"sim.family_seed": 7, "sim.family_draw": 5}).sim
    assert other.member == PlantFamily(7, base=_base()).draw(5) and other.member != want
    assert build({}).sim.member is None  # -1: sim.plant's plant, as before
    with pytest.raises(ParameterError, match="sim.family_draw is not read by sim.plant eq11"):
        build({"sim.plant": "eq11", "sim.family_draw": 5})
    with pytest.raises(ParameterError, match="sim.family_draw"):
        build({"sim.family_draw": -2})
    # The sim backend runs the draw's plant (its platform, its wheel phase).
    sim = build({"sim.family_draw": RIGID}).sim
    be = SimBackend(sim, build({}).stage)
    be.open()
    ref = PlantFamily(FAMILY_SEED, base=_base()).draw(RIGID).make_plant(sim.initial_pose)
    for _ in range(50):
        be.advance(0.01)
        ref.step(np.zeros(3), 0.01)
    assert type(be.plant) is type(ref)
    assert np.allclose(be.plant.wheel_angles(), ref.wheel_angles())


def _offline(member, pieces, pose=(0.01, 0.0, 0.0)):
    plant = member.make_plant(pose)
    for volts, dt in pieces:
        plant.step(np.asarray(volts, float), dt)
    return plant


def test_the_board_plant_holds_each_voltage_from_its_instant_in_whole_substeps():
    member = PlantFamily(FAMILY_SEED, base=_base()).draw(RIGID)
    bp = BoardPlant.of_family(FAMILY_SEED, RIGID)
    stage = build({}).stage
    a, b = stage.encode([6.0, -3.0, 2.0]), stage.encode([-4.0, 5.0, 1.0])
    bits = lambda c: sum(1 << i for i, d in enumerate(c.directions) if d)  # noqa: E731
    bp.advance(100.0)                     # the board's clock starts here
    bp.hold(100.0, a.codes, bits(a))
    bp.advance(100.0173)                  # 17 substeps taken, 0.3 ms left for the next
    bp.hold(100.1204, b.codes, bits(b))   # acts from 100.120 (the nearest boundary)
    bp.advance(100.2008)
    assert bp.steps == 200
    ref = _offline(member, [(a.volts, 0.017), (a.volts, 0.103), (b.volts, 0.080)])
    assert np.allclose(bp.plant.wheel_angles(), ref.wheel_angles(), rtol=1e-9, atol=1e-12)
    # Counts: the angles quantised as the host counts them, carried to now by the speeds.
    rpc = build({}).encoder.rad_per_count
    q, w = ref.wheel_angles(), ref.wheel_speeds()
    want = [int(np.floor((qi + wi * 0.0008) / rpc + 0.5)) for qi, wi in zip(q, w)]
    assert bp.counts(100.2008) == want and max(abs(c) for c in want) > 10
    # A board reset clears the counters where the robot is; it moves on from there.
    bp.zero(100.2008)
    assert bp.counts(100.2008) == [0, 0, 0]
    # In chunks: at most max_steps substeps a call, True while still behind.
    chunks = [bp.advance(100.2108, max_steps=4) for _ in range(3)]
    assert chunks == [True, True, False] and bp.steps == 210
    # A board that comes back too late loses the time beyond MAX_CATCH_UP_S, counted.
    bp.advance(101.2108)
    assert bp.lagged_s == pytest.approx(0.7508, abs=1e-9) and bp.steps in (459, 460)


def _signed(counts):
    return [v - (1 << 32) if v >= 1 << 31 else v for v in counts]


def test_the_serial_backend_reads_the_plant_s_wheels_through_the_board():
    stage = build({}).stage
    plant = BoardPlant.of_family(FAMILY_SEED, RIGID)
    board = BoardEmulator(link=None, plant=plant).start()
    be = SerialBackend(SerialConfig(port=board.port, timeout_s=0.05), stage.zero())
    try:
        be.open()
        # At rest but for the draw's DAC offsets (up to 0.2 V: a creep of a few counts).
        assert all(abs(v) < 100 for v in _signed(be.read_counts()))
        be.write_outputs(stage.encode([8.0, 8.0, 8.0]))  # the robot spins on the spot
        time.sleep(0.5)
        c = _signed(be.read_counts())
        with board._lock:
            t_plant, angles = plant.plant.t, plant.plant.wheel_angles()
        rpc = build({}).encoder.rad_per_count
        # The counters are the wheels' angles (within what the wheels turn in 10 ms).
        assert all(abs(ci * rpc - a) < 0.05 + 0.01 * abs(a) for ci, a in zip(c, angles)), \
            (c, angles / rpc)
        assert min(c) > 200 and 0.4 < t_plant < 2.0
        x0 = plant.plant.pose()
        board.reset()  # counters to 0, outputs off; the robot where it is
        assert plant.counts(time.monotonic())[0] in range(-200, 200)
        assert np.allclose(plant.plant.pose()[:2], x0[:2], atol=0.01)
    finally:
        be.close()
        board.stop()
    assert plant.lagged_s == 0.0


def test_the_board_command_line_runs_a_draw_in_its_own_process(tmp_path):
    out = tmp_path / "board.json"
    proc = subprocess.Popen([sys.executable, "-m", "omni_polar_hw.emulation.board_cli",
                             "--family-draw", str(RIGID), "--summary", str(out)],
                            stdout=subprocess.PIPE, text=True, cwd=REPO,
                            env={**os.environ, "PYTHONPATH": REPO + os.pathsep
                                 + os.environ.get("PYTHONPATH", "")})
    try:
        port = proc.stdout.readline().strip()
        stage = build({}).stage
        be = SerialBackend(SerialConfig(port=port, timeout_s=0.1), stage.zero())
        be.open()
        t0 = time.monotonic()
        be.write_outputs(stage.encode([8.0, 8.0, 8.0]))
        while time.monotonic() - t0 < 0.4:
            be.read_counts()
            be.write_outputs(stage.encode([8.0, 8.0, 8.0]))
            time.sleep(0.02)
        be.close()
    finally:
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(10) == 0
    s = json.loads(out.read_text())
    assert s["received"]["SET_OUTPUTS"] > 5 and s["steps"] > 300 and s["lagged_s"] == 0.0
    assert abs(s["pose"][2]) > 0.01  # the robot turned under 8 V
