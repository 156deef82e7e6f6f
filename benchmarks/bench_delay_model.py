"""Offline: the platform law's delay model against the loop's delay.

Run from the repository root in the built environment::

    source tools/env.sh; python benchmarks/bench_delay_model.py [--doc]

The platform law predicts its state ``delay_periods`` whole periods ahead
(plus ``feedforward_lead`` into the hold). Sample-triggered, the graph writes
each answer about 1-2 ms after its reading, inside the period; free-running, a
period or two later. This runs the offline simulator (`rigid_body`, quantized
encoders, the practical preset, 30 s with errors from 10 s on, 100 Hz) with
command delays of 0.5 and 2 ms (sub-period, as sample-triggered) and one
period (as free-running), and the law at ``delay_periods`` 0 and 1, and
prints the true position RMS error of each: the figures behind the node's
default (`omni_polar_control.core.params.platform_params.delay_periods_for`).
``--doc`` writes the table into section `SECTION` of docs/results.md.
"""

import argparse
import dataclasses
import pathlib
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))
SECTION = "delay-model"
SCENARIOS = ("ellipse-robot", "limacon-x10")
DELAYS = ((0, 0.0005), (0, 0.002), (1, 0.0))  # (whole periods, seconds) of the plant's delay
LAW_DELAYS = (0, 1)


def run(scenario, delay, law_delay):
    """Return the true position RMS error [m] of one offline run."""
    from plant_runs import controller_config, nominal_platform

    from omni_polar_control.core.controllers import ControllerKind, make_controller
    from omni_polar_control.core.platform.law import platform_config
    from omni_polar_control.plants.base import PlantKind
    from omni_polar_control.sim.options import SimOptions
    from omni_polar_control.sim.scenarios import SCENARIOS as ALL
    from omni_polar_control.sim.simulate import simulate

    base = controller_config("practical")
    cfg = dataclasses.replace(base, platform=dataclasses.replace(
        platform_config(base), delay_periods=law_delay)).validate()
    sc = ALL[scenario].with_changes(duration_s=30.0, settle_time_s=10.0,
                                    plant_kind=PlantKind.RIGID_BODY)
    opts = SimOptions(real_encoders=True, delay_steps=delay[0], delay_s=delay[1],
                      platform=nominal_platform())
    res = simulate(sc, ControllerKind.PLATFORM, cfg, opts,
                   controller=make_controller(ControllerKind.PLATFORM, cfg))
    return res.metrics["rms_position_error_m"]


def delay_label(delay):
    whole, secs = delay
    return f"{whole} period" if whole else f"{secs * 1e3:g} ms"


def table(rows):
    head = ("| scenario | plant's delay | law delay_periods 0 [mm] | law delay_periods 1 [mm] "
            "| 0 against 1 |")
    lines = [head, "|---|---|---|---|---|"]
    for scenario, delay, e0, e1 in rows:
        lines.append(f"| {scenario} | {delay_label(delay)} | {e0 * 1e3:.4f} | {e1 * 1e3:.4f} "
                     f"| {100.0 * (e0 / e1 - 1.0):+.1f} % |")
    return "\n".join(lines)


def main(argv=None):
    """Run the cases, print the table, write it with ``--doc``."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--doc", action="store_true", help="write the table into docs/results.md")
    args = p.parse_args(argv)
    t0 = time.monotonic()
    rows = []
    for scenario in SCENARIOS:
        for delay in DELAYS:
            e0, e1 = (run(scenario, delay, d) for d in LAW_DELAYS)
            rows.append((scenario, delay, e0, e1))
            print(f"# {scenario}, {delay_label(delay)}: {e0 * 1e3:.4f} / {e1 * 1e3:.4f} mm",
                  flush=True)
    out = table(rows)
    print(out)
    print(f"({time.monotonic() - t0:.0f} s)")
    if args.doc:
        from tools.results_doc import write_section

        text = "\n".join([
            "## The platform law's delay model against the loop's delay", "",
            "Written by `benchmarks/bench_delay_model.py --doc` (do not edit by hand). "
            "Offline, `rigid_body`, quantized encoders, practical preset, 100 Hz, 30 s "
            "(true position RMS error from 10 s on). The plant's delay: the command "
            "delay of the simulator (a fraction of a period: the graph sample-triggered; "
            "one period: free-running). The law's `delay_periods`: the whole periods it "
            "predicts over; the node's default takes 0 sample-triggered and 1 "
            "free-running (`platform_params.delay_periods_for`).", "", out])
        print(f"wrote {write_section(REPO / 'docs' / 'results.md', SECTION, text)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
