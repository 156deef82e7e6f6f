"""A refactoring changes no number: bench_plants' runs at two commits, array by array.

Run from the repository root in the built environment::

    source tools/env.sh
    python benchmarks/bench_refactor.py BEFORE [AFTER] [--sweep-runs 20] [--patch FILE]

Each commit (AFTER: ``HEAD``) is checked out into a temporary worktree, and this
script runs itself there (``--dump DIR``) on that commit's ``bench_plants``
cases (its table, and a sweep of ``--sweep-runs`` random platforms), saving
every run's time series: the true and measured pose, the reference, the wheel
speeds, both voltages and each estimate. ``--patch`` applies a diff to the AFTER
worktree first (``git apply``): a default the refactoring changed on purpose
put back, so that the rest is compared alone.

Printed per law: the runs; those bit-identical; those within 1e-9 over the
whole run (each series' difference relative to its own largest magnitude);
the earliest first difference and the largest one at a run's first
difference (a rewritten formula's last bits: ~1e-16); and for the others the
first sample over 1e-9. A closed loop can grow a last-bit difference: a
discontinuous law (the robust term's sgn) takes the other branch where its
argument is near 0, and contacts (the MuJoCo plant) amplify it.
"""

import argparse
import hashlib
import multiprocessing
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

SERIES = ("t", "z", "z_meas", "z_d", "omega", "omega_meas", "voltage", "voltage_cmd")
LIMIT = 1e-9


def _dump_one(job):
    """Run one case of the cwd's bench_plants; save its series under ``out``."""
    import plant_runs

    case, out = job
    box = {}
    simulate = plant_runs.simulate

    def keep(*a, **k):
        box["res"] = res = simulate(*a, **k)
        return res

    plant_runs.simulate = keep
    plant_runs.run_case(case)
    res = box["res"]
    arrays = {n: np.asarray(getattr(res, n), dtype=float) for n in SERIES}
    arrays.update({"est_" + k: np.asarray(v, dtype=float) for k, v in res.estimates.items()})
    name = "__".join([case[0], case[2], case[3], "_".join(map(str, case[8]))])
    np.savez(pathlib.Path(out) / f"{name}.npz", **arrays)


def dump(out, sweep_runs, controllers):
    """Save every case's series of the bench_plants in the current directory."""
    root = pathlib.Path.cwd()
    sys.path[:0] = [str(root / "benchmarks"), str(root)]
    import bench_plants as bp

    spec = dict(bp.FULL)
    kinds = controllers or [k.value for k in bp.ControllerKind
                            if k is not bp.ControllerKind.KINEMATIC]
    platforms = bp.sweep_platforms(sweep_runs, 2024)
    cases = bp.table_cases(kinds, "practical", spec["table"]) \
        + bp.sweep_cases(kinds, "practical", platforms, spec["sweep"])
    pathlib.Path(out).mkdir(parents=True, exist_ok=True)
    with multiprocessing.Pool(2) as pool:
        pool.map(_dump_one, [(c, out) for c in cases], chunksize=1)


def compare(before, after):
    """Return ``{law: [(run, bit_identical, first_over_s, (first_diff_s, its_dev)), ...]}``."""
    rows = {}
    for f in sorted(pathlib.Path(before).glob("*.npz")):
        a, b = np.load(f), np.load(pathlib.Path(after) / f.name)
        if set(a.files) != set(b.files):
            raise SystemExit(f"{f.name}: different series {sorted(set(a.files) ^ set(b.files))}")
        n = len(a["t"])
        dev = np.zeros(n)
        for k in a.files:
            x, y = a[k].reshape(n, -1), b[k].reshape(n, -1)
            dev = np.maximum(dev, (np.abs(x - y) / max(np.max(np.abs(x)), 1e-300)).max(axis=1))
        over, differ = np.flatnonzero(dev > LIMIT), np.flatnonzero(dev)
        first = None if not over.size else float(a["t"][over[0]])
        start = None if not differ.size else (float(a["t"][differ[0]]), float(dev[differ[0]]))
        law = f.name.split("__")[0]
        rows.setdefault(law, []).append((f.stem, not dev.any(), first, start))
    return rows


def table(rows):
    lines = ["| law | runs | bit-identical | within 1e-9 all run | first difference: earliest "
             "[s], largest there | the others: first sample over 1e-9 [s] |",
             "|---|---|---|---|---|---|"]
    for law, rs in sorted(rows.items()):
        starts = [r[3] for r in rs if r[3] is not None]
        start = "-" if not starts else (f"{min(t for t, _ in starts):.2f}, "
                                        f"{max(d for _, d in starts):.0e}")
        others = "; ".join(f"{r[0].split('__', 1)[1]} {r[2]:.2f}"
                           for r in rs if r[2] is not None) or "-"
        lines.append(f"| {law} | {len(rs)} | {sum(r[1] for r in rs)} | "
                     f"{sum(r[2] is None for r in rs)} | {start} | {others} |")
    return "\n".join(lines)


def worktree(rev, parent, patch=None):
    path = pathlib.Path(parent) / hashlib.sha1(rev.encode()).hexdigest()[:8]
    subprocess.run(["git", "worktree", "add", "-q", "--detach", str(path), rev], check=True)
    if patch:
        subprocess.run(["git", "apply", str(pathlib.Path(patch).resolve())], cwd=path, check=True)
    return path


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("before", nargs="?")
    ap.add_argument("after", nargs="?", default="HEAD")
    ap.add_argument("--sweep-runs", type=int, default=20)
    ap.add_argument("--controllers", nargs="+", default=None, metavar="KIND")
    ap.add_argument("--patch", help="a diff applied to the AFTER worktree (git apply)")
    ap.add_argument("--dump", metavar="DIR", help=argparse.SUPPRESS)  # the child's mode
    args = ap.parse_args(argv)
    if args.dump:
        return dump(args.dump, args.sweep_runs, args.controllers)
    if args.before is None:
        ap.error("BEFORE (a commit) is required")
    me = pathlib.Path(__file__).resolve()
    with tempfile.TemporaryDirectory(prefix="bench_refactor_") as tmp:
        trees = []
        try:
            for label, rev in (("before", args.before), ("after", args.after)):
                tree = worktree(rev, tmp, args.patch if label == "after" else None)
                trees.append(tree)
                extra = ["--controllers", *args.controllers] if args.controllers else []
                subprocess.run([sys.executable, str(me), "--dump", str(pathlib.Path(tmp, label)),
                                "--sweep-runs", str(args.sweep_runs), *extra],
                               cwd=tree, check=True)
            print(table(compare(pathlib.Path(tmp, "before"), pathlib.Path(tmp, "after"))))
        finally:
            for tree in trees:
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], check=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
