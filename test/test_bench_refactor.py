"""bench_refactor's comparison of two commits' runs, on made-up series (no simulation)."""

import numpy as np

from benchmarks.bench_refactor import compare, table


def _save(folder, name, u):
    t = np.arange(len(u)) * 0.01
    np.savez(folder / f"{name}.npz", t=t, voltage=np.asarray(u, dtype=float))


def test_identical_within_and_diverged_runs_are_told_apart(tmp_path):
    before, after = tmp_path / "before", tmp_path / "after"
    before.mkdir()
    after.mkdir()
    u = np.linspace(1.0, 10.0, 100)
    _save(before, "robust__eq11__ellipse-robot__table_None", u)
    _save(after, "robust__eq11__ellipse-robot__table_None", u)        # bit-identical
    _save(before, "robust__mujoco__ellipse-robot__table_12.0", u)
    _save(after, "robust__mujoco__ellipse-robot__table_12.0", u * (1 + 1e-12))  # within
    _save(before, "adaptive__mujoco__limacon-x10__table_20.0", u)
    jump = u.copy()
    jump[40] += 1e-14          # the last bits, one sample before ...
    jump[41:] += 0.5           # ... the other branch: 0.5 / 10 = 5e-2 relative
    _save(after, "adaptive__mujoco__limacon-x10__table_20.0", jump)
    rows = compare(before, after)
    assert [r[1:3] for r in rows["robust"]] == [(True, None), (False, None)]
    (name, identical, first, (t_diff, d_diff)), = rows["adaptive"]
    assert not identical and abs(first - 0.41) < 1e-9
    assert abs(t_diff - 0.40) < 1e-9 and abs(d_diff - 1e-15) < 1e-16  # 1e-14 / 10
    text = table(rows)
    # The within run differs from its first sample on: 1.0 * 1e-12 / 10 (the series' largest).
    assert "| robust | 2 | 1 | 2 | 0.00, 1e-13 | - |" in text
    assert "| adaptive | 1 | 0 | 0 | 0.40, 1e-15 | mujoco__limacon-x10__table_20.0 0.41 |" in text
