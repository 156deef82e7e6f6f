"""``sim``: run a named scenario or a user curve offline, write metrics, CSV and figures.

Examples::

    sim --list
    sim --scenario limacon-x10 --controller adaptive --preset practical --out out/x10
    sim --curve 'r = 0.2 + 0.1*cos(phi)' --mode path --v-d 0.05 --real-encoders --delay

Exit status: 0 on a finished run (diverged or not: see ``metrics.json``),
2 for bad arguments (named in the message).
"""

import argparse
import math
import pathlib
import sys

from omni_polar_control.core.errors import OmniPolarError

CONTROLLERS = ("adaptive", "robust", "kinematic", "cartesian_pi", "platform")
PRESETS = ("paper", "practical")
PLANTS = ("eq11", "rigid_body", "mujoco")  # omni_polar_control.plants.base.PlantKind values


def _positive(name):
    def conv(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(x) and x > 0):
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text!r}")
        return x

    return conv


def _fraction(text):
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--slip must be a number, got {text!r}") from None
    if not 0.0 <= x < 1.0:
        raise argparse.ArgumentTypeError(f"--slip must be in [0, 1), got {text!r}")
    return x


def build_parser():
    """Return the argument parser of ``sim``."""
    p = argparse.ArgumentParser(prog="sim", description=__doc__.split("\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--scenario", help="a named scenario (see --list)")
    src.add_argument("--curve", help="a curve r = f(phi), e.g. 'r = 0.2 + 0.1*cos(phi)'")
    p.add_argument("--list", action="store_true", help="list the scenarios and exit")
    p.add_argument("--mode", choices=("tracking", "path"), default="tracking",
                   help="for --curve: trajectory tracking or path following (default tracking)")
    p.add_argument("--omega", type=_positive("--omega"), default=None,
                   help="for --curve: phi_d rate [rad/s] (default 0.1)")
    p.add_argument("--v-d", type=_positive("--v-d"), default=None,
                   help="for --curve --mode path: constant path speed [m/s]")
    p.add_argument("--tangent", action="store_true",
                   help="for --curve: tangent heading (Eq. 42) instead of theta_d = pi/2")
    p.add_argument("--controller", choices=CONTROLLERS, default="adaptive")
    p.add_argument("--preset", choices=PRESETS, default="practical")
    p.add_argument("--rate", type=_positive("--rate"), help="control rate [Hz]")
    p.add_argument("--duration", type=_positive("--duration"), help="run length [s]")
    p.add_argument("--settle", type=float, default=None, help="metrics from this time on [s]")
    p.add_argument("--real-encoders", action="store_true",
                   help="quantized encoders (300 ppr x4 x gear ratio) and dead reckoning")
    p.add_argument("--gear-ratio", type=_positive("--gear-ratio"), default=20.0)
    p.add_argument("--encoder-phase", type=float, default=0.5,
                   help="where the wheels start within a count, fraction in [0, 1): "
                        "0.5 mid-count (unbiased), 0 on an edge (worst case)")
    p.add_argument("--delay", action="store_true", help="one-sample command delay")
    p.add_argument("--delay-s", type=float, default=0.0, metavar="SECONDS",
                   help="command delay [s] (added to --delay), a fraction of a period too: "
                        "the graph's measured read-to-write latency, e.g. 0.0015")
    p.add_argument("--dac-bits", type=int, default=None, help="DAC resolution [bits]")
    p.add_argument("--voltage-limit", type=_positive("--voltage-limit"), default=None,
                   help="plant voltage clamp [V] (default: the scenario's)")
    p.add_argument("--random-disturbance", action="store_true",
                   help="f uniform in [-f, f] per wheel and period instead of constant")
    p.add_argument("--slip", type=_fraction, default=0.0,
                   help="wheel slip fraction (eq11 plant)")
    p.add_argument("--plant", choices=PLANTS, default=None,
                   help="plant model: eq11 (the paper's drives), rigid_body (one body on three "
                        "motor-driven wheels, with slip), mujoco (multibody, rollers); "
                        "default: the scenario's, else eq11")
    p.add_argument("--coulomb-friction", action="store_true",
                   help="eq11 plant: f against the motion with stiction instead of constant")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start-ramp", type=_positive("--start-ramp"), default=None,
                   help="start the reference from rest over this time [s] (default: off)")
    p.add_argument("--out", default=None, help="output folder (default out/sim/<name>...)")
    p.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    return p


def _list_scenarios():
    from omni_polar_control.sim.scenarios import SCENARIOS

    for s in SCENARIOS.values():
        lim = "unlimited" if s.voltage_limit is None else f"{s.voltage_limit:g} V"
        print(f"{s.name:22s} {s.kind.name.lower():15s} {s.rate_hz:6g} Hz {s.duration_s:5g} s "
              f"{lim:10s} {s.description}")


def _scenario(args, parser):
    from omni_polar_control.core.reference.references import ThetaMode
    from omni_polar_control.core.types import ReferenceKind
    from omni_polar_control.sim.scenarios import SCENARIOS, scenario_from_curve

    if args.scenario is not None:
        if args.scenario not in SCENARIOS:
            parser.error(f"--scenario: {args.scenario!r} is not one of {', '.join(SCENARIOS)}")
        sc = SCENARIOS[args.scenario]
        for opt, val in (("--v-d", args.v_d), ("--omega", args.omega)):
            if val is not None:
                parser.error(f"{opt} is for --curve only")
    else:
        kind = ReferenceKind.PATH_FOLLOWING if args.mode == "path" else ReferenceKind.TRACKING
        if args.v_d is not None and args.mode != "path":
            parser.error("--v-d needs --mode path")
        try:
            sc = scenario_from_curve(
                args.curve, kind=kind, omega=args.omega, v_d=args.v_d,
                theta_mode=ThetaMode.TANGENT if args.tangent else ThetaMode.FIXED,
            )
        except OmniPolarError as exc:
            parser.error(f"--curve {args.curve!r}: {exc}")
    changes = {}
    if args.rate is not None:
        changes["rate_hz"] = args.rate
    if args.duration is not None:
        changes["duration_s"] = args.duration
        if args.settle is None and sc.settle_time_s >= args.duration:
            changes["settle_time_s"] = 0.25 * args.duration
    if args.settle is not None:
        if not (math.isfinite(args.settle) and args.settle >= 0):
            parser.error(f"--settle must be >= 0, got {args.settle!r}")
        changes["settle_time_s"] = args.settle
    if args.plant is not None:  # the command line wins over the scenario
        from omni_polar_control.plants.base import PlantKind

        changes["plant_kind"] = PlantKind(args.plant)
    try:
        return sc.with_changes(**changes) if changes else sc
    except OmniPolarError as exc:
        parser.error(str(exc))
    return None  # unreachable


def main(argv=None):
    """Run the ``sim`` command; return the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.list:
        _list_scenarios()
        return 0
    if args.scenario is None and args.curve is None:
        parser.error("give --scenario NAME or --curve 'r = ...' (or --list)")
    if args.dac_bits is not None and not 1 <= args.dac_bits <= 32:
        parser.error(f"--dac-bits must be in [1, 32], got {args.dac_bits}")
    sc = _scenario(args, parser)

    from omni_polar_control.core.controllers import ControllerConfig, ControllerKind, Preset
    from omni_polar_control.plants.eq11 import Friction
    from omni_polar_control.sim.run_files import write_csv, write_figures, write_metrics
    from omni_polar_control.sim.simulate import FROM_SCENARIO, Disturbance, SimOptions, simulate

    kind = ControllerKind(args.controller)
    config = ControllerConfig.preset(Preset(args.preset))
    opts = SimOptions(
        real_encoders=args.real_encoders, gear_ratio=args.gear_ratio,
        encoder_phase=args.encoder_phase,
        dac_bits=args.dac_bits, delay_steps=1 if args.delay else 0, delay_s=args.delay_s,
        plant_voltage_limit=FROM_SCENARIO if args.voltage_limit is None else args.voltage_limit,
        disturbance=Disturbance.RANDOM if args.random_disturbance else Disturbance.CONSTANT,
        slip_fraction=args.slip, seed=args.seed, start_ramp_s=args.start_ramp or 0.0,
        friction=Friction.COULOMB if args.coulomb_friction else Friction.CONSTANT,
    )
    try:
        opts.validate()
    except OmniPolarError as exc:
        parser.error(str(exc))
    if kind is ControllerKind.PLATFORM:
        # The law predicts over the whole periods this run delays its voltages, as the
        # node's law over those its sync mode makes (platform_params.delay_periods_for).
        from dataclasses import replace

        from omni_polar_control.core.platform.law import platform_config

        whole = min(opts.delay_split(1.0 / sc.rate_hz)[0], 5)  # the law's range
        config = replace(config, platform=replace(platform_config(config), delay_periods=whole))
    # A bar only where it helps: runs of more than ~20k steps take a few seconds.
    steps = sc.duration_s * sc.rate_hz
    try:
        res = simulate(sc, kind, config, opts, progress=not args.quiet and steps > 20000)
    except OmniPolarError as exc:  # e.g. a plant that is not installed, or slip on rigid_body
        parser.error(str(exc))

    safe = "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in sc.name)[:60]
    out = pathlib.Path(args.out or f"out/sim/{safe}_{args.controller}_{args.preset}")
    out.mkdir(parents=True, exist_ok=True)
    write_metrics(res, out / "metrics.json")
    write_csv(res, out / "timeseries.csv")
    if not args.no_figures:
        write_figures(res, out)
    if not args.quiet:
        m = res.metrics
        plant = (sc.plant_kind or opts.plant_kind).value
        print(f"{sc.name}: {args.controller} ({args.preset}), {plant} plant, "
              f"{m['n_steps']} steps, {m['real_time_factor']:.0f}x real time")
        for key in ("rms_position_error_m", "rms_position_error_measured_m",
                    "odometry_drift_final_m", "rms_path_error_m", "max_abs_voltage_v",
                    "alpha_hat_final", "beta_hat_final", "mean_speed_scale", "diverged"):
            print(f"  {key:30s} {m[key]}")
        print(f"  written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
