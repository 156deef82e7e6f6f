"""Helpers for tests that run real ROS 2 processes from the install space.

Every child gets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the domain
the test asks for, runs in its own session (so a group signal reaches all of
it, and a non-interactive shell's ignored SIGINT is not inherited), and is
killed with its group when the test ends.
"""

import contextlib
import os
import pathlib
import signal
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
INSTALL = pathlib.Path(os.environ.get("OMNI_POLAR_INSTALL", REPO / "install"))


def executable(name):
    """Return the path of ``lib/omni_polar/<name>`` in the install space."""
    return INSTALL / "omni_polar" / "lib" / "omni_polar" / name


def ros_env(domain_id, **extra):
    """Return an environment for a child on the loopback in ``domain_id``."""
    env = dict(os.environ)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    env.update({k: str(v) for k, v in extra.items()})
    return env


def start(cmd, domain_id, *, log_path=None, **extra_env):
    """Start ``cmd`` (list) as a child in its own session; stdout+stderr to a file."""
    cmd = [str(c) for c in cmd]
    if cmd[0].endswith(".py") or not os.access(cmd[0], os.X_OK):
        cmd = [sys.executable, *cmd]
    out = open(log_path, "wb") if log_path else subprocess.DEVNULL  # noqa: SIM115
    return subprocess.Popen(
        cmd, env=ros_env(domain_id, **extra_env), stdout=out, stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def stop(proc, sig=signal.SIGINT, timeout=10.0):
    """Signal the child's group, wait, then SIGKILL what is left; return its code."""
    if proc.poll() is None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(5)
    # Whatever it started in its group goes too.
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(proc.pid, signal.SIGKILL)
    return proc.returncode


@contextlib.contextmanager
def running(*procs):
    """Context manager that stops every child on exit, even on failure."""
    try:
        yield procs
    finally:
        for p in procs:
            stop(p)


def wait_for(predicate, timeout, interval=0.02):
    """Poll ``predicate()`` until true or ``timeout`` [s]; return its last value."""
    deadline = time.monotonic() + timeout
    value = predicate()
    while not value and time.monotonic() < deadline:
        time.sleep(interval)
        value = predicate()
    return value
