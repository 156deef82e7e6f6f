"""Bringup's service calls survive a lost reply (cli/service_calls.py).

A real rclpy server in this process stands in for ``hardware_node`` (a
lifecycle ``change_state`` + ``get_state``) and ``trajectory_node/start``; it
drops chosen replies, as a loaded machine does when the reply goes out before
the client's reply reader is matched.
"""

import threading

import pytest
import rclpy
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.executors import SingleThreadedExecutor
from std_srvs.srv import Trigger

from omni_polar_control.cli.service_calls import GOAL_STATE, CallBudget, ServiceCaller

pytestmark = pytest.mark.graph

DOMAIN = 141  # no other test uses it
BUDGET = CallBudget(tries=3, timeout_s=1.0, ready_timeout_s=8.0)


class StandIn:
    """Serves the calls; ``drop[name]`` says how many coming replies to drop.

    ``apply_dropped`` says whether a dropped change_state still takes effect
    (the reply lost) or not (the request lost before the node acted).
    """

    def __init__(self):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = rclpy.create_node("stand_in", context=self.context)
        self.state = State.PRIMARY_STATE_UNCONFIGURED
        self.calls = {"change_state": 0, "get_state": 0, "start": 0}
        self.drop = dict.fromkeys(self.calls, 0)
        self.apply_dropped = True
        self.running = False
        self._services = {
            "change_state": self.node.create_service(
                ChangeState, "hardware_node/change_state", self._on_change),
            "get_state": self.node.create_service(
                GetState, "hardware_node/get_state", self._on_get),
            "start": self.node.create_service(Trigger, "trajectory_node/start", self._on_start),
        }
        for name, srv in self._services.items():
            real_send = srv.send_response
            srv.send_response = lambda res, header, name=name, send=real_send: (
                self._send(name, send, res, header))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._run = True
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _send(self, name, send, res, header):
        if self.drop[name] > 0:
            self.drop[name] -= 1
            return
        send(res, header)

    def _on_change(self, req, res):
        self.calls["change_state"] += 1
        lost_request = self.drop["change_state"] > 0 and not self.apply_dropped
        goal = GOAL_STATE[req.transition.id]
        # A real lifecycle node refuses a transition that does not start from its state.
        legal = {Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_UNCONFIGURED,
                 Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_INACTIVE,
                 Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_ACTIVE}
        res.success = self.state == legal[req.transition.id]
        if res.success and not lost_request:
            self.state = goal
        return res

    def _on_get(self, _req, res):
        self.calls["get_state"] += 1
        res.current_state.id = self.state
        return res

    def _on_start(self, _req, res):
        # Like trajectory_node's ~/start: a second start while running changes nothing.
        self.calls["start"] += 1
        self.running = True
        res.success, res.message = True, "running"
        return res

    def _spin(self):
        while self._run and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self):
        self._run = False
        self._thread.join(2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture(scope="module")
def graph():
    server = StandIn()
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node("bringup_monitor", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    caller = ServiceCaller(node, BUDGET, executor)
    # As bringup does: the clients exist before the calls.
    caller.prepare([(ChangeState, "hardware_node/change_state"),
                    (GetState, "hardware_node/get_state"), (Trigger, "trajectory_node/start")])
    yield server, caller
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    server.close()


def test_start_answered_only_the_second_time_still_starts(graph):
    server, caller = graph
    server.calls["start"] = 0
    server.drop["start"] = 1
    res, why = caller.call(Trigger, "trajectory_node/start", Trigger.Request())
    assert res is not None and res.success, why
    # First call's reply dropped, the retry answered: exactly two calls reached the node.
    assert server.calls["start"] == 2
    assert server.running


def test_transition_done_with_its_reply_lost_is_not_retried_blindly(graph):
    server, caller = graph
    server.state = State.PRIMARY_STATE_UNCONFIGURED
    server.calls.update(change_state=0, get_state=0)
    server.apply_dropped, server.drop["change_state"] = True, 1
    ok, why = caller.transition("hardware_node", Transition.TRANSITION_CONFIGURE)
    assert ok, why
    # The node configured but its reply was lost: get_state shows inactive, so no
    # second change_state (a blind one would be refused: configure from inactive).
    assert server.calls["change_state"] == 1
    assert server.calls["get_state"] >= 1
    assert server.state == State.PRIMARY_STATE_INACTIVE


def test_transition_whose_request_was_lost_is_called_again(graph):
    server, caller = graph
    server.state = State.PRIMARY_STATE_INACTIVE
    server.calls.update(change_state=0, get_state=0)
    server.apply_dropped, server.drop["change_state"] = False, 1
    ok, why = caller.transition("hardware_node", Transition.TRANSITION_ACTIVATE)
    assert ok, why
    # The first call did nothing and got no reply; get_state says still inactive:
    # the retry activates.
    assert server.calls["change_state"] == 2
    assert server.state == State.PRIMARY_STATE_ACTIVE
    # The stop sequence, its reply lost too: deactivation still known to have happened.
    server.apply_dropped, server.drop["change_state"] = True, 1
    ok, why = caller.transition("hardware_node", Transition.TRANSITION_DEACTIVATE,
                                CallBudget(tries=2, timeout_s=1.0, ready_timeout_s=2.0))
    assert ok, why
    assert server.state == State.PRIMARY_STATE_INACTIVE


def test_failures_say_which_step_and_why(graph):
    server, caller = graph
    # Every reply lost and nothing applied: the budget runs out and says so.
    server.state = State.PRIMARY_STATE_INACTIVE
    server.apply_dropped, server.drop["change_state"] = False, 2
    ok, why = caller.transition("hardware_node", Transition.TRANSITION_ACTIVATE,
                                CallBudget(tries=2, timeout_s=0.5, ready_timeout_s=2.0))
    assert not ok
    assert why.startswith("2 tries") and "no reply from hardware_node/change_state" in why
    # A refusal (activate from unconfigured: not a legal start) is not retried.
    server.state = State.PRIMARY_STATE_UNCONFIGURED
    server.calls["change_state"] = 0
    ok, why = caller.transition("hardware_node", Transition.TRANSITION_ACTIVATE)
    assert not ok and "refused" in why
    assert server.calls["change_state"] == 1
    # A service nobody offers.
    res, why = caller.call(Trigger, "nobody/start", Trigger.Request(),
                           CallBudget(tries=1, timeout_s=0.5, ready_timeout_s=0.5))
    assert res is None and "nobody/start is not offered" in why
