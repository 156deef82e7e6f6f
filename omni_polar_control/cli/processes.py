"""Child processes of bringup: each in its own process group, stopped by signal then SIGKILL."""

import os
import pathlib
import signal
import subprocess
import time


def spawn(cmd, log_dir=None, name=None):
    """Start a child in its own process group (signals reach all of it)."""
    out = None
    if log_dir is not None:
        out = open(pathlib.Path(log_dir) / f"{name}.log", "wb")  # noqa: SIM115
    return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT if out else None,
                            start_new_session=True, env=dict(os.environ))


def stop_process(proc, sig=signal.SIGINT, grace=5.0):
    """Signal ``proc``'s group, wait ``grace`` s, then SIGKILL the group."""
    if proc.poll() is None:
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            pass
        deadline = time.monotonic() + grace
        while proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass
    proc.wait()
    return proc.returncode
