"""The emulated serial board in a process of its own (``-m omni_polar_hw.emulation.board_cli``).

Prints the port (the pty's path, or ``--link``) on its first line of
stdout, then answers the serial backend until SIGTERM or SIGINT, and then
writes ``--summary`` (JSON: requests received, watchdog trips, and with a
plant its time, true pose, substeps and lagged time). Its own process, so a
test's listener or the host never shares its interpreter (and GIL) with it.

``--family-draw I`` (with ``--family-seed S``, default the family
benchmark's) puts draw I of the plant family behind the board, as the
hardware node's ``sim.family_draw`` / ``sim.family_seed`` do on the sim
backend (`omni_polar_hw.emulation.board_plant`); without it the counts follow
the codes (``--counts-per-code-s``). ``--params FILE`` reads the hardware
node's rows (its section and ``/**``: the robot description, outputs,
encoder) as the node would, so the board decodes and counts as the host does.
"""

import argparse
import json
import pathlib
import signal
import sys

from omni_polar_control.plants.family import FAMILY_SEED


def parse_args(argv=None):
    """Parse the command line (see the module docstring)."""
    p = argparse.ArgumentParser(prog="board_cli", description=__doc__.split("\n")[0])
    p.add_argument("--family-draw", type=int, default=-1,
                   help="plant family draw behind the board (>= 0; -1 = none: the counts "
                        "follow the codes)")
    p.add_argument("--family-seed", type=int, default=FAMILY_SEED,
                   help=f"seed of the family (default {FAMILY_SEED}, the family benchmark's)")
    p.add_argument("--counts-per-code-s", type=float, default=10.0,
                   help="without a plant: encoder speed per code from zero [counts/s]")
    p.add_argument("--link", type=pathlib.Path, default=None,
                   help="make the port this path, a symlink to the pty (remade at a replug)")
    p.add_argument("--params", type=pathlib.Path, nargs="+", default=[], metavar="FILE",
                   help="ROS params files: their '/**' and hardware_node rows, in order")
    p.add_argument("--summary", type=pathlib.Path, default=None,
                   help="write what the board did here (JSON) when stopped")
    args = p.parse_args(argv)
    if args.family_draw < -1 or args.family_seed < 0:
        p.error("--family-draw must be >= -1 and --family-seed >= 0")
    return args


def node_values(paths):
    """Return the hardware node's parameter values of the params files ``paths``."""
    import yaml

    values = {}
    for path in paths:
        doc = yaml.safe_load(pathlib.Path(path).read_text()) or {}
        for section in ("/**", "hardware_node"):
            values.update((doc.get(section) or {}).get("ros__parameters") or {})
    return values


def make_board(args):
    """Return the (not started) `BoardEmulator` the arguments describe."""
    from omni_polar_hw.emulation.board import BoardEmulator
    from omni_polar_hw.emulation.board_plant import BoardPlant

    plant = None
    if args.family_draw >= 0:
        keep = ("robot.", "output.", "encoder.")  # what the board shares with the host
        values = {k: v for k, v in node_values(args.params).items() if k.startswith(keep)}
        plant = BoardPlant.of_family(args.family_seed, args.family_draw, values)
    return BoardEmulator(counts_per_code_s=args.counts_per_code_s, link=args.link, plant=plant)


def summary(board):
    """Return what ``board`` did, as a JSON-ready dict."""
    out = {"received": {t.name: n for t, n in board.received.items()},
           "watchdog_trips": board.watchdog_trips, "resets": board.resets}
    if board.plant is not None:
        out.update(board.plant.summary())
    return out


def main(argv=None):
    """Run the board until SIGTERM / SIGINT; return 0."""
    args = parse_args(argv)
    board = make_board(args).start()
    print(board.port, flush=True)
    stop = []
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.append(1))
    while not stop:
        signal.pause()
    board.stop()
    if args.summary is not None:
        args.summary.write_text(json.dumps(summary(board), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
