"""Service calls for bringup that survive a lost reply: kept clients, retries, state checks.

On a loaded machine a service's reply can go missing: the server answers before
a freshly made client's response reader is matched, and the server logs "failed
to send response". So bringup makes each client once, before the nodes come up
(both directions get matched while the graph starts), waits until the service
is ready, and retries each call within a bounded budget. A lifecycle transition
whose reply was lost may still have happened: before each retry the node's
state is read with ``get_state``, and a transition already done counts as done
(a blind retry would be refused by the node, and bringup would report a failure
that did not happen).

Every failure comes back as a sentence saying which step failed and why.
"""

from dataclasses import dataclass

import rclpy
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

# The primary state each transition leads to (lifecycle_msgs State ids).
GOAL_STATE = {
    Transition.TRANSITION_CONFIGURE: State.PRIMARY_STATE_INACTIVE,
    Transition.TRANSITION_ACTIVATE: State.PRIMARY_STATE_ACTIVE,
    Transition.TRANSITION_DEACTIVATE: State.PRIMARY_STATE_INACTIVE,
    Transition.TRANSITION_CLEANUP: State.PRIMARY_STATE_UNCONFIGURED,
}


@dataclass
class CallBudget:
    """How long and how often to try one call.

    Attributes
    ----------
    tries : int
        Calls per step, ≥ 1 (the first and the retries).
    timeout_s : float
        Wait for one reply, in s.
    ready_timeout_s : float
        Wait for the service to be offered before the first call, in s.
    """

    tries: int = 3
    timeout_s: float = 2.0
    ready_timeout_s: float = 10.0


class ServiceCaller:
    """Calls services from one node with kept clients and a retry budget.

    Parameters
    ----------
    node : rclpy.node.Node
        The node that owns the clients; it is spun while a call waits, so it must
        not be spun by an executor in another thread.
    budget : CallBudget, optional
        Tries and timeouts; default 3 tries of 2 s after up to 10 s for the service.
    executor : rclpy.executors.Executor, optional
        Spins ``node`` while a call waits; default the global executor (which
        needs ``node`` in the default context).
    """

    def __init__(self, node, budget=None, executor=None):
        self.node = node
        self.budget = budget or CallBudget()
        self.executor = executor
        self._clients = {}

    def client(self, srv_type, name):
        """Return the kept client for ``name``, making it on first use."""
        key = (srv_type, name)
        if key not in self._clients:
            self._clients[key] = self.node.create_client(srv_type, name)
        return self._clients[key]

    def prepare(self, services):
        """Make the clients for ``services`` (pairs of type and name) ahead of the calls."""
        for srv_type, name in services:
            self.client(srv_type, name)

    def call_once(self, srv_type, name, request, budget=None):
        """One call; return ``(response, why)``, response None when no reply came."""
        budget = budget or self.budget
        client = self.client(srv_type, name)
        if not client.service_is_ready() and not client.wait_for_service(
                timeout_sec=budget.ready_timeout_s):
            return None, f"{name} is not offered (waited {budget.ready_timeout_s:.0f} s)"
        timeout_s = budget.timeout_s
        future = client.call_async(request)
        rclpy.spin_until_future_complete(self.node, future, executor=self.executor,
                                         timeout_sec=timeout_s)
        if future.done() and future.exception() is None:
            return future.result(), ""
        # Forget the lost call, so a late reply cannot complete a stale future.
        client.remove_pending_request(future)
        if future.done():
            return None, f"{name} raised {future.exception()!r}"
        return None, f"no reply from {name} within {timeout_s:.1f} s"

    def call(self, srv_type, name, request, budget=None):
        """Call with retries; return ``(response, why)``; why lists each failed try."""
        budget = budget or self.budget
        whys = []
        for _ in range(budget.tries):
            res, why = self.call_once(srv_type, name, request, budget)
            if res is not None:
                return res, ""
            whys.append(why)
        return None, f"{len(whys)} tries: " + "; ".join(whys)

    def get_state(self, node_name, budget=None):
        """Return ``(state_id, why)`` of a lifecycle node; state_id None when unknown."""
        res, why = self.call_once(GetState, f"{node_name}/get_state", GetState.Request(),
                                  budget)
        return (None, why) if res is None else (res.current_state.id, "")

    def transition(self, node_name, transition_id, budget=None):
        """Take a lifecycle node through a transition; return ``(ok, why)``.

        Before each retry, ``get_state`` tells whether the transition happened
        with its reply lost (done) or not (call again). ``budget`` overrides the
        caller's for this step.
        """
        budget = budget or self.budget
        goal = GOAL_STATE[transition_id]
        req = ChangeState.Request()
        req.transition.id = transition_id
        whys = []
        for attempt in range(budget.tries):
            if attempt:
                state, why = self.get_state(node_name, budget)
                if state == goal:
                    return True, ""
                if state is None:
                    whys.append(f"get_state: {why}")
            res, why = self.call_once(ChangeState, f"{node_name}/change_state", req, budget)
            if res is not None and res.success:
                return True, ""
            if res is not None:
                # Refused: already there (a lost reply on an earlier call), or a real no.
                state, _ = self.get_state(node_name, budget)
                if state == goal:
                    return True, ""
                return False, f"{node_name} refused the transition (state id {state})"
            whys.append(why)
        return False, f"{len(whys)} tries: " + "; ".join(whys)
