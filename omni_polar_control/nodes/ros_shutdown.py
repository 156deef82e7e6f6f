"""How every executable starts and stops rclpy: this process owns SIGINT/SIGTERM.

rclpy's own signal handler shuts the context down from its own thread the
moment a signal lands. A callback running at that moment then fails
(``publisher's context is invalid``), the executor fails (``failed to create
timer``), and a clean stop exits 1 — seen in CI on ``hardware_node``, where
the loop even logged it as a fault. `init` therefore starts rclpy without its
handlers and installs ours, which only set a flag (`StopRequest`); the main
loop (`spin`) ends between callbacks, the node writes its last word (0 V)
on a live context, and only then does `try_shutdown` end the context.

``rclpy.try_shutdown()`` raises ``RCLError: rcl_shutdown already called``
when something else shut the context down between its check and its call
(rclpy's handler did, before `init` existed): `try_shutdown` here treats
exactly that as done.
"""

import gc
import os
import signal
import subprocess

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions


class StopRequest:
    """Set by SIGINT or SIGTERM once `install` ran; false until then."""

    def __init__(self):
        self.signum = None

    def install(self):
        """Route SIGINT and SIGTERM here (main thread only).

        SIGINT is set explicitly too: a child started with ``&`` from a script
        inherits it as ignored, and Python would then never stop on it.
        """
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)
        return self

    def _on_signal(self, signum, _frame):
        self.signum = signum

    def __bool__(self):
        return self.signum is not None


def init(args=None):
    """``rclpy.init(args)`` without rclpy's signal handlers; return the `StopRequest`."""
    stop = StopRequest().install()  # first: a signal during init is then a request too
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return stop


#: Values of a node's ``executor`` parameter (`omni_polar_control.nodes.realtime`).
EXECUTORS = ("events", "single_threaded")


def make_executor(kind="single_threaded"):
    """Return an executor: ``"events"`` (rclpy's EventsExecutor) or ``"single_threaded"``.

    The EventsExecutor dispatches from C++ on events instead of rebuilding a
    wait set in Python at each wake: about 0.3 ms less per message on the
    sample path (measured: a three-process chain p50 1.0-1.2 ms against
    1.8-3.3 ms on a loaded 2-core machine). Only its ``spin_once`` is used
    (`spin`): in this rclpy its ``spin()`` ran no callback in a standalone
    process.
    """
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    return SingleThreadedExecutor()


def freeze_startup_objects():
    """Collect once, then keep every object alive now out of later garbage collections.

    Called once before a node's loop. The imports and the node (numpy, sympy,
    rclpy, the law) leave hundreds of thousands of long-lived objects, and a
    full collection walks all of them: the one at this call takes ~30 ms in
    the single process. Python runs such a collection by itself now and then,
    and one landing on the sample path would miss samples. ``gc.freeze``
    moves them to a generation that is never collected, so later collections
    walk only what the loop allocated since (the young ones, measured: ~30 us,
    a few in 10 s). Nothing leaks: frozen objects are still freed by
    reference counting.
    """
    gc.collect()
    gc.freeze()


def spin(node, stop, timeout_sec=0.1, executor="single_threaded", done=None):
    """Spin ``node`` until ``stop`` is set, ``done()`` is true or the context ends.

    A signal is seen when the current wait returns: within ``timeout_sec``
    [s] at most, at once when a timer or message wakes the executor.
    ``executor`` is a `make_executor` kind; ``done`` a callable or None.
    """
    executor = make_executor(executor)
    executor.add_node(node)
    freeze_startup_objects()
    try:
        while not stop and rclpy.ok() and not (done is not None and done()):
            executor.spin_once(timeout_sec=timeout_sec)
    finally:
        executor.remove_node(node)
        executor.shutdown()


def try_shutdown(context=None):
    """Shut ``context`` (default: the global one) down unless something already did."""
    try:
        rclpy.try_shutdown(context=context)
    except RuntimeError:  # rclpy's RCLError derives from it
        if rclpy.ok(context=context):
            raise  # not the race: the context is still up, so this is a real failure


def pause_self(seconds):
    """Stop this process for ``seconds`` [s]: SIGSTOP now, SIGCONT from a helper process.

    The measured remedy for a process that came back deaf to another one after
    a stop (`omni_polar_control.core.control.deafness`). The helper is a shell
    started first, in a session of its own (a signal to this process's group
    does not reach it), that sleeps and sends SIGCONT; a SIGINT or SIGTERM that
    comes meanwhile is taken at the resume.
    """
    subprocess.Popen(["/bin/sh", "-c", f"sleep {float(seconds):.3f}; kill -CONT {os.getpid()}"],
                     start_new_session=True, stdin=subprocess.DEVNULL,
                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.kill(os.getpid(), signal.SIGSTOP)
