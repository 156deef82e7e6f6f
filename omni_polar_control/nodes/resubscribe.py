"""A subscription made anew when it goes silent while its publisher is matched.

The policy is the core's (`omni_polar_control.core.control.silence`): this
module only acts on it. `Resubscribed` wraps one ``create_subscription``:
each message marks the input heard; ``check`` (on a timer of the node's, a
few times per ``after_s``) asks `SilentInput` with the publishers matched to
the subscription and, when it says so, destroys the subscription and creates
it again with the same type, topic, QoS and callback. The first recreation of
a silence is logged once (topic, how long, and whether a take found a message
waiting in the old reader: waiting means the executor was never woken for it,
none that the reader itself got nothing).
"""

from omni_polar_control.core.control.silence import SilentInput


class Resubscribed:
    """One subscription of ``node`` kept heard (module doc).

    Parameters
    ----------
    node : rclpy.node.Node
    msg_type, topic, callback, qos
        As for ``node.create_subscription``; ``raw`` too.
    after_s : float
        Silence [s] before a recreation (`SilentInput`).
    clock : callable
        Return now [s] (monotonic on the node's host).
    log : callable or None
        ``log(text)`` for the warning; default the node's logger's ``warn``.
    """

    def __init__(self, node, msg_type, topic, callback, qos, after_s, clock, raw=False,
                 log=None):
        self.node, self.msg_type, self.topic, self.qos, self.raw = node, msg_type, topic, qos, raw
        self._callback, self._clock = callback, clock
        self._log = log or node.get_logger().warn
        self.watch = SilentInput(topic, after_s)
        self.sub = self._create()
        self.found_waiting = 0   # recreations whose old reader held a message not taken

    @property
    def recreations(self):
        """Recreations so far."""
        return self.watch.recreations

    def _create(self):
        sub = self.node.create_subscription(self.msg_type, self.topic, self._on, self.qos,
                                            raw=self.raw)
        self.watch.created(self._clock())
        return sub

    def _on(self, msg):
        self.watch.heard(self._clock())
        self._callback(msg)

    def check(self):
        """Recreate the subscription if the core says so (call from the node's executor)."""
        matched = self.sub.get_publisher_count()
        verdict = self.watch.due(self._clock(), matched)
        if verdict is None:
            return None
        try:  # the old reader: a message in it the executor never took?
            waiting = self.sub.handle.take_message(self.sub.msg_type, self.sub.raw) is not None
        except Exception:  # noqa: BLE001 - a probe for the log only
            waiting = False
        self.found_waiting += waiting
        self.node.destroy_subscription(self.sub)
        self.sub = self._create()
        if verdict.first:
            self._log(f"{self.topic}: nothing for {verdict.silent_s:.2f} s with {matched} "
                      "publisher(s) matched: subscription recreated ("
                      + ("a message was waiting in it, untaken)" if waiting else "none waiting)"))
        return verdict
