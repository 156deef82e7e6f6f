"""bench_family on Dask: a LocalCluster gives the same figures as the runs in-process."""

import os
import pathlib
import sys

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "benchmarks"))

import bench_family  # noqa: E402
import family_runs  # noqa: E402

SEED = 5


def test_two_draws_on_a_local_cluster_equal_the_same_draws_in_process():
    # Draws 0 and 2: both rigid_body (even draws), ten seconds of ellipse-robot each.
    case_list = family_runs.cases(SEED, [0, 2], ["ellipse-robot"], ["platform", "cartesian_pi"],
                                  10.0)
    on_dask = bench_family.run_all(case_list, workers=2, progress=False,
                                   cluster_kw={"processes": False})
    local = [family_runs.run_case(c) for c in case_list]
    strip = [(c, {k: v for k, v in m.items() if k != "wall_s"}) for c, m in on_dask]
    assert strip == [(c, {k: v for k, v in m.items() if k != "wall_s"}) for c, m in local]
    rows = family_runs.pair_rows(local)
    assert [(r["draw"], r["controller"]) for r in rows] == [(0, "platform"), (2, "platform")]
    # The draws differ (their plants do): their figures are not the same numbers.
    assert rows[0]["ratio_measured"] != rows[1]["ratio_measured"]
    assert all(r["u_ratio"] > 0 and 0.0 <= r["saturated"] <= 1.0 for r in rows)
    assert "mass_hat" in rows[0]["estimates"]
    assert "| ellipse-robot | platform | 2 |" in "\n".join(bench_family.summary_lines(rows))
