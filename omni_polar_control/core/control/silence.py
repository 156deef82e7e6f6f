"""When a subscription that went silent while its publisher is still matched is made anew.

Free of ROS: a node tells `SilentInput` when a message arrived (``heard``),
when it (re)created the subscription (``created``), and asks it at each check
(``due``, a few times per ``after_s``) with the number of publishers the graph
shows on the topic. The node then acts: destroys and recreates the
subscription, and logs the first recreation of a silence once (topic, how long).

Why: after a process of the graph was stopped for seconds (SIGSTOP, a starved
core), a reliable reader sometimes stayed matched to a publisher that kept
publishing and never got another message: the controller held 0 V for good
(docs/results.md, ``stopped processes``). A new reader is matched afresh and
hears the publisher again.

Rules
-----
* Silence counts only while the node was awake to hear: a check coming more
  than ``after_s`` / 2 after the previous one (the node itself was stopped or
  starved) restarts the silence there, so a stop of this process gives its
  queued messages time to come before anything is recreated.
* Nothing is recreated while no publisher is matched (nothing to hear).
* After a recreation the next one waits twice as long (``after_s`` x 2^n, up
  to ``after_s`` x `MAX_BACKOFF`): a publisher that is stopped itself, still
  matched, costs a recreation now and then, not one per check.
* A message heard ends the silence: the wait is ``after_s`` again.
"""

from dataclasses import dataclass

from omni_polar_control.core.errors import require_range

#: Largest wait between two recreations in one silence, in units of ``after_s``.
MAX_BACKOFF = 8


@dataclass(frozen=True)
class Recreate:
    """A recreation is due.

    Attributes
    ----------
    topic : str
    silent_s : float
        How long nothing came while the node was awake [s].
    first : bool
        The first recreation of this silence (the one to log).
    """

    topic: str
    silent_s: float
    first: bool


class SilentInput:
    """The silence of one subscription and when to recreate it (module doc).

    Parameters
    ----------
    topic : str
        Its name, for the log.
    after_s : float
        Silence [s], > 0, after which a matched subscription is recreated
        (the controller: ``input_timeout_s`` x ``resubscribe_after``).
    """

    def __init__(self, topic, after_s):
        self.topic = topic
        self.after_s = require_range("after_s", after_s, 0.0, low_open=True)
        self.recreations = 0   # in all, for the counts of a benchmark
        self._since = None     # the last message, creation or recreation [s]
        self._start = None     # start of the silence [s] (None: not created yet)
        self._checked = None   # the previous check [s]
        self._wait = self.after_s
        self._in_silence = 0   # recreations in the current silence

    def created(self, now):
        """Mark the subscription created at ``now`` [s]: a silence counts from here."""
        self._since = self._start = self._checked = now

    def heard(self, now):
        """Mark a message arrived at ``now`` [s]."""
        self._since = self._start = now
        self._wait = self.after_s
        self._in_silence = 0

    def silent_s(self, now):
        """Return how long [s] nothing came while awake (0 before `created`)."""
        return 0.0 if self._start is None else max(0.0, now - self._start)

    def due(self, now, publishers):
        """Return a `Recreate` if the subscription is to be made anew at ``now``, else None.

        Parameters
        ----------
        now : float
            [s], the clock of ``heard`` and ``created``.
        publishers : int
            Publishers the graph shows on the topic (``count_publishers``).
        """
        if self._since is None:
            self.created(now)
            return None
        if now - self._checked > 0.5 * self.after_s:
            # Asleep since the last check (stopped, starved): that was no silence.
            self._start += now - self._checked
            self._since = max(self._since, now)
        self._checked = now
        if publishers < 1 or now - self._since < self._wait:
            return None
        self.recreations += 1
        self._in_silence += 1
        self._wait = min(2.0 * self._wait, MAX_BACKOFF * self.after_s)
        self._since = now
        return Recreate(self.topic, now - self._start, self._in_silence == 1)
