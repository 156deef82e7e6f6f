"""The graph waits through a hold and resumes without a lurch (sim backend, robot ellipse).

One graph (the four node executables as four processes, ``config/sim.yaml``)
runs three holds in turn (`benchmarks.recovery_runs`): an e-stop (cleared, then ``~/start``), the
controller process stopped (SIGSTOP / SIGCONT) and the trajectory process
stopped, each for ``HOLD`` s. After each: the robot's true speed from the
release to 3 s after the resume stays within 1.5x the path speed (the
reference's largest, before the fault and after the resume: the ellipse's
varies 1.4x along it; it lurched at 3-4.5x when the reference ran on through
the hold), |U| within 12 V (the
saturation is 24 V), every estimate within 2 % of its value before the fault
(frozen through the hold), and the position error is back under 2 mm
within 10 s. The benchmark runs the same with 5 s holds.

The same stops beside two busy loops: ``test/test_graph_stops.py``.
"""

import pytest

from benchmarks.recovery_runs import RecoveryGraph

pytestmark = pytest.mark.graph
DOMAIN = 131
HOLD = 3.0
# The e-stop case holds 5 s, as the benchmark does (the robot coasts to rest in ~2.5 s
# with 0 V; the person releasing the e-stop takes longer than that).
HOLD_BY_CASE = {"estop": 5.0}
# The goal. The robot coasts 30-60 mm past the point where the reference waits; resumed
# there, the reference lay behind it and the reversal asked 10-13.6 V. Rejoining the path
# where it stands (trajectory_node, core.reference.rejoin): 7-10.1 V in bench_recovery quiet,
# 6.9-9.7 V with two busy loops on both cores (7.0-9.3 V in this file so), the rest being
# the start from rest against friction plus load stalls of 60-80 ms: a margin of ~2 V.
U_MAX = 12.0
WINDOW = 5.0


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    log_dir = str(tmp_path_factory.mktemp("hold"))
    with RecoveryGraph(DOMAIN, log_dir) as g:
        assert g.wait_tracking(), "the graph never ran 4 s without a hold"
        yield g


def _check(fig):
    print(fig)
    assert fig["path_speed"] > 0.01, fig  # the robot was moving: the peak can fail
    assert fig["peak_speed"] <= 1.5 * fig["path_speed"], fig
    assert fig["peak_u"] <= U_MAX, fig
    assert fig["estimate_change"] <= 0.02, fig
    assert fig["back_s"] is not None and fig["back_s"] <= WINDOW, fig


@pytest.mark.parametrize("case", ["estop", "controller", "trajectory"])
def test_hold_and_resume_without_a_lurch(graph, case):
    fig = graph.run_case(case, HOLD_BY_CASE.get(case, HOLD), window_s=WINDOW)
    if case == "estop":
        assert 1 in fig["hold_reasons"], fig  # HOLD_ESTOP: the controller knew why
    _check(fig)
    assert graph.wait_tracking(timeout=20.0, settle=1.0)
