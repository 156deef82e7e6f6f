"""Stopped processes drive again within 3 s, beside two busy loops, on UDP (the robot's way).

The graph (the four node executables as four processes, ``config/sim.yaml``,
robot ellipse, sim backend) runs in a network namespace of its own with only
its loopback (`netns.Loopback`), SUBNET discovery and Fast DDS on UDP alone,
as bringup runs the robot (`omni_polar_control.cli.processes.child_env`):
after a stop of a second or more, Fast DDS's shared memory sometimes left the
stopped process deaf to one peer for good (docs/results.md,
stopped-processes-transports). With two busy loops beside it
(`benchmarks.stop_runs`) the controller is stopped for ``HOLD`` s three times,
the hardware and the trajectory processes once each. Judged on the hardware
node's own write log (nothing here listens over DDS): every time the graph
drives again within 3 s of SIGCONT, and no write from SIGCONT to 3 s after the
resume is above ``U_MAX`` (its first law step once continued the 3 s old
state and wrote 24 V). ``benchmarks/bench_stop.py`` runs 50 of each.
"""

import pytest

from benchmarks.stop_runs import U_MAX, StopGraph, stop_once, wait_driving, write_log_params

pytestmark = pytest.mark.graph
DOMAIN = 132
HOLD = 3.0


@pytest.fixture(scope="module")
def graph(tmp_path_factory):
    from netns import support

    mode, why = support()
    if mode is None:
        pytest.skip(f"STOP TEST NOT RUN: network namespaces unavailable: {why}")
    log_dir = str(tmp_path_factory.mktemp("stops"))
    with StopGraph(DOMAIN, log_dir, params=write_log_params(log_dir)) as g:
        assert wait_driving(g), f"the graph never drove 2 s on end; see {log_dir}"
        yield g


@pytest.fixture
def busy(graph, tmp_path):
    from rosproc import busy_loops, stop

    loops = busy_loops(str(tmp_path))
    yield loops
    for p in loops:
        stop(p)


@pytest.mark.parametrize(("proc", "times"), [("controller", 3), ("hardware", 1),
                                             ("trajectory", 1)])
def test_stopped_beside_busy_loops_drives_again_within_3_s(graph, busy, proc, times):
    for _ in range(times):
        assert wait_driving(graph), "not driving before the stop"
        r = stop_once(graph, proc, HOLD, give_up_s=3.0)
        print(r)
        assert r["still_s"] >= 0.5 * HOLD, r  # the stop was seen: the outputs held
        assert r["resumed_s"] is not None, r
        assert r["peak_v"] <= U_MAX, r
