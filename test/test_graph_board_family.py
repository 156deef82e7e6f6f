"""The graph on the serial backend against an emulated board with a plant family draw behind it.

``bringup --sim --record`` with ``hardware_node:backend:=serial`` on the port
of ``python -m omni_polar_hw.emulation.board_cli --family-draw 5`` (a process
of its own): the family benchmark's draw 5 of seed 2029, a mujoco member with
gapped rollers, stepped on the board's own clock between requests; the robot
ellipse (``ellipse-robot``), 60 s, the platform law (the default) and then PI
(``cartesian_pi``), each on a fresh board. Draw 5 is the first gapped-roller
mujoco member of that seed (draws 1 and 3 have lens rollers), chosen by that
alone: 14 rollers, 9.1 kg, Coulomb friction x0.95 / x1.21 / x3.53, backlash up
to 0.38°, DAC offsets up to 0.2 V; offline (docs/results.md) the law's
measured RMS was 3.52x better than PI's there, 0 % saturated, growth 1.01.

The figures are the family benchmark's (``benchmarks/family_runs.py``:
`voltage_figures`), read from the bag as ``bag_report`` reads it
(`omni_polar_control.cli.report.run_from_bag`): saturation and growth of the
law's commanded voltages (the voltage the law limits; the 14-bit DAC gives
+23.997 V for +24 V), the measured position RMS from the scenario's settle
time (10 s) on. The law must show growth <= 1.15, saturation <= 2 % and a
measured RMS at least twice better than PI's. First the run must be one: the
board kept its plant in real time (at most 0.5 s lost) and the host read it
at its rate (90 % of 100 Hz, the board's count). On a machine too loaded for
that (measured here at a load of 15-27 on 2 cores: the board lost 10-40 s, the
host read at 50-60 Hz, and both laws saturated 40-90 % of the time) the test
fails on these checks, not on the law's. Measured in a run that was one (the
board lost 0 s, the host read 5952 / 5950 of ~6000): the law 0.15 mm measured
RMS, U RMS 4.24 V, 1.0 % saturated, growth 1.03; PI 0.63 mm, 4.55 V, 4.3 %,
0.85 (4.2x); 136 s for both runs.
"""

import json
import signal
import subprocess
import sys

import pytest

from rosproc import REPO, executable, ros_env

sys.path.insert(0, str(REPO / "benchmarks"))
from family_runs import voltage_figures  # noqa: E402 - the benchmark's figure code

pytestmark = pytest.mark.graph
DOMAIN = 170
SEED, DRAW = 2029, 5
DURATION_S = 60.0
SCENARIO = "ellipse-robot"
LAWS = ("platform", "cartesian_pi")
MAX_LAGGED_S = 0.5  # [s] of plant time the board may have lost over a run
RATE_HZ, MIN_READ_SHARE = 100.0, 0.9  # the hardware node's rate; readings it must have made


def _start(tmp_path, law):
    """Start a fresh board and a bringup run of ``law`` on it; return both processes."""
    board = subprocess.Popen(
        [sys.executable, "-m", "omni_polar_hw.emulation.board_cli", "--family-seed", str(SEED),
         "--family-draw", str(DRAW), "--summary", str(tmp_path / f"{law}.board.json")],
        stdout=subprocess.PIPE, text=True, cwd=REPO, env=ros_env(DOMAIN), start_new_session=True)
    port = board.stdout.readline().strip()
    assert port, "the board did not start"
    cmd = [str(executable("bringup")), "--sim", "--duration", str(DURATION_S),
           "--status-period", "0", "--record", str(tmp_path / f"{law}.bag"),
           "-p", "hardware_node:backend:=serial", "-p", f"hardware_node:serial.port:={port}",
           "-p", f"trajectory_node:scenario:={SCENARIO}",
           "-p", f"controller_node:controller:={law}"]
    log = open(tmp_path / f"{law}.log", "w")  # noqa: SIM115 - closed with the run
    graph = subprocess.Popen(cmd, env=ros_env(DOMAIN), stdout=log, stderr=subprocess.STDOUT)
    return board, graph, log


def _finish(tmp_path, law, board, graph, log):
    """Wait for the run, stop its board; return ``(bringup's code, board summary)``."""
    try:
        code = graph.wait(DURATION_S + 45)
    finally:
        log.close()
        board.send_signal(signal.SIGTERM)
        board.wait(10)
    return code, json.loads((tmp_path / f"{law}.board.json").read_text())


def _figures(tmp_path, law):
    """Return the run's figures from its bag (the family benchmark's, see the module doc)."""
    from omni_polar_control.cli.report import run_from_bag
    from omni_polar_control.sim.scenarios import SCENARIOS

    sc = SCENARIOS[SCENARIO]
    run = run_from_bag(tmp_path / f"{law}.bag", sc.settle_time_s)
    m = run.metrics
    return {"rms_measured_m": m["rms_position_error_measured_m"],
            "u_rms_v": m["rms_voltage_v"], "t_end_s": float(run.t[-1]),
            **voltage_figures(run.t, run.voltage_cmd, sc.settle_time_s, sc.voltage_limit)}


def test_the_law_on_a_gapped_roller_draw_behind_the_serial_board(tmp_path):
    figures, boards, codes = {}, {}, {}
    first, second = LAWS
    run = _start(tmp_path, first)
    codes[first], boards[first] = _finish(tmp_path, first, *run)
    run = _start(tmp_path, second)  # the second run starts at once; the first bag is read
    try:
        if codes[first] == 0:
            figures[first] = _figures(tmp_path, first)
    finally:
        codes[second], boards[second] = _finish(tmp_path, second, *run)
    for law in LAWS:
        assert codes[law] == 0, (tmp_path / f"{law}.log").read_text()[-3000:]
    figures[second] = _figures(tmp_path, second)
    seen = json.dumps({"figures": figures, "boards": boards}, indent=1)
    print(seen)
    for law, b in boards.items():
        # The board ran the plant for the whole run, in real time (a starved board process
        # loses what is beyond MAX_CATCH_UP_S at a time: then the run is not the law's).
        assert b["lagged_s"] <= MAX_LAGGED_S and b["plant_t_s"] > DURATION_S, (law, seen)
        assert figures[law]["t_end_s"] > DURATION_S - 5.0, (law, seen)
        # ... and the host read it at its rate (the board's own count of the readings).
        assert b["received"]["GET_COUNTS"] >= MIN_READ_SHARE * RATE_HZ * DURATION_S, (law, seen)
    law, pi = figures["platform"], figures["cartesian_pi"]
    assert law["growth"] <= 1.15, seen
    assert law["saturated"] <= 0.02, seen
    assert pi["rms_measured_m"] >= 2.0 * law["rms_measured_m"], seen
