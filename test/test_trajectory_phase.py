"""The trajectory node ticks between controller_states, at its own rate on average.

The node in this test's process, its clocks (node time and ``time.monotonic``)
replaced by one hand-set clock and its executor never spun: the test delivers
each controller_state by calling ``on_state``, and fires the timer by calling
its callback at the instant it is armed for. The ticks are the references the
node publishes. ``rate_hz`` 100: period P = 10 ms.
"""

import types

import pytest

pytestmark = pytest.mark.ros
P = 0.01
T0 = 100.0  # [s] the hand-set clock at the test's time 0


@pytest.fixture
def node_factory(monkeypatch):
    import rclpy
    from rclpy.parameter import Parameter

    from omni_polar_control.nodes import trajectory_node
    from omni_polar_control.nodes.trajectory_node import TrajectoryNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=64)
    clock = [T0]
    monkeypatch.setattr(trajectory_node, "time", types.SimpleNamespace(monotonic=lambda: clock[0]))
    made = []

    def make(**overrides):
        params = [Parameter("rate_hz", value=1.0 / P)]
        params += [Parameter(k, value=v) for k, v in overrides.items()]
        node = TrajectoryNode(context=ctx, parameter_overrides=params)
        node.get_clock = lambda: types.SimpleNamespace(
            now=lambda: types.SimpleNamespace(nanoseconds=round(clock[0] * 1e9)))
        ticks = []
        node.pub = types.SimpleNamespace(publish=lambda msg: ticks.append(clock[0] - T0))
        made.append(node)
        return node, clock, ticks

    yield make
    for n in made:
        n.destroy_node()
    rclpy.try_shutdown(context=ctx)


def _state():
    from omni_polar_msgs.msg import ControllerState

    return ControllerState(status=ControllerState.STATUS_RUNNING, speed_scale=1.0)


def _run(node, clock, state_times, end):
    """Deliver states at ``state_times`` [s], then run to ``end`` [s].

    Whenever the node arms its timer for a shot, the timer fires at that instant.
    """
    shot = None

    def fire_until(t):
        nonlocal shot
        if shot is not None and shot <= t:
            clock[0] = T0 + shot
            node._on_timer()
            shot = None

    for t in state_times:
        fire_until(t)
        clock[0] = T0 + t
        node.on_state(_state())
        if node._shot and shot is None:
            shot = t + node.timer.timer_period_ns * 1e-9
    fire_until(end)


def test_the_tick_moves_between_controller_states(node_factory):
    node, clock, ticks = node_factory()
    clock[0] = T0
    node._on_timer()  # a tick at the timer's phase: the schedule's next at P
    # States every P, 0.6 P after it. The first (no gap known yet) is 0.4 P before
    # the next tick is due, more than a quarter period early: no tick, the timer
    # restarted (a period from now, the fallback). The second, at 1.6 P, plans its
    # tick 0.4 of the gap on, at 2.0 P, past the due one: armed. From then on each
    # state plans one 0.4 P after it: 3.0, 4.0 P.
    _run(node, clock, [0.6 * P], 0.6 * P)
    assert ticks == [0.0] and not node._shot
    assert node.timer.timer_period_ns == round(P * 1e9)
    _run(node, clock, [(0.6 + k) * P for k in range(1, 4)], 4.2 * P)
    assert [round(t / P, 3) for t in ticks] == [0.0, 2.0, 3.0, 4.0]
    # After each shot the timer is back at the period, restarted: the fallback.
    assert node.timer.timer_period_ns == round(P * 1e9) and not node._shot
    assert node.timer.time_until_next_call() > 0.5 * P * 1e9


def test_faster_states_keep_the_reference_at_its_rate(node_factory):
    node, clock, ticks = node_factory()
    # A controller at 500 Hz: a state every 0.2 P, from 0 to 99.8 P. The first ticks
    # at once (no gap known); each later one plans a tick 0.4 of the gap (0.08 P) on,
    # taken when that is at most a quarter period before the due one: from the states
    # at 0.8, 1.8, ... 99.8 P, ticks at 0.88, 1.88, ... 99.88 P: 101, one per period (a
    # tick per 0.8 P would be 125).
    _run(node, clock, [k * 0.2 * P for k in range(500)], 101 * P)
    gaps = [b - a for a, b in zip(ticks, ticks[1:])]
    assert len(ticks) == 101, len(ticks)
    assert abs(ticks[1] - 0.88 * P) < 1e-9 and abs(ticks[-1] - 99.88 * P) < 1e-9, ticks
    assert min(gaps) >= 0.88 * P - 1e-9, min(gaps)


def test_off_it_ticks_on_the_timer_only(node_factory):
    node, clock, ticks = node_factory(tick_between_samples=False)
    _run(node, clock, [k * P for k in range(10)], 10 * P)
    assert ticks == [] and not node._shot
