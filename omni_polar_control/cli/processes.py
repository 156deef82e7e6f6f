"""Child processes of bringup: each in its own process group, stopped by signal then SIGKILL."""

import os
import pathlib
import shutil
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


def record_command(out_dir, namespace, ros_args):
    """Return the command that records bringup's topics into the bag ``out_dir``.

    ``ros2 bag record -s mcap`` where the ``ros2`` CLI has it (the robot PC),
    else the project's own ``record``; either way the topics of
    `omni_polar_control.cli.recorder.TOPICS`, under ``namespace`` ("" for none).
    Shared by the multi-process and the single-process graph, so both record the same.
    """
    from omni_polar_control.cli.bringup_args import executable
    from omni_polar_control.cli.recorder import TOPICS

    if shutil.which("ros2") and subprocess.run(["ros2", "bag", "-h"], capture_output=True,
                                               check=False).returncode == 0:
        # Full names: the graph's namespace, whatever the recorder resolves relative ones to.
        ns = f"/{namespace}" if namespace else ""
        topics = [t if t.startswith("/") else f"{ns}/{t}" for t in TOPICS]
        return ["ros2", "bag", "record", "-s", "mcap", "-o", str(out_dir), *topics, *ros_args]
    return executable("record") + [str(out_dir), *ros_args]
