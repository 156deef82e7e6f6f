"""The whole graph fuzzed while it drives (``bringup --sim``, `benchmarks.fuzz_runs`).

Every topic a node of the graph subscribes to (found in the graph, ``estop``
left out) gets `COUNT` bad messages in turn (NaN, inf, huge values, wrong
frames, stamps from the past and the future, duplicates, reordered pairs,
short and long arrays; random, cut and padded bytes on the two topics the
nodes read raw); every declared parameter of every node gets its out-of-range,
NaN and wrong-type values; ``trajectory_node/run`` gets goals with bad values.
Judged on the product's records: no node leaves the graph and bringup runs
on; no DAC write (the hardware node's write log) nor product ``wheel_states``
applies a non-finite voltage or one beyond ``output.model_limit_v``; every
refused value has a reason and none that must be refused is taken; every bad
goal is aborted with a message; after each topic's burst the graph drives
again within 2 s (the hardware node's DAC log: 0.3 s of driving writes). The benchmark
(``benchmarks/bench_fuzz.py``) runs 5000 messages per topic.
"""

import pytest

from benchmarks.fuzz_runs import KNOWN_INPUTS, RECOVERY_LIMIT_S, FuzzGraph, table

pytestmark = pytest.mark.graph
DOMAIN = 166
COUNT = 200
GOALS = 6


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory):
    with FuzzGraph(DOMAIN, str(tmp_path_factory.mktemp("fuzz"))) as g:
        assert g.wait_driving(), open(g.log).read()[-3000:]
        fig = g.run(COUNT, GOALS)
        print(table(fig))
        yield fig, g
    assert g.exit_code == 0, open(g.log).read()[-3000:]


def test_every_known_input_is_found_and_fuzzed(fuzzed):
    fig, _ = fuzzed
    assert set(KNOWN_INPUTS) <= set(fig["topics"]), sorted(fig["topics"])
    assert "/estop" not in fig["topics"]
    assert all(row["sent"] == COUNT for row in fig["topics"].values()), fig["topics"]
    raw = fig["topics"]["/polar_pose"]["kinds"]
    assert raw.get("random_bytes", 0) + raw.get("truncated_bytes", 0) > 0, raw


def test_no_node_dies_and_no_voltage_is_bad(fuzzed):
    fig, _ = fuzzed
    assert not any(row["lost"] for row in fig["topics"].values()), fig["topics"]
    assert not fig["lost_at_end"], fig["lost_at_end"]
    assert fig["voltages"] == {}, fig["voltages"]
    assert fig["limit"] > 0.0


def test_every_refused_parameter_has_a_reason_and_no_bad_value_is_taken(fuzzed):
    fig, _ = fuzzed
    assert set(fig["params"]) >= {"hardware_node", "odometry_node", "trajectory_node",
                                  "controller_node"}
    for node, p in fig["params"].items():
        assert p["params"] > 0 and p["refused"] > 0, (node, p)
        assert p["no_reason"] == 0 and p["accepted_bad"] == 0, (node, p["examples"])


def test_bad_goals_are_aborted_with_a_message(fuzzed):
    a = fuzzed[0]["action"]
    assert a["sent"] == GOALS and a["goal_ran"] == 0, a
    assert a["aborted"] + a["rejected"] == GOALS, a


def test_after_each_burst_the_graph_drives_again_within_2_s(fuzzed):
    fig, _ = fuzzed
    late = {t: row["recovery_s"] for t, row in fig["topics"].items()
            if row["recovery_s"] is None or row["recovery_s"] > RECOVERY_LIMIT_S}
    assert not late, (late, fig["topics"])
