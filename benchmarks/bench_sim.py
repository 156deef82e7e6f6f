"""Simulator speed: real-time factor at 100 Hz and 1 kHz, and where the time goes.

Run: ``python benchmarks/bench_sim.py``. Prints, per controller, the real-time
factor (simulated seconds per wall second) including law, plant, reference
and logging, and the simulator's own overhead with a do-nothing controller.
Targets: >= 200x at 100 Hz and >= 20x at 1 kHz. Last, each plant alone
(`omni_polar_control.plants.factory.make_plant`): microseconds per 10 ms
``step`` plus ``state`` (what the simulator calls each period at 100 Hz).
"""

import time

import numpy as np

from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.core.errors import ParameterError
from omni_polar_control.core.types import ControlOutput
from omni_polar_control.plants.base import PlantKind
from omni_polar_control.plants.eq11 import Eq11Config, Friction
from omni_polar_control.plants.factory import make_plant
from omni_polar_control.sim.scenarios import SCENARIOS
from omni_polar_control.sim.simulate import SimOptions, simulate


class _Null:
    """Constant 1 V: measures the simulator without a law."""

    def reset(self, measurement):
        pass

    def step(self, measurement, reference, dt):
        z = np.zeros(3)
        return ControlOutput(np.ones(3), z, z, z, {}, 0, 1.0)


def _bench(name, duration, kind, preset, options=None, controller=None):
    """Return (loop x real time, whole-call x real time, loop us/step), best of 3."""
    sc = SCENARIOS[name].with_changes(duration_s=duration, settle_time_s=0.0)
    cfg = ControllerConfig.preset(preset)
    best_loop = best_call = None
    for _ in range(3):
        t0 = time.perf_counter()
        res = simulate(sc, kind, cfg, options, controller=controller)
        wall = time.perf_counter() - t0
        best_call = wall if best_call is None else min(best_call, wall)
        loop = res.wall_time_s  # the stepping loop: law, plant, reference, logging
        best_loop = loop if best_loop is None else min(best_loop, loop)
    n = res.metrics["n_steps"]  # fewer than planned when the run diverged and stopped
    sim_s = n / sc.rate_hz
    return sim_s / best_loop, sim_s / best_call, best_loop / n * 1e6


def main():
    print("x real time: 'loop' = law + plant + reference + logging (the target's scope);")
    print("'call' = the whole simulate() call, with setup, arrays and metrics.")
    print(f"{'scenario':14s} {'rate':>5s} {'controller':13s} {'preset':10s} {'options':14s}"
          f" {'loop x':>7s} {'call x':>7s} {'us/step':>8s}")
    cases = [("limacon-x10", 30.0, 100), ("rose-1/3", 10.0, 1000)]

    def row(name, rate, ctl, preset, opt_name, figures):
        loop, call, us = figures
        print(f"{name:14s} {rate:5d} {ctl:13s} {preset:10s} {opt_name:14s}"
              f" {loop:7.0f} {call:7.0f} {us:8.1f}")

    for name, duration, rate in cases:
        for opt_name, opts in (("ideal", None),
                               ("enc+delay+dac", SimOptions(real_encoders=True, delay_steps=1,
                                                            dac_bits=14))):
            row(name, rate, "(none)", "-", opt_name,
                _bench(name, duration, ControllerKind.KINEMATIC, Preset.PAPER, opts,
                       controller=_Null()))
        for kind in ControllerKind:
            for preset in Preset:
                row(name, rate, kind.value, preset.value, "ideal",
                    _bench(name, duration, kind, preset))

    print()
    print(f"{'plant alone':30s} {'us/step':>8s}  (10 ms steps, 1 substep for eq11)")
    for name, kind, eq11 in (
            ("eq11 constant f", PlantKind.EQ11, Eq11Config(f=(0.3,) * 3, substep_s=0.01)),
            ("eq11 coulomb", PlantKind.EQ11,
             Eq11Config(f=(0.3,) * 3, friction=Friction.COULOMB, substep_s=0.01)),
            ("rigid_body", PlantKind.RIGID_BODY, None), ("mujoco", PlantKind.MUJOCO, None)):
        try:
            us = _bench_plant(kind, eq11)
        except ParameterError as exc:  # a plant that is not installed
            print(f"{name:30s} {'-':>8s}  ({exc})")
            continue
        print(f"{name:30s} {us:8.1f}")


def _bench_plant(kind, eq11, steps=2000):
    """Return microseconds per ``step(u, 0.01)`` + ``state()``, best of 3."""
    best = None
    for _ in range(3):
        plant = make_plant(kind, (0.3, 0.0, 0.0), eq11=eq11)
        t0 = time.perf_counter()
        for k in range(steps):
            plant.step((6.0, -3.0 + 0.001 * k, 2.0), 0.01)
            plant.state()
        wall = (time.perf_counter() - t0) / steps * 1e6
        best = wall if best is None else min(best, wall)
    return best


if __name__ == "__main__":
    main()
