"""identify: a bag of an excitation run → the robot's drive (and body) parameters as YAML.

``identify BAG --out params.yaml`` reads ``wheel_states`` (stamps, wheel
angles from the counts, applied volts, the switching latency, faults) and,
if recorded, ``excitation`` (the injected part of each command) and
``excitation/plan`` (the staircase's break-away voltages, the amplitudes, a
bound that stopped a wheel short: in the summary and the JSON's
``excitation``), fits the
models of `omni_polar_control.core.identification.result.identify`, and
writes next to ``params.yaml``: ``params.sim.yaml`` (the simulator's Eq. 11
plant with the fitted drives), ``params.json`` (every estimate with its 95 %
interval, the lumped matrices, the fit quality, the warnings, the verdict)
and ``params_validation.png`` (measured against simulated wheel speeds on
the held-back part). ``params.yaml`` is a robot description overlay: pass it
last to bringup (``--params platform.yaml robot.yaml params.yaml``). Every
value written passed the checks of the tables the nodes declare (the robot
description; the hardware node's for ``params.sim.yaml``); one that did not
is left out and named.

Exit status, the verdict (`omni_polar_control.core.identification.verdict`):
0 trusted, 3 not trusted (the files written, with a warning), 1 refused
(nothing usable; no YAML written), 2 a bad command line.

Messages are decoded with the definitions stored in the bag (rosbags'
``AnyReader``), and fields are read by name, so bags recorded before or
after a message gained a field still read; a bag whose ``wheel_states`` is
another type, or lacks a field the fit needs, is refused by name. Readings
before the first and after the last non-zero voltage are left out (the
graph starting and stopping).
"""

import argparse
import dataclasses
import json
import math
import pathlib
import sys

import numpy as np

from omni_polar_control.core.identification import plan_report
from omni_polar_control.core.identification.body import MotorConstants
from omni_polar_control.core.identification.fit import Recording, RecordingError
from omni_polar_control.core.identification.output import summary_lines, to_dict, yaml_text
from omni_polar_control.core.identification.overlay import (
    check_overlay,
    description_overlay,
    sim_rows,
)
from omni_polar_control.core.identification.plan_report import PLAN_TOPIC, parse_plan
from omni_polar_control.core.identification.result import identify
from omni_polar_control.core.identification.verdict import (
    MAX_FREE_RUN_PCT,
    MAX_INTERVAL_PCT,
    Verdict,
    judge,
    refused,
)
from omni_polar_control.core.params import robot_description

WHEEL_STATE = "omni_polar_msgs/msg/WheelState"
VOLTAGES = "omni_polar_msgs/msg/WheelVoltages"
NEEDED = ("header", "angle", "applied_voltage")
BAD_FAULTS = 1 | 2 | 4   # counter jump, counter frozen, backend: the readings are not data


def _field(msg, name, default=None):
    return getattr(msg, name, default)


def read_recording(path, namespace=""):
    """Return the `Recording` of the bag at ``path`` (see the module docstring).

    Raises
    ------
    RecordingError
        ``no wheel_states``, ``message definition``, or the bag cannot be read.
    """
    from rosbags.highlevel import AnyReader

    ns = namespace.strip("/")
    want = {f"/{ns}/{t}" if ns else f"/{t}": t for t in ("wheel_states", "excitation",
                                                         PLAN_TOPIC)}
    states, excite, plan = [], {}, None
    try:
        reader = AnyReader([pathlib.Path(path)], default_typestore=_fallback_store())
        reader.open()
    except Exception as exc:  # rosbags raises its own types for every way a bag is bad
        raise RecordingError("unreadable bag", f"{path}: {exc}") from None
    try:
        conns = {want[c.topic]: c for c in reader.connections if c.topic in want}
        if "wheel_states" not in conns:
            topics = sorted({c.topic for c in reader.connections})
            raise RecordingError("no wheel_states", f"{path} has no {next(iter(want))} topic "
                                 f"(topics: {', '.join(topics) or 'none'})")
        for name, want_type in (("wheel_states", WHEEL_STATE), ("excitation", VOLTAGES)):
            if name in conns and conns[name].msgtype != want_type:
                raise RecordingError("message definition", f"{name} in {path} is "
                                     f"{conns[name].msgtype}, not {want_type}")
        for conn, _t, raw in reader.messages(connections=list(conns.values())):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic.endswith(PLAN_TOPIC):
                plan = parse_plan(_field(msg, "data")) or plan   # the last one counts
            elif conn is conns["wheel_states"]:
                missing = [f for f in NEEDED if _field(msg, f) is None]
                if missing:
                    raise RecordingError("message definition", f"wheel_states in {path} has "
                                         f"no field {', '.join(missing)}: recorded with "
                                         "another definition of WheelState")
                states.append(msg)
            elif len(_field(msg, "voltage", ())) == 3 and _field(msg, "reading_cycle"):
                excite[int(msg.reading_cycle)] = list(msg.voltage)
    finally:
        reader.close()
    if not states:
        raise RecordingError("no wheel_states", f"the wheel_states topic of {path} is empty")
    return dataclasses.replace(_arrays(states, excite), plan=plan)


def _fallback_store():
    """Return the project's definitions, for a bag that stores none (None without ROS)."""
    try:
        from omni_polar_control.cli.recorder import typestore_with_project_types

        return typestore_with_project_types()
    except Exception:  # no install space: bags with their own definitions still read
        return None


def _arrays(states, excite):
    def stamp(m):
        return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9

    states.sort(key=stamp)
    t = np.array([stamp(m) for m in states])
    keep = np.concatenate([[True], np.diff(t) > 0.0])   # a reading recorded twice
    states = [m for m, k in zip(states, keep) if k]
    t = t[keep]
    angle = np.array([list(m.angle) for m in states], dtype=float)
    volts = np.array([list(m.applied_voltage) for m in states], dtype=float)
    latency = np.array([float(_field(m, "answer_latency", math.nan)) for m in states])
    faults = np.array([int(_field(m, "faults", 0)) for m in states])
    cycles = [int(_field(m, "cycle", 0)) for m in states]
    injected = None
    if excite:
        injected = np.full((len(states), 3), np.nan)
        for k, c in enumerate(cycles):
            if c - 1 in excite:   # volts[k] answers reading k - 1; so does its injected part
                injected[k] = excite[c - 1]
    on = np.flatnonzero(np.any(volts != 0.0, axis=1))
    lo, hi = (max(on[0] - 1, 0), min(on[-1] + 2, len(t))) if on.size else (0, len(t))
    rec = Recording(t, angle, volts, injected, latency, (faults & BAD_FAULTS) == 0)
    return rec.part(lo, hi)


def geometry_from_params(paths):
    """Return the `Geometry` the robot description files state (``/**`` rows, later wins)."""
    import yaml

    values = {}
    for path in paths:
        data = yaml.safe_load(pathlib.Path(path).read_text()) or {}
        values.update((data.get("/**") or {}).get("ros__parameters") or {})
    return robot_description.geometry(values)


def hardware_checks(description):
    """Return ``(row_check, set_check)`` of the hardware node's own table.

    ``row_check(name, value)`` is the row's check (`Param.check`, as the node
    runs on each value it is given); ``set_check(values)`` builds the node's
    configuration (`omni_polar_hw.node_config.build`) from the description
    ``{name: value}`` and ``values``, and returns ``(parameter, reason)`` of
    what it refuses (None: accepted).
    """
    from omni_polar_control.core.errors import ParameterError
    from omni_polar_hw import node_config

    rows = {p.name: p for p in node_config.PARAMETERS}

    def row_check(name, value):
        return rows[name].check(value)

    def set_check(values):
        try:
            node_config.build({**description, **values})
        except ParameterError as e:
            return e.name, e.reason
        return None

    return row_check, set_check


def overlays(result):
    """Return ``{"description" | "sim": Overlay}``: the two files' rows, checked."""
    desc = description_overlay(result)
    sim = check_overlay("hardware_node", sim_rows(result), *hardware_checks(desc.values()))
    return {"description": desc, "sim": sim}


def sim_path(out):
    """Return the simulator overlay beside ``out``: ``params.yaml`` -> ``params.sim.yaml``."""
    return out.with_name(f"{out.stem}.sim{out.suffix or '.yaml'}")


def write_overlays(files, lines, out, source=""):
    """Write the description overlay to ``out`` and the simulator's beside it; return both paths.

    ``files``: `overlays`; ``lines``: the summary, each file's heading comments.
    """
    sim = sim_path(out)
    out.write_text(yaml_text(files["description"], lines, source, "Overlay it last: bringup "
                             f"--params platform.yaml robot.yaml {out.name} (later wins)."))
    sim.write_text(yaml_text(files["sim"], lines, source, "The simulator's Eq. 11 plant: "
                             f"bringup --sim --params platform.yaml sim.yaml {out.name} "
                             f"{sim.name}."))
    return [out, sim]


def write_figure(result, path):
    """Draw measured against simulated wheel speeds on the held-back part into ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    v = result.validation
    q = result.quality
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    t = v["t"] - v["t"][0]
    for i, ax in enumerate(axes):
        ax.plot(t, v["measured"][:, i], color="0.3", lw=1.0, label="measured (encoders)")
        ax.plot(t, v["wheels"][:, i], lw=1.0, label="Eq. 11 per wheel, free run "
                f"({q['wheels']['free_run_pct'][i]:.1f} %)")
        if v["lumped"] is not None:
            ax.plot(t, v["lumped"][:, i], lw=1.0, ls="--", label="lumped model, free run "
                    f"({q['lumped']['free_run_pct'][i]:.1f} %)")
        ax.set_ylabel(f"wheel {i + 1} [rad/s]")
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time in the held-back part [s]")
    fig.suptitle("identify: wheel speeds on data the fit did not see")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _parser():
    p = argparse.ArgumentParser(prog="identify", description=__doc__.splitlines()[0])
    p.add_argument("bag", type=pathlib.Path, help="rosbag2 folder of an excitation run")
    p.add_argument("--out", type=pathlib.Path, required=True, help="YAML to write")
    p.add_argument("--params", type=pathlib.Path, nargs="+", default=[], metavar="FILE",
                   help="robot description files for L and R (default: the defaults of "
                        "config/platform.yaml)")
    p.add_argument("--namespace", default="", help="namespace the graph ran in")
    p.add_argument("--validation-share", type=float, default=0.25,
                   help="share of the run, at its end, held back for validation (0, 0.5]")
    p.add_argument("--window", type=float, default=0.05,
                   help="half-width of the fit's window [s] (default 0.05)")
    p.add_argument("--estimator", choices=("ls", "iv"), default="ls",
                   help="per-wheel fit: least squares or the injected signal as instrument")
    p.add_argument("--max-free-run-pct", type=float, default=MAX_FREE_RUN_PCT,
                   help="trusted only if the held-back free-run error of every wheel is at most "
                        f"this [%%] (default {MAX_FREE_RUN_PCT:g})")
    p.add_argument("--max-interval-pct", type=float, default=MAX_INTERVAL_PCT,
                   help="trusted only if every written drive (and body) value has a 95 %% "
                        f"interval of at most this share of it [%%] (default "
                        f"{MAX_INTERVAL_PCT:g})")
    g = p.add_argument_group("stated motor constants (all four for body mass and yaw inertia)")
    g.add_argument("--gear-ratio", type=float, help="N, motor turns per wheel turn")
    g.add_argument("--torque-constant", type=float, help="k_t [N m/A], motor side")
    g.add_argument("--armature-resistance", type=float, help="R_a [Ohm]")
    g.add_argument("--wheel-inertia", type=float,
                   help="J [kg m^2]: wheel plus rotor inertia times N^2")
    g.add_argument("--emf-constant", type=float, help="k_e [V s/rad] (default: k_t)")
    return p


def main(argv=None):
    """Entry point: ``identify BAG --out params.yaml``; returns the exit code (the verdict)."""
    p = _parser()
    args = p.parse_args(argv)
    if not (args.bag / "metadata.yaml").is_file():
        p.error(f"bag: {args.bag} is not a rosbag2 folder (no metadata.yaml)")
    names = ("gear_ratio", "torque_constant", "armature_resistance", "wheel_inertia")
    given = [getattr(args, n) is not None for n in names]
    if any(given) and not all(given):
        p.error("the motor constants go together: --gear-ratio, --torque-constant, "
                "--armature-resistance and --wheel-inertia")
    for name in ("max_free_run_pct", "max_interval_pct"):
        if not getattr(args, name) > 0.0:
            p.error(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    out = args.out
    record = out.with_suffix(".json")
    rec = None
    try:
        constants = MotorConstants(*(getattr(args, n) for n in names),
                                   emf_constant=args.emf_constant) if all(given) else None
        geometry = geometry_from_params(args.params) if args.params \
            else robot_description.geometry({})
        rec = read_recording(args.bag, args.namespace)
        result = identify(rec, geometry, constants, args.validation_share, args.window,
                          estimator=args.estimator)
    except (RecordingError, ValueError) as exc:
        judgement = refused(str(exc))
        out.parent.mkdir(parents=True, exist_ok=True)
        data = {"verdict": judgement.to_dict()}
        plan = None if rec is None else rec.plan   # why the wheels hardly moved, if recorded
        if plan is not None:
            data["excitation"] = plan_report.plan_record(plan, [math.nan] * 3)
        record.write_text(json.dumps(data, indent=1) + "\n")
        print(f"identify: {exc}", file=sys.stderr)
        for line in plan_report.plan_lines(plan) if plan is not None else ():
            print(f"identify: {line}", file=sys.stderr)
        print(f"identify: VERDICT: refused; wrote {record} only", file=sys.stderr)
        return judgement.verdict.exit_code
    files = overlays(result)
    judgement = judge(result, [files["description"], files["sim"]],
                      args.max_free_run_pct, args.max_interval_pct)
    fitted_fc = [w.fc for w in result.wheels]
    lines = summary_lines(result, judgement, files["description"]) \
        + plan_report.summary_lines(rec.plan, result.alpha, fitted_fc)
    out.parent.mkdir(parents=True, exist_ok=True)
    wrote = [] if judgement.verdict is Verdict.REFUSED \
        else write_overlays(files, lines, out, str(args.bag))
    data = to_dict(result, judgement, files)
    if rec.plan is not None:
        data["excitation"] = plan_report.plan_record(rec.plan, result.alpha)
    record.write_text(json.dumps(data, indent=1) + "\n")
    figure = out.with_name(f"{out.stem}_validation.png")
    write_figure(result, figure)
    wrote += [record, figure]
    for line in lines:
        print(f"identify: {line}")
    print(f"identify: wrote {', '.join(str(w) for w in wrote)}")
    if judgement.verdict is not Verdict.TRUSTED:
        print(f"identify: WARNING: {judgement.verdict.value}: "
              + "; ".join(judgement.reasons), file=sys.stderr)
    return judgement.verdict.exit_code


if __name__ == "__main__":
    sys.exit(main())
