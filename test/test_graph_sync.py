"""The sample-triggered graph on the sim backend, recorded: one clock, and the simulator agrees.

One ``bringup --sim --record`` run (three processes, the odometry in the
hardware's; defaults: sample-triggered, 100 Hz) of the robot ellipse; the bag
is read back as ``bag_report`` does.

- The law runs once per hardware reading: each command answers a reading
  (``reading_cycle``), no reading twice, and nearly every reading of the
  window got its own command.
- The offline simulator, given the graph's timing as the hardware node
  measured it, reading by reading (``SimOptions.latency_trace_s`` and
  ``interval_trace_s``: late answers, missed samples and stalls), matches the
  graph's ``rms_position_error_measured_m`` within 1.5x. Both run the same scenario,
  the law config/sim.yaml selects (read from it: an offline run of another
  law is no comparison) and its preset, the plant the sim backend builds from
  config/platform.yaml and config/sim.yaml (`omni_polar_hw.node_config.build`),
  24000-count encoders, a 14-bit DAC over +-24 V and the 2 s start ramp; the
  error from 6 s after the law first ran (the platform law's 3.9 s soft start
  over) to the end. (Over 3-8 s, inside that soft start, the platform law gave
  4.11 mm offline and 3.99 mm in the graph, but once 0.39 mm in a graph whose
  start took 2.4 s: how the blend began decided it, not the tracking. With the
  adaptive law: 1.08 mm offline, the graph 1.08 mm, and 1.34 mm on a machine at
  load 5 that made it miss a hundred samples. Given only the p50 latency as one
  delay, the platform law offline gave 0.033 mm against the graph's 0.069 mm on a
  CI machine whose answers took 7.2 ms at p50 and 25 ms at p99; the cause was
  the readings' stamps, taken after the sim's plant step (now at the counters'
  latch), not the delay model.)
"""

import dataclasses
import subprocess

import pytest
import yaml

from rosproc import REPO, executable, ros_env

pytestmark = pytest.mark.graph
DOMAIN = 51
DURATION_S, SETTLE_S = 12.0, 6.0


def test_one_law_step_per_reading_and_the_offline_run_agrees(tmp_path):
    from omni_polar_control.cli.report import read_bag, run_from_bag, sample_clock
    from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
    from omni_polar_control.core.params.platform_params import delay_periods_for
    from omni_polar_control.core.platform.law import platform_config
    from omni_polar_control.core.sampling import SyncMode
    from omni_polar_control.nodes.controller_params import FIXED
    from omni_polar_control.plants.base import PlantKind
    from omni_polar_control.plants.eq11 import Friction
    from omni_polar_control.sim.scenarios import SCENARIOS
    from omni_polar_control.sim.simulate import SimOptions, simulate
    from omni_polar_hw.node_config import build

    bag = tmp_path / "bag"
    out = subprocess.run([str(executable("bringup")), "--sim", "--duration", str(DURATION_S),
                          "--status-period", "0", "--record", str(bag)],
                         env=ros_env(DOMAIN), capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stdout + out.stderr
    data = read_bag(bag)

    cmds = [m for _, m in data["wheel_voltage_cmd"] if m.reading_cycle]
    cycles = [m.reading_cycle for m in cmds]
    assert cycles == sorted(set(cycles)), "a reading answered twice, or out of order"
    wheels = [m.cycle for _, m in data["wheel_states"]]
    span = set(range(cycles[0], min(cycles[-1], wheels[-1]) + 1))
    # Readings lost on the way (sensor-data QoS is best effort) are the only gaps.
    assert len(span & set(cycles)) >= 0.95 * len(span), (len(span), len(cycles))

    run = run_from_bag(bag, SETTLE_S, data=data)
    clock = sample_clock(data)
    assert clock["latency_samples"] > 100, clock  # the hardware measured its answers
    sc = SCENARIOS["ellipse-robot"].with_changes(duration_s=float(run.t[-1]),
                                                 settle_time_s=SETTLE_S)
    cfg = REPO / "config"
    sim_yaml = yaml.safe_load((cfg / "sim.yaml").read_text())
    # The files bringup loads (build() takes the table's defaults for the rest).
    values = {**yaml.safe_load((cfg / "platform.yaml").read_text())["/**"]["ros__parameters"],
              **sim_yaml["hardware_node"]["ros__parameters"]}
    law = {**{p.name: p.default for p in FIXED},
           **sim_yaml.get("controller_node", {}).get("ros__parameters", {})}
    kind, preset = ControllerKind(law["controller"]), Preset[law["preset"].upper()]
    plant = build(values).sim  # what the graph's sim backend ran
    opts = SimOptions(real_encoders=True, dac_bits=14, dac_range_v=24.0, start_ramp_s=2.0,
                      plant_kind=plant.plant_kind, platform=plant.platform,
                      latency_trace_s=clock["latency_trace_s"],
                      interval_trace_s=clock["interval_trace_s"],
                      friction=Friction.COULOMB if plant.plant_kind is PlantKind.EQ11
                      and plant.coulomb_friction else Friction.CONSTANT)
    # The node's law: the preset's, predicting over the delay its sync mode makes.
    law_cfg = ControllerConfig.preset(preset)
    if kind is ControllerKind.PLATFORM:
        law_cfg = dataclasses.replace(law_cfg, platform=dataclasses.replace(
            platform_config(law_cfg), delay_periods=delay_periods_for(SyncMode(law["sync"]))))
    offline = simulate(sc, kind, law_cfg, opts)
    graph_m = run.metrics["rms_position_error_measured_m"]
    offline_m = offline.metrics["rms_position_error_measured_m"]
    assert graph_m > 0 and offline_m > 0
    ratio = graph_m / offline_m
    figures = {k: v for k, v in clock.items() if not k.endswith(("_s", "_trace_s"))}
    assert 1 / 1.5 <= ratio <= 1.5, (graph_m, offline_m, figures)
