"""Simulator speed: real-time factor at 100 Hz and 1 kHz, and where the time goes.

Run: ``python benchmarks/bench_sim.py``. Prints, per controller, the real-time
factor (simulated seconds per wall second) including law, plant, reference
and logging, and the simulator's own overhead with a do-nothing controller.
Targets: >= 200x at 100 Hz and >= 20x at 1 kHz.
"""

import time

import numpy as np

from omni_polar_control.controllers import ControllerConfig, ControllerKind, Preset
from omni_polar_control.scenarios import SCENARIOS
from omni_polar_control.simulate import SimOptions, simulate
from omni_polar_control.types import ControlOutput


class _Null:
    """Constant 1 V: measures the simulator without a law."""

    def reset(self, measurement):
        pass

    def step(self, measurement, reference, dt):
        z = np.zeros(3)
        return ControlOutput(np.ones(3), z, z, z, {}, 0, 1.0)


def _bench(name, duration, kind, preset, options=None, controller=None):
    sc = SCENARIOS[name].with_changes(duration_s=duration, settle_time_s=0.0)
    cfg = ControllerConfig.preset(preset)
    best = None
    for _ in range(3):
        t0 = time.perf_counter()
        res = simulate(sc, kind, cfg, options, controller=controller)
        wall = time.perf_counter() - t0
        best = wall if best is None else min(best, wall)
    n = res.metrics["n_steps"]  # fewer than planned when the run diverged and stopped
    return n / sc.rate_hz / best, best / n * 1e6


def main():
    print(f"{'scenario':22s} {'rate':>6s} {'controller':14s} {'preset':10s} {'options':14s}"
          f" {'x real time':>11s} {'us/step':>8s}")
    cases = [("limacon-x10", 30.0, 100), ("rose-1/3", 10.0, 1000)]
    for name, duration, rate in cases:
        for opt_name, opts in (("ideal", None),
                               ("enc+delay+dac", SimOptions(real_encoders=True, delay_steps=1,
                                                            dac_bits=14))):
            rtf, us = _bench(name, duration, ControllerKind.KINEMATIC, Preset.PAPER, opts,
                             controller=_Null())
            print(f"{name:22s} {rate:6d} {'(none)':14s} {'-':10s} {opt_name:14s}"
                  f" {rtf:11.0f} {us:8.1f}")
        for kind in ControllerKind:
            for preset in Preset:
                rtf, us = _bench(name, duration, kind, preset)
                print(f"{name:22s} {rate:6d} {kind.value:14s} {preset.value:10s} {'ideal':14s}"
                      f" {rtf:11.0f} {us:8.1f}")


if __name__ == "__main__":
    main()
